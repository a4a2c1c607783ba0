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


def test_what_events_name_costs_bounded_memory():
    from monitor._replay import credit_event
    from monitor.report import NAMES_KEPT, PROCESSES_KEPT, RunObserver
    from swarm_bus import Event, keys, parse_scenario

    obs = RunObserver(parse_scenario({"name": "t", "robots": [{"name": "r", "count": 2}]}))
    key = keys.event("s1", "robot", "r0")
    for i in range(2 * NAMES_KEPT):  # invented event names, incarnations
        credit_event(obs, Event(source="robot/r0", name=f"n{i}", src="robot/r0"), key)
        credit_event(obs, Event(source="robot/r0", name="bus_stats", fields={"incarnation": i}, src="robot/r0"), key)
    for i in range(PROCESSES_KEPT + 10):  # keys of invented processes (no ACL)
        who = f"robot/x{i}"
        credit_event(obs, Event(source=who, name="messages_refused", fields={"refused": {"a:b": 1}}, src=who),
                     keys.event("s1", "robot", f"x{i}"))
    assert len(obs.events) == NAMES_KEPT + 1 and obs.events["other"] > NAMES_KEPT  # bus_stats has one
    assert len(obs.process_stats["robot/r0"]) == NAMES_KEPT
    assert len(obs.refusals) == PROCESSES_KEPT
