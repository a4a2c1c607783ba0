"""deploy/sim.py: determinism, the delivery rule, and the fault schedule applied in-process."""

import swarm_bus
from deploy.sim import simulate


def scenario(faults=(), ticks=60, controller="a-cmommt"):
    return swarm_bus.parse_scenario({
        "name": "sim-test", "ticks": ticks, "seed": 3, "world": {"arena_radius": 2500.0, "targets": 5},
        "robots": [{"name": "r", "count": 4, "controller": controller}], "faults": list(faults),
    })


def test_same_seed_identical_other_seed_differs():
    a, b, c = simulate(scenario(), seed=5), simulate(scenario(), seed=5), simulate(scenario(), seed=6)
    assert [t.poses for t in a.truths] == [t.poses for t in b.truths]
    assert [[x.to_fields() for x in acts] for acts in a.activities] == [[x.to_fields() for x in acts] for acts in b.activities]
    assert a.score == b.score
    assert [t.poses for t in a.truths] != [t.poses for t in c.truths]
    assert 0.0 <= a.observed_fraction <= 1.0 and "A" in a.score


def test_broadcast_cadence_and_order():
    run = simulate(scenario(ticks=21), seed=1)
    ticks = [t for t, acts in enumerate(run.activities) if acts]
    assert ticks == [0, 10, 20]  # tick_seconds 0.1, rho 1/s
    assert [a.robot for a in run.activities[0]] == ["r0", "r1", "r2", "r3"]
    assert [a.seq for a in run.activities[10]] == [2, 2, 2, 2]


def test_faults_applied_at_their_tick():
    faults = [
        {"at": 10, "kind": "kill", "target": "r1", "duration": 15},          # dead 10..24, restarted at 25
        {"at": 5, "kind": "pause", "target": "r2", "duration": 20},          # no broadcasts 5..24
        {"at": 8, "kind": "degrade", "target": "r3", "params": {"max_speed": 0.0}, "duration": 10},
        {"at": 0, "kind": "partition", "params": {"groups": [["r0"], ["r1", "r2", "r3"]]}, "duration": 30},
    ]
    run = simulate(scenario(faults), seed=2)
    i1 = run.truths[0].robot_ids.index("r1")
    assert [t.alive[i1] for t in run.truths[9:11]] == [True, False]
    assert [t.alive[i1] for t in run.truths[24:26]] == [False, True]
    r1 = [a for acts in run.activities for a in acts if a.robot == "r1"]
    assert {a.incarnation for a in r1 if a.tick >= 25} == {1} and r1[-1].tick >= 25
    assert not [a for acts in run.activities[5:25] for a in acts if a.robot == "r2"]
    assert [a for acts in run.activities[25:] for a in acts if a.robot == "r2"]
    i3 = run.truths[0].robot_ids.index("r3")
    held = [run.truths[t].poses[i3][:2] for t in range(9, 18)]
    assert all(p == held[0] for p in held)  # max_speed 0 while degraded
    assert run.truths[30].poses[i3][:2] != held[0]
    applied = {(f["kind"], f["tick"]) for f in run.faults}
    assert {("kill", 10), ("restart", 25), ("pause", 5), ("resume", 25), ("degrade", 8), ("restore", 18),
            ("partition", 0), ("heal", 30)} <= applied
    # partition: during 0..29 nobody else heard r0, so robots_present of r3 lacks r0 ...
    r3 = [a for acts in run.activities for a in acts if a.robot == "r3"]
    assert all("r0" not in a.robots_present for a in r3 if a.tick < 30)
    # ... and after the heal it is heard again
    assert any("r0" in a.robots_present for acts in run.activities[40:] for a in acts if a.robot == "r3")


def test_every_fault_kind_has_its_in_process_meaning():
    """Each kind the scenario schema allows (and restore, a degrade's undo) is one entry of
    deploy.sim.FAULT_HANDLERS: a kind added to the schema without one fails here, not as a
    KeyError in the middle of somebody's run; an entry for a kind that is gone fails too."""
    from deploy.sim import FAULT_HANDLERS

    kinds = set(swarm_bus.schema.FAULT_KINDS_SPEC) | {"restore"}
    assert kinds == set(swarm_bus.FAULT_KINDS) | {"restore"}
    assert sorted(kinds - set(FAULT_HANDLERS)) == [], "fault kinds without an in-process meaning"
    assert sorted(set(FAULT_HANDLERS) - kinds) == [], "in-process meanings of no fault kind"
    assert all(callable(h) for h in FAULT_HANDLERS.values())


def test_the_body_side_of_each_fault_is_the_world_services_own(monkeypatch):
    """simulate applies a fault's meaning to the world through world_service.WORLD_FAULTS, the
    table the world service applies BarrierAck faults with: one meaning of each kind for both."""
    import world_service

    calls = []
    for kind, apply in list(world_service.WORLD_FAULTS.items()):
        def traced(holder, target, params, cause, _apply=apply, _kind=kind):
            calls.append((_kind, target))
            _apply(holder, target, params, cause)
        monkeypatch.setitem(world_service.WORLD_FAULTS, kind, traced)
    faults = [{"at": 4, "kind": "kill", "target": "r1", "duration": 3},
              {"at": 5, "kind": "pause", "target": "r2", "duration": 2},
              {"at": 6, "kind": "degrade", "target": "r3", "params": {"max_speed": 0.0}, "duration": 2}]
    simulate(scenario(faults, ticks=12), seed=2)
    assert calls == [("kill", "r1"), ("pause", "r2"), ("degrade", "r3"), ("restart", "r1"), ("resume", "r2"),
                     ("restore", "r3")]
