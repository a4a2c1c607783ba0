"""The brain's per-tick caches give what a scan from scratch gives (issue 17: the work per
tick no longer grows with the team, the results stay the same float for float).

Random streams of broadcasts (joins, silences past tau, task changes, positions that come
and go, reordered late ones) against the scan each cache replaces."""

import math
import random

import numpy as np
import pytest

from swarm_bus import Activity, ManualClock, Sensors, parse_scenario
from robot_agent import RobotBrain
from robot_agent.alliance import AllianceCore, AllianceParams, BehaviourSet

IDS = [f"k{i}" for i in range(12)]


def scan_present(core, t):
    return sorted(k for k, m in core._teammates.items() if t - m.last_heard <= core.params.tau)


def scan_doing(core, t, present):
    doing = {task: [] for task in core._tasks}
    for k in present:
        m = core._teammates[k]
        if m.task in doing and t - m.last_named.get(m.task, -math.inf) <= core.params.tau:
            doing[m.task].append(k)
    return doing


@pytest.mark.parametrize("seed", range(6))
def test_present_and_doing_caches_match_a_scan(seed):
    rnd = random.Random(seed)
    clock = ManualClock()
    core = AllianceCore("me", [BehaviourSet("x", "x"), BehaviourSet("y", "y")], AllianceParams(tau=0.7), clock,
                        np.random.default_rng(0))
    t = 0.0
    for _ in range(600):
        t += rnd.choice([0.0, 0.1, 0.1, 0.3])
        clock.set(t)
        for _ in range(rnd.randrange(3)):
            late = rnd.random() < 0.1  # a reordered older broadcast
            core.hear(rnd.choice(IDS), rnd.choice(["", "x", "y", "z"]), t - 0.2 if late else t)
        present = core._present_view(t)
        assert present == scan_present(core, t)
        assert core.robots_present() == present
        assert core._doing(t, present) == scan_doing(core, t, present)
        core.step({"x": rnd.random() < 0.5, "y": True})


SCEN = parse_scenario({"name": "t", "robots": [{"name": "r", "count": 12}], "alliance": {"rho": 2.0, "tau": 0.8}})


@pytest.mark.parametrize("seed", range(4))
def test_mission_teammate_arrays_match_a_rebuild(seed):
    """CmommtMission keeps the teammates' arrays between ticks (the brain's change feed); the
    same brain with the feed switched off rebuilds them every tick: the observations agree."""
    rnd = random.Random(seed)
    clock = ManualClock()
    b = RobotBrain(SCEN.robot("r0"), SCEN, clock, seed=3)
    mission = b.mission
    seqs = {rid: 0 for rid in SCEN.robot_ids}
    hits = 0
    for tick in range(300):
        clock.set(tick * 0.1)
        for _ in range(rnd.randrange(4)):
            rid = rnd.choice(SCEN.robot_ids[1:])
            seqs[rid] += 1
            pos = None if rnd.random() < 0.15 else [rnd.uniform(-900, 900), rnd.uniform(-900, 900)]
            tg = [[rnd.uniform(-900, 900), rnd.uniform(-900, 900)] for _ in range(rnd.randrange(3))]
            b.on_activity(Activity(robot=rid, tick=max(0, tick - 1), time=clock.now(), task=rnd.choice(["track", "search"]),
                                   position=pos, observed_targets=tg, seq=seqs[rid]))
        s = Sensors(robot="r0", tick=tick, time=clock.now(), pose=[0.0, 0.0, 0.0], sensing_range=1000.0,
                    targets=[[100.0, 50.0]] if tick % 3 else [])
        b.team.robots_present = list(b.core.robots_present())
        b.team.present_version = b.core.present_version
        fast = mission.observation(s, b.team)
        feed, kept = b.team.present_version, mission._view
        b.team.present_version = None
        slow = mission.observation(s, b.team)
        b.team.present_version, mission._view = feed, kept
        hits += kept is not None and kept[1] == feed
        for a, c in ((fast.teammate_targets, slow.teammate_targets), (fast.teammate_positions, slow.teammate_positions)):
            assert list(a) == list(c)
            assert all(np.array_equal(a[k], c[k]) for k in a)
        b.team.changed.clear()
        mission._view = None if rnd.random() < 0.02 else mission._view
    assert hits > 100  # the kept arrays were used on most ticks


def test_nearby_weights_count_only_teammates_within_range():
    from robot_agent.controllers._forces import target_weights

    own = np.array([0.0, 0.0])
    targets = np.array([[100.0, 0.0], [-100.0, 0.0]])
    mates = {"a": np.array([[110.0, 0.0]]), "b": np.array([[-110.0, 0.0]]), "c": np.array([[100.0, 5.0]])}
    pos = {"a": np.array([500.0, 0.0]), "b": np.array([5000.0, 0.0]), "c": np.array([1000.0, 0.0])}
    w = target_weights(own, targets, mates, pos, "nearby", 0.5, 50.0, 1000.0)
    assert w.tolist() == [0.5, 1.0]  # b is too far to count; c exactly at the range counts
    assert target_weights(own, targets, mates, {}, "nearby", 0.5, 50.0, 1000.0).tolist() == [1.0, 1.0]
    assert target_weights(own, targets, mates, pos, "nearby", 0.5, 50.0, None).tolist() == [1.0, 1.0]
