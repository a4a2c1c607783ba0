"""The force controller runs on Python floats over lists (issue 17: numpy's cost per call on
a robot's few entries was most of the brain's CPU) and must give numpy's results bit for
bit, so that every trace stays the same. The trace hashes of bench/brain.py --hashes show it
on whole runs; these show the pieces on the inputs the runs may not reach (long sums,
distances at the nearby range's edge, a controller keeping an old observation)."""

import math
import random

import numpy as np
import pytest

from robot_agent.controllers import Observation
from robot_agent.controllers._forces import numpy_sum, weights
from robot_agent._cmommt_mission import SensorObservation
from swarm_bus import Sensors


@pytest.mark.parametrize("seed", range(3))
def test_numpy_sum_is_numpys_pairwise_sum_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    sizes = list(range(0, 140)) + [255, 256, 257, 300, 1000, 4099, 9000]
    for n in sizes:
        a = rng.normal(size=n) * 10.0 ** rng.uniform(-6, 6, size=n)
        assert numpy_sum(a.tolist()) == float(a.sum()), n
    assert math.copysign(1.0, numpy_sum([-0.0])) == math.copysign(1.0, float(np.array([-0.0]).sum()))


def _old_nearby_far(own, positions, nearby_range):
    """The vectorised test the list code replaced: hypot(position - own) > nearby_range."""
    off = np.array(list(positions.values()), dtype=float).reshape(-1, 2) - np.asarray(own)
    return dict(zip(positions, (np.hypot(off[:, 0], off[:, 1]) > nearby_range).tolist()))


def test_nearby_range_edge_is_decided_as_hypot_decides():
    """Teammates placed within a few ulps of the nearby range: counted exactly when numpy's
    hypot says they are within it."""
    rnd = random.Random(1)
    r = 1000.0
    for _ in range(300):
        own = [rnd.uniform(-4000, 4000), rnd.uniform(-4000, 4000)]
        positions = {}
        for i in range(8):
            a = rnd.uniform(0, 2 * math.pi)
            d = r * (1 + rnd.choice([-1, 1]) * rnd.choice([0.0, 1e-16, 3e-16, 1e-15, 1e-12]))
            positions[f"m{i}"] = [own[0] + d * math.cos(a), own[1] + d * math.sin(a)]
        far = _old_nearby_far(own, positions, r)
        target = [own[0], own[1]]
        for rid in positions:  # one teammate at a time: its target is ours, so it counts iff near
            w = weights(own, [target], {rid: [target]}, {rid: positions[rid]}, "nearby", 0.5, 10.0, r)
            assert w == ([1.0] if far[rid] else [0.5])


def _sensors(rnd):
    k, m = rnd.randrange(4), rnd.randrange(4)
    return Sensors(robot="r0", tick=3, time=0.3, pose=[rnd.uniform(-9, 9), rnd.uniform(-9, 9), 0.5], sensing_range=1000.0,
                   targets=[[rnd.uniform(-900, 900), rnd.uniform(-900, 900)] for _ in range(k)],
                   robots=[[rnd.uniform(-900, 900), rnd.uniform(-900, 900)] for _ in range(m)],
                   target_ring=[1000.0] * 16 if rnd.random() < 0.5 else [],
                   robot_ring=[rnd.uniform(0, 1000) for _ in range(16)] if rnd.random() < 0.5 else [])


def test_sensor_observation_fields_are_the_eager_arrays():
    rnd = random.Random(2)
    for _ in range(50):
        s = _sensors(rnd)
        mates = {"a": [[1.0, 2.0]], "b": []}
        pos = {"a": [5.0, 6.0]}
        lazy = SensorObservation(s, 40.0, 0.5, mates, pos)
        eager = Observation(tick=s.tick, time=s.time, pose=np.asarray(s.pose, float),
                            targets=np.asarray(s.targets, float).reshape(-1, 2),
                            robots=np.asarray(s.robots, float).reshape(-1, 2),
                            target_ring=np.asarray(s.target_ring, float) if s.target_ring else np.full(16, 1000.0),
                            robot_ring=np.asarray(s.robot_ring, float) if s.robot_ring else np.full(16, 1000.0),
                            sensing_range=1000.0, max_speed=40.0, max_turn_rate=0.5,
                            teammate_targets={"a": np.array([[1.0, 2.0]]), "b": np.zeros((0, 2))},
                            teammate_positions={"a": np.array([5.0, 6.0])})
        for f in ("pose", "targets", "robots", "target_ring", "robot_ring"):
            got, want = getattr(lazy, f), getattr(eager, f)
            assert got.shape == want.shape and np.array_equal(got, want), f
        for f in ("teammate_targets", "teammate_positions"):
            got, want = getattr(lazy, f), getattr(eager, f)
            assert list(got) == list(want) and all(np.array_equal(got[k], want[k]) and got[k].shape == want[k].shape
                                                   for k in got)
        assert lazy.lists() == eager.lists()
        assert lazy.teammate_lists() == eager.teammate_lists()
    with pytest.raises(AttributeError):
        lazy.no_such_field


def test_an_observation_kept_by_a_controller_keeps_its_teammates():
    """The mission changes its teammate dicts in place only when no observation holds them:
    one a controller kept shows the broadcasts of its own tick, also when read later."""
    from swarm_bus import Activity, ManualClock, parse_scenario
    from robot_agent import RobotBrain

    scen = parse_scenario({"name": "t", "robots": [{"name": "r", "count": 3}]})
    clock = ManualClock()
    brain = RobotBrain(scen.robot("r0"), scen, clock, seed=1)
    kept = []
    brain.mission.controller.act = lambda obs, act=brain.mission.controller.act: (kept.append(obs), act(obs))[1]
    for tick in range(6):
        clock.set(tick * 0.1)
        for i, rid in enumerate(("r1", "r2")):
            brain.on_activity(Activity(robot=rid, tick=tick, time=clock.now(), position=[float(tick), float(i)],
                                       observed_targets=[[float(tick), 0.0]], seq=tick + 1))
        brain.on_sensors(Sensors(robot="r0", tick=tick, time=clock.now(), pose=[0.0, 0.0, 0.0], sensing_range=1000.0))
    for tick, obs in enumerate(kept):
        if tick == 0:
            continue  # the first tick: no teammate present yet
        assert obs.teammate_lists() == ({"r1": [[float(tick), 0.0]], "r2": [[float(tick), 0.0]]},
                                        {"r1": [float(tick), 0.0], "r2": [float(tick), 1.0]})
        assert obs.teammate_positions["r2"].tolist() == [float(tick), 1.0]
    # With no observation held the dicts are changed in place (no copy per tick); while one
    # is held, in a copy.
    mission = brain.mission

    def tick(t):
        clock.set(t * 0.1)
        brain.on_activity(Activity(robot="r1", tick=t, time=clock.now(), position=[float(t), 0.0], observed_targets=[],
                                   seq=t + 1))
        brain.on_sensors(Sensors(robot="r0", tick=t, time=clock.now(), pose=[0.0, 0.0, 0.0], sensing_range=1000.0))

    held = kept[-1]  # tick 5's observation
    del obs
    kept.clear()
    before = mission._view[3]
    tick(6)
    assert mission._view[3] is not before and held.teammate_lists()[0] is before
    del held
    kept.clear()
    before = mission._view[3]
    tick(7)
    assert mission._view[3] is before and before["r1"] == []
