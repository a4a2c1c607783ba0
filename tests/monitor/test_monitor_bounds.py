"""Work the monitor does for one received value is bounded: a count in a truth is not a loop."""

from monitor import BoxScorer
from monitor.scoring import PUSHES_PER_UPDATE
from swarm_bus import BoxTruth, Truth


def test_a_huge_push_count_in_a_truth_lists_a_bounded_number_of_pushes():
    b = BoxScorer(goal=10, misalignment_limit=3)
    for tick, n in ((0, 0), (1, 10**6)):  # 10**6 here: 2**62 (the schema's bound) would be a loop for good
        box = BoxTruth(left=0, right=0, progress=0, misalignment=0, pushes={"r": {"left": n}})
        b.update(Truth(tick=tick, time=0, box=box))
    assert len(b.result()["pushes"]) == PUSHES_PER_UPDATE
