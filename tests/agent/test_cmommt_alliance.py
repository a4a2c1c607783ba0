"""CMOMMT under ALLIANCE (pure RobotBrain, no bus): a robot's broadcast names `track`
while a target is in its view and `search` while none is, within theta/delta_fast plus
one broadcast period, whatever its teammates broadcast (docs/parameters.md, "CMOMMT's
behaviour sets")."""

import swarm_bus
from swarm_bus import Activity, ManualClock, Sensors
from robot_agent import RobotBrain
from robot_agent.alliance import AllianceParams

TICK = 0.1


def _team():
    scenario = swarm_bus.load_scenario("cmommt-paper").scaled("r", 3)
    clock = ManualClock()
    brain = RobotBrain(scenario.robot("r0"), scenario, clock, seed=1)
    return scenario, clock, brain


def _mate(rid: str, tick: int, task: str) -> Activity:
    # a teammate that keeps starting new episodes of track: a shared track would reset r0
    return Activity(robot=rid, tick=tick, time=tick * TICK, task=task, behaviour=task, seq=tick + 1,
                    position=[3000.0, 0.0], observed_targets=[[3100.0, 0.0]] if task == "track" else [],
                    task_times={f"{rid}:track": 5.0, f"{rid}:search": 5.0})


def _run(clock, brain, ticks: range, target: bool) -> list[Activity]:
    sent = []
    for tick in ticks:
        clock.set(tick * TICK)
        if tick % 10 == 0:
            for i, rid in enumerate(("r1", "r2")):
                brain.on_activity(_mate(rid, tick, "track" if (tick // 10 + i) % 2 == 0 else "search"))
        seen = [[300.0, 100.0]] if target else []
        _, acts = brain.on_sensors(Sensors(robot="r0", tick=tick, time=clock.now(), pose=[0.0, 0.0, 0.0],
                                           sensing_range=1000.0, targets=seen))
        sent += acts
    return sent


def _bound(scenario) -> float:
    p = AllianceParams.from_scenario(scenario.robot("r0").alliance)
    # no CMOMMT trial ever ends (observation goes on): high == low, so delta_fast = theta / min_delay
    delta_fast = p.theta / p.min_delay
    return p.theta / delta_fast + 1.0 / p.rho


def test_a_robot_with_a_target_in_view_broadcasts_track_then_search_when_it_sees_none():
    scenario, clock, brain = _team()
    bound = _bound(scenario)
    seeing = _run(clock, brain, range(0, 400), target=True)  # 40 s: longer than any give-up time
    first = next((a for a in seeing if a.behaviour == "track"), None)
    assert first is not None, f"no broadcast named track in 40 s: {sorted({a.behaviour for a in seeing})}"
    assert first.time <= bound + 1e-9, f"track first broadcast at {first.time} s, bound {bound} s"
    after = [a for a in seeing if a.time >= first.time]
    assert {(a.behaviour, a.task) for a in after} == {("track", "track")}, "track must hold while the target is in view"
    assert all(a.motivation["track"] > 0 for a in after)

    blind = _run(clock, brain, range(400, 700), target=False)
    first = next((a for a in blind if a.behaviour == "search"), None)
    assert first is not None, f"no broadcast named search in 30 s: {sorted({a.behaviour for a in blind})}"
    assert first.time - 40.0 <= bound + 1e-9, f"search first broadcast {first.time - 40.0} s after the loss, bound {bound} s"
    assert {a.behaviour for a in blind if a.time >= first.time} == {"search"}
    assert all(a.motivation["search"] > 0 for a in blind if a.time >= first.time)
