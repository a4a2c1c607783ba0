"""Fault schedule logic: validation, ordering, durations that schedule the undo, what each kind becomes."""

import pytest

from monitor._faults import REQUEST_BASE, UNDO_BASE, FaultError, FaultSchedule, validate_fault

ROBOTS = ["r0", "r1", "r2", "r3"]


def test_order_by_at_then_file_order_and_undo_by_duration():
    s = FaultSchedule(ROBOTS, faults=[
        {"at": 5, "kind": "pause", "target": "r1", "duration": 3},
        {"at": 2, "kind": "kill", "target": "r0"},
        {"at": 5, "kind": "loss", "target": "r2", "params": {"probability": 0.5}, "duration": 1},
    ])
    assert s.due(1) == []
    (k,) = s.due(2)
    assert k["kind"] == "kill" and k["ident"] == 2
    assert s.plan(k, 2).process.action == "kill" and s.plan(k, 2).process.target == "robot/r0"
    due5 = s.due(5)
    assert [f["kind"] for f in due5] == ["pause", "loss"]
    plans = [s.plan(f, 5) for f in due5]
    assert plans[1].impairment.op == "add" and plans[1].impairment.tick == 5
    assert plans[1].impairment.rules == [{"id": "fault3", "src": ["robot/r2"], "dst": "*", "loss": 0.5}]
    assert s.due(5) == []
    (heal,) = s.due(6)
    assert heal["kind"] == "heal" and heal["target"] == "fault3" and heal["ident"] == 3 + UNDO_BASE
    hp = s.plan(heal, 6)
    assert hp.impairment.op == "remove" and hp.impairment.rules == [{"id": "fault3"}]
    assert s.due(7) == []
    (resume,) = s.due(8)
    assert resume["kind"] == "resume" and resume["target"] == "r1"
    assert s.pending() == []


def test_kill_with_duration_restarts_and_degrade_restores():
    s = FaultSchedule(ROBOTS, faults=[{"at": 1, "kind": "kill", "target": "r3", "duration": 4},
                                      {"at": 1, "kind": "degrade", "target": "r2", "params": {"max_speed": 5}, "duration": 2}])
    for f in s.due(1):
        p = s.plan(f, 1)
        if f["kind"] == "degrade":
            assert p.process is None and p.impairment is None and p.world is None  # lockstep: goes in the ack
            assert p.fault["params"] == {"max_speed": 5.0} and p.fault["tick"] == 1
    (restore,) = s.due(3)
    assert restore["kind"] == "restore" and restore["params"] == {"max_speed": 5.0}
    (restart,) = s.due(5)
    assert restart["kind"] == "restart" and s.plan(restart, 5).process.action == "restart"


def test_realtime_degrade_goes_to_the_world():
    s = FaultSchedule(ROBOTS, mode="realtime", faults=[{"at": 0, "kind": "degrade", "target": "r0", "params": {"stuck": True}}])
    (f,) = s.due(0)
    w = s.plan(f, 0).world
    assert w.op == "degrade" and w.robot == "r0" and w.params == {"stuck": True}


def test_partition_rules_symmetric_and_oneway_and_heal_all():
    s = FaultSchedule(ROBOTS)
    f = s.add({"kind": "partition", "params": {"groups": [["r0", "r1"], ["r2", "r3"]]}})
    assert f["ident"] == REQUEST_BASE + 1
    rules = s.plan(f, 0).impairment.rules
    base = f"fault{f['ident']}"
    assert rules == [
        {"id": f"{base}-0", "src": ["robot/r2", "robot/r3"], "dst": ["robot/r0", "robot/r1"], "block": True},
        {"id": f"{base}-1", "src": ["robot/r0", "robot/r1"], "dst": ["robot/r2", "robot/r3"], "block": True},
    ]
    g = s.add({"kind": "partition", "params": {"groups": [["r3"]], "oneway": True}})
    rules = s.plan(g, 0).impairment.rules
    assert rules == [{"id": f"fault{g['ident']}-0", "src": ["robot/r0", "robot/r1", "robot/r2"], "dst": ["robot/r3"], "block": True}]
    heal = s.add({"kind": "heal"})
    hp = s.plan(heal, 0).impairment
    assert hp.op == "remove" and len(hp.rules) == 3
    assert s.plan(s.add({"kind": "heal"}), 0).impairment.op == "clear"


def test_runtime_request_in_the_past_is_due_now():
    s = FaultSchedule(ROBOTS)
    f = s.add({"kind": "kill", "target": "robot/r1", "at": 0}, now_tick=7)
    assert f["at"] == 7 and f["target"] == "r1" and s.due(7) == [f]


def test_monitor_kill_acks_first_and_service_targets():
    s = FaultSchedule(ROBOTS, faults=[{"at": 3, "kind": "monitor-kill", "params": {"restart_after": 1}}])
    (f,) = s.due(3)
    p = s.plan(f, 3)
    assert p.self_kill and p.process.target == "monitor" and p.process.params == {"restart_after": 1.0}


def test_restart_skips_applied_idents():
    faults = [{"at": 1, "kind": "kill", "target": "r0"}, {"at": 2, "kind": "kill", "target": "r1"}]
    s = FaultSchedule(ROBOTS, faults=faults, skip_idents=[1])
    assert [f["target"] for f in s.due(10)] == ["r1"]


@pytest.mark.parametrize("entry, where, words", [
    ({"at": 1, "kind": "explode", "target": "r0"}, "faults[0].kind", "allowed values are 'kill', 'stop'"),
    ({"at": 1, "kind": "kill", "target": "r9"}, "faults[0].target", "unknown robot 'r9'"),
    ({"at": 1, "kind": "kill", "target": ""}, "faults[0].target", "needs at least one robot id; robots are: r0"),
    ({"at": 1, "kind": "kill", "target": "r0,r1"}, "faults[0].target", "exactly one robot"),
    ({"at": -1, "kind": "kill", "target": "r0"}, "faults[0].at", "-1 is below the minimum 0.0 (allowed: 0 to 1e+07)"),
    ({"at": 1, "kind": "loss", "params": {"probability": 1.5}}, "faults[0].params.probability", "1.5 is above the maximum 1.0 (allowed: 0 to 1)"),
    ({"at": 1, "kind": "loss", "params": {}}, "faults[0].params", "loss needs probability (0 to 1) and/or burst"),
    ({"at": 1, "kind": "latency", "params": {"jitter": 1}}, "faults[0].params.latency", "is required"),
    ({"at": 1, "kind": "partition", "params": {"groups": [["r0"], ["r0", "r1"]]}}, "faults[0].params.groups[1]", "two groups"),
    ({"at": 1, "kind": "degrade", "target": "r0", "params": {"wings": 1}}, "faults[0].params.wings", "unknown key; allowed keys here are: max_speed, max_turn_rate, push_strength"),
    ({"at": 1, "kind": "replace", "target": "r0", "params": {}}, "faults[0].params", "replace needs a body and/or a controller"),
    ({"at": 1, "kind": "replace", "target": "r0", "params": {"controller": "magic"}}, "faults[0].params.controller", "unknown controller 'magic'; allowed values are 'a-cmommt'"),
    ({"at": 1, "kind": "heal", "duration": 2}, "faults[0].duration", "unknown key; allowed keys here are: at, params, target"),
    ({"at": 1, "kind": "world-kill", "target": "r0"}, "faults[0].target", "'r0' is not allowed; allowed values are '', 'world'"),
    ({"at": 1, "kind": "kill", "target": "r0", "when": 3}, "faults[0].when", "unknown key; allowed keys here are: at, duration, params, target"),
])
def test_bad_entries_name_the_field(entry, where, words):
    with pytest.raises(FaultError) as e:
        FaultSchedule(ROBOTS, faults=[entry])
    assert e.value.where == where and words in str(e.value)


def test_validate_accepts_fault_message():
    from swarm_bus import Fault

    f = validate_fault(Fault(kind="latency", target="r0,r1", params={"latency": 2}), ROBOTS)
    assert f["params"] == {"latency": 2.0, "jitter": 0.0}


def test_a_router_request_is_held_to_the_schema_and_becomes_a_kill_of_the_router_process():
    from swarm_bus import Fault

    s = FaultSchedule(ROBOTS)
    f = s.add(Fault(kind="router", params={"restart_after": 1.5}), now_tick=7)
    plan = s.plan(f, 7)
    assert (plan.process.action, plan.process.target, plan.process.params) == ("kill", "router", {"restart_after": 1.5})
    assert plan.undo is None and not plan.self_kill
    with pytest.raises(FaultError) as e:
        s.add(Fault(kind="router", params={"restart_after": 60.0}))
    assert e.value.where == "fault request.params.restart_after" and "above the maximum 10" in str(e.value)
    with pytest.raises(FaultError) as e:
        s.add(Fault(kind="router", target="r0"))
    assert e.value.where == "fault request.target" and "allowed values are '', 'router'" in str(e.value)


def test_a_resume_resends_every_rule_in_force_once_a_link_fault_was_applied():
    """A robot paused past its lease lost its session and the ImpairmentControls sent while it
    was stopped: the resume's set gives them back (deploy/sim.py's paused brain had them all)."""
    s = FaultSchedule(ROBOTS, faults=[
        {"at": 1, "kind": "pause", "target": "r1", "duration": 9},
        {"at": 3, "kind": "loss", "target": "r0", "params": {"probability": 1.0, "dst": ["r1"]}},
        {"at": 4, "kind": "latency", "target": "r2", "params": {"latency": 2}, "duration": 2},
    ], rules=[{"id": "static", "loss": 0.1}])
    plans = {f["kind"] + str(t): s.plan(f, t) for t in range(12) for f in s.due(t)}
    assert plans["pause1"].impairment is None
    resync = plans["resume10"].impairment
    assert resync.op == "set" and resync.tick == 10
    assert [r["id"] for r in resync.rules] == ["static", "fault2"]  # the latency was healed at 6
    assert plans["resume10"].process.action == "resume"


def test_no_resync_while_the_rules_are_the_scenarios():
    s = FaultSchedule(ROBOTS, faults=[{"at": 1, "kind": "pause", "target": "r1", "duration": 2}])
    plans = [s.plan(f, t) for t in range(4) for f in s.due(t)]
    assert [p.impairment for p in plans] == [None, None]


def test_a_restarted_monitor_knows_the_rules_its_predecessor_applied():
    s = FaultSchedule(ROBOTS, faults=[{"at": 9, "kind": "resume", "target": "r1"}])
    s.note_applied({"kind": "loss", "target": "r0", "at": 2.0, "duration": 0.0, "tick": 2, "ident": 7,
                    "params": {"probability": 0.5}})
    (resume,) = s.due(9)
    assert [r["id"] for r in s.plan(resume, 9).impairment.rules] == ["fault7"]
