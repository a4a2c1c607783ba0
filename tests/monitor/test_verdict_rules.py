"""The verdict's rules one by one (monitor/_verdict.py): each judges one part of a report dict
and returns (problems, notes); assess composes them in this order."""

from monitor._verdict import (assess, assess_activity_missed, assess_end, assess_failed_faults, assess_refusals,
                              assess_unscored)


def codes(result):
    problems, notes = result
    return [p["code"] for p in problems], [n["code"] for n in notes]


def test_assess_end():
    assert codes(assess_end({"ticks_planned": 10})) == (["no_end"], [])
    assert codes(assess_end({"ticks_planned": 10, "end_tick": 4})) == (["ended_early"], [])
    assert codes(assess_end({"ticks_planned": 10, "end_tick": 10})) == ([], [])


def test_assess_unscored_by_a_monitor_kill_is_a_note():
    report = {"end_tick": 10, "ticks": 8, "gaps": [{"after_tick": 3}], "faults": [{"kind": "monitor-kill", "tick": 4}]}
    assert codes(assess_unscored(report)) == ([], ["ticks_unscored_by_fault"])
    assert codes(assess_unscored({"end_tick": 10, "ticks": 8})) == (["ticks_unscored"], [])
    assert codes(assess_unscored({"end_tick": 10, "ticks": 10})) == ([], [])


def test_assess_failed_faults_tells_moot_from_broken():
    failed = [{"kind": "kill", "target": "r0", "tick": 2, "detail": "gone", "moot": True},
              {"kind": "kill", "target": "r1", "tick": 3, "detail": "no answer"}]
    assert codes(assess_failed_faults({"faults_failed": failed})) == (["fault_failed"], ["fault_moot"])


def test_assess_activity_missed_explained_by_a_router_fault():
    missed = {"activity_missed": {"r0": 2}}
    assert codes(assess_activity_missed(missed)) == (["activity_missed"], [])
    assert codes(assess_activity_missed(dict(missed, faults=[{"kind": "router", "tick": 1}]))) == ([], ["activity_missed_by_fault"])


def test_assess_refusals_threshold_and_controls():
    refusals = {"robot/r0": {"refused": {"sensors:bad": 3, "clock:not from the world": 1}}}
    assert codes(assess_refusals({"refusals": refusals}, threshold=10)) == (["forged_control_refused"], ["messages_refused"])
    assert codes(assess_refusals({"refusals": refusals}, threshold=2)) == (["forged_control_refused", "intrusion_refused"], [])


def test_assess_keeps_the_order_of_its_rules():
    report = {"ticks_planned": 10, "end_tick": 4, "ticks": 2, "activity_missed": {"r0": 1},
              "refusals": {"robot/r0": {"refused": {"sensors:bad": 1}}}}
    assert codes(assess(report)) == (["ended_early", "ticks_unscored", "activity_missed"], ["messages_refused"])
