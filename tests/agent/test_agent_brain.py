"""RobotBrain: broadcast timing on a ManualClock, teammate handling, safety timeout, seeding."""

import pytest

from swarm_bus import Activity, ManualClock, Sensors, TaskCompletion, parse_scenario
from robot_agent import RobotBrain

SCEN = parse_scenario({"name": "t", "robots": [{"name": "r", "count": 3}], "alliance": {"rho": 2.0, "tau": 3.0}})


def sensors(tick, t, targets=(), pose=(100.0, 0.0, 0.0)):
    return Sensors(robot="r0", tick=tick, time=t, pose=list(pose), sensing_range=1000.0, targets=[list(x) for x in targets])


def brain(clock, controller="a-cmommt", incarnation=0, seed=7):
    return RobotBrain(SCEN.robot("r0"), SCEN, clock, seed=seed, incarnation=incarnation, controller=controller)


def test_broadcast_every_one_over_rho():
    clock = ManualClock()
    b = brain(clock)
    sent = []
    for tick in range(21):  # 0.1 s ticks, rho = 2/s: a broadcast at 0, 0.5, 1.0, ... 2.0
        clock.set(tick * 0.1)
        _, acts = b.on_sensors(sensors(tick, clock.now()))
        sent += [a.tick for a in acts]
    assert sent == [0, 5, 10, 15, 20]


def test_broadcast_content():
    clock = ManualClock()
    b = brain(clock)
    cmd, acts = b.on_sensors(sensors(0, 0.0, targets=[(600.0, 0.0)]))
    (a,) = acts
    assert cmd.robot == "r0" and cmd.tick == 0
    assert a.position == [100.0, 0.0] and a.observed_targets == [[700.0, 0.0]]
    assert set(a.motivation) == {"track", "search"} and a.sensor_timeout is False
    assert a.incarnation == 0 and a.body == "cmommt"


def test_teammates_present_until_tau_and_weights_use_them():
    clock = ManualClock()
    b = brain(clock)
    b.on_activity(Activity(robot="r1", tick=0, time=0.0, task="track", position=[700.0, 100.0],
                           observed_targets=[[700.0, 0.0]], seq=1))
    clock.set(0.1)
    b.on_sensors(sensors(1, 0.1))
    assert b.team.robots_present == ["r1"]
    # r1 (nearer the target) observes it: the weighted attraction is lower than Local's
    obs = b.mission.observation(sensors(1, 0.1, targets=[(600.0, 0.0)]), b.team)
    coop = b.mission.controller.forces(obs)[0]
    local = RobotBrain(SCEN.robot("r0"), SCEN, clock, seed=7, controller="local").mission.controller.forces(obs)[0]
    assert 0 < coop < local
    clock.set(3.2)
    b.on_sensors(sensors(32, 3.2))
    assert b.team.robots_present == []


def test_duplicate_and_stale_broadcasts_are_ignored():
    clock = ManualClock()
    b = brain(clock)
    done = TaskCompletion(task="track", started=0.0, finished=1.0)
    b.on_activity(Activity(robot="r1", tick=1, time=0.1, seq=2, completed=[done]))
    b.on_activity(Activity(robot="r1", tick=1, time=0.1, seq=2, completed=[done]))
    b.on_activity(Activity(robot="r1", tick=0, time=0.0, seq=1))
    assert b.dropped_stale == 2
    b.on_activity(Activity(robot="r1", tick=0, time=0.0, seq=1, incarnation=1))  # restarted: seq starts again
    assert b.team.last_activity["r1"].incarnation == 1


def test_sensor_timeout_stops_and_says_so():
    clock = ManualClock()
    b = brain(clock)
    b.on_sensors(sensors(0, 0.0))
    clock.set(1.0)
    cmd, acts = b.on_sensor_timeout()
    assert (cmd.speed, cmd.turn_rate, cmd.tick) == (0.0, 0.0, 0)
    assert len(acts) == 1 and acts[0].sensor_timeout
    clock.set(1.1)
    assert b.on_sensor_timeout()[1] == []  # not again before 1/rho
    clock.set(1.5)
    assert b.on_sensor_timeout()[1][0].sensor_timeout
    clock.set(1.6)
    _, acts = b.on_sensors(sensors(16, 1.6))
    assert not b.timed_out and all(not a.sensor_timeout for a in acts)


@pytest.mark.parametrize("controller", ["random", "a-cmommt"])
def test_same_seed_same_commands_other_incarnation_differs(controller):
    def run(incarnation, seed=7):
        clock = ManualClock()
        b = brain(clock, controller=controller, incarnation=incarnation, seed=seed)
        out = []
        for tick in range(30):
            clock.set(tick * 0.1)
            cmd, _ = b.on_sensors(sensors(tick, clock.now()))
            out.append((cmd.speed, cmd.turn_rate))
        return out

    assert run(0) == run(0)
    assert run(0) != run(1)
    assert run(0) != run(0, seed=8)
