"""Scoring against hand-computed B(t) sequences."""

import pytest

from monitor import BoxScorer, CmommtScorer
from swarm_bus import BoxTruth, Truth


def truth(tick, observing, alive=None, n_targets=3, ids=("a", "b")):
    alive = alive if alive is not None else [True] * len(ids)
    return Truth(tick=tick, time=tick * 0.1, robot_ids=list(ids), poses=[[0, 0, 0]] * len(ids), alive=alive,
                 targets=[[0, 0]] * n_targets, observing=observing)


def test_A_is_mean_targets_observed_by_at_least_one_alive_robot():
    # B(t) rows per robot; g(B, j) = 1 when any alive robot sees j.
    seq = [
        truth(0, [[0, 1], [1]]),          # targets {0,1} -> 2
        truth(1, [[], [2]]),              # {2} -> 1
        truth(2, [[0], [0]]),             # {0} -> 1 (overlap counts once)
        truth(3, [[0, 1, 2], []], alive=[False, True]),  # a is dead -> 0
    ]
    s = CmommtScorer(tick_seconds=0.1)
    for t in seq:
        s.update(t)
    r = s.result()
    assert r["ticks"] == 4
    assert r["A"] == pytest.approx((2 + 1 + 1 + 0) / 4)
    assert r["observed_fraction"] == pytest.approx(1.0 / 3)
    pt = r["per_target"]
    assert [t["observed_ticks"] for t in pt] == [2, 1, 1]
    # target 0: seen 0, unseen 1, seen 2, unseen 3 -> longest gap 1
    # target 1: seen 0, then unseen 1,2,3 -> 3 ; target 2: unseen 0, seen 1, unseen 2,3 -> 2
    assert [t["longest_gap_ticks"] for t in pt] == [1, 3, 2]
    assert pt[1]["longest_gap_time"] == pytest.approx(0.3)
    pr = r["per_robot"]
    assert pr["a"]["ticks_alive"] == 3 and pr["b"]["ticks_alive"] == 4
    assert pr["a"]["target_ticks"] == 3 and pr["a"]["targets_seen"] == 2
    assert pr["b"]["target_ticks"] == 3 and pr["b"]["targets_seen"] == 3
    assert s.series()["observed"] == [2, 1, 1, 0]


def test_repeated_tick_and_bad_index_are_not_scored():
    s = CmommtScorer()
    s.update(truth(0, [[0, 7], []]))  # 7 is beyond the 3 targets
    s.update(truth(0, [[0, 1, 2], []]))
    r = s.result()
    assert r["A"] == 1.0 and r["ticks"] == 1 and r["duplicate_ticks"] == 1


def test_missing_ticks_are_reported_and_T_is_ticks_scored():
    s = CmommtScorer()
    s.update(truth(0, [[0], []]))
    s.update(truth(3, [[0, 1], []]))
    r = s.result()
    assert r["missing_ticks"] == 2 and r["A"] == pytest.approx(1.5)


def test_the_documented_order_contract_and_ticks_planned():
    s = CmommtScorer(ticks_planned=10)
    s.update(truth(0, [[], []]))
    s.update(truth(5, [[], []]))  # ticks 1-4 never received: they do not lengthen target 0's gap
    s.update(truth(2, [[0], []]))  # an older tick, late: scored in A like any other
    s.update(truth(5, [[0, 1, 2], []]))  # a repeat: ignored and counted
    r = s.result()
    assert r["ticks"] == 3 and r["ticks_planned"] == 10 and r["duplicate_ticks"] == 1
    assert r["A"] == pytest.approx(1 / 3)
    assert r["per_target"][1]["longest_gap_ticks"] == 3  # arrival order: 0, 5, 2 all unseen


def test_empty_scorer():
    r = CmommtScorer().result()
    assert r["A"] == 0.0 and r["observed_fraction"] == 0.0 and r["ticks"] == 0


def test_box_scorer():
    b = BoxScorer(goal=10, misalignment_limit=3)
    rows = [(0, 0, 0, {}), (1, 4, 0, {"r": {"left": 1}}), (2, 4, 6, {"r": {"left": 1}, "g": {"right": 1}}),
            (3, 12, 10, {"r": {"left": 2}, "g": {"right": 1}})]
    for tick, left, right, pushes in rows:
        box = BoxTruth(left=left, right=right, progress=(left + right) / 2, misalignment=abs(left - right), pushes=pushes)
        b.update(Truth(tick=tick, time=0, box=box))
    r = b.result()
    assert r["progress"] == 11 and r["max_misalignment"] == 4 and r["goal_tick"] == 3
    assert r["ticks_over_misalignment_limit"] == 1
    assert r["pushes_per_robot"]["r"] == {"left": 2, "right": 0, "total": 2}
    assert r["pushes_per_end"] == {"left": 2, "right": 1}
