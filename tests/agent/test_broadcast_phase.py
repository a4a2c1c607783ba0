"""alliance.broadcast_phase: "aligned" (the seed's: every robot's cadence of 1/rho starts at
its first tick) against "staggered" (robot i of N shifts its cadence, first broadcast
included, by i/N of 1/rho).

Robots that start together broadcast all in the same tick when aligned, N-squared deliveries
at once on one bus; staggered spreads them over the period and no robot is silent longer
than 1/rho (tau's presumption of death is unaffected)."""

from __future__ import annotations

import math
from collections import Counter

import pytest

from robot_agent import RobotBrain
from robot_agent._brain import broadcast_phase_offset
from swarm_bus import ManualClock, Sensors, parse_scenario

N, RHO, TICK = 20, 1.0, 0.1  # a period of 10 ticks


def broadcasts_by_tick(phase: str, ticks: int = 60) -> dict[str, list[int]]:
    scen = parse_scenario({"name": "t", "tick_seconds": TICK, "alliance": {"rho": RHO, "broadcast_phase": phase},
                           "robots": [{"name": "r", "count": N}]})
    out = {}
    for rid in scen.robot_ids:
        clock = ManualClock()
        brain = RobotBrain(scen.robot(rid), scen, clock, seed=1)
        out[rid] = []
        for tick in range(ticks):
            clock.set(tick * TICK)
            _, sent = brain.on_sensors(Sensors(robot=rid, tick=tick, time=clock.now(), pose=[0.0, 0.0, 0.0],
                                               sensing_range=10.0))
            out[rid] += [a.tick for a in sent]
    return out


def test_aligned_robots_all_broadcast_in_the_same_ticks():
    per_tick = Counter(t for ticks in broadcasts_by_tick("aligned").values() for t in ticks)
    assert sorted(per_tick) == [0, 10, 20, 30, 40, 50] and set(per_tick.values()) == {N}


def test_staggered_robots_spread_their_broadcasts_over_the_period():
    by_robot = broadcasts_by_tick("staggered")
    per_tick = Counter(t for ticks in by_robot.values() for t in ticks)
    per_period = int(round(1 / (RHO * TICK)))
    # N/10 a tick, not N, from the first tick on: the first broadcasts are staggered too
    assert max(per_tick.values()) <= -(-N // per_period), per_tick
    assert len(per_tick) >= per_period * 5  # every tick carries some
    for i, (rid, ticks) in enumerate(sorted(by_robot.items(), key=lambda kv: int(kv[0][1:]))):
        assert ticks[0] == math.ceil(i * per_period / N - 1e-9), (rid, ticks)  # the first tick at its phase
        assert ticks[0] <= per_period  # heard of within 1/rho of its start
        gaps = [b - a for a, b in zip(ticks, ticks[1:])]
        assert max(gaps) <= per_period, (rid, ticks)  # never silent longer than 1/rho
        assert len(ticks) >= 5


def test_the_offset_is_i_over_n_of_the_period_and_zero_when_aligned():
    ids = [f"r{i}" for i in range(4)]
    assert [broadcast_phase_offset("staggered", 2.0, ids, r) for r in ids] == [0.0, 0.5, 1.0, 1.5]
    assert broadcast_phase_offset("aligned", 2.0, ids, "r3") == 0.0
    with pytest.raises(ValueError, match="broadcast_phase"):
        broadcast_phase_offset("random", 2.0, ids, "r1")


@pytest.mark.integration
@pytest.mark.slow
def test_a_staggered_swarm_up_replays_swarm_sim_across_a_kill_and_a_restart(tmp_path):
    """Real processes over Zenoh, lockstep: the staggered cadence is the brain's own, so `swarm
    up` still equals `swarm sim` tick for tick; and it is a different run from the aligned one."""
    from tests.chaos.replay_tools import differences, run_sim, scenario_raw

    faults = [{"at": 60, "kind": "kill", "target": "r2"}, {"at": 110, "kind": "restart", "target": "r2"}]
    raw = scenario_raw(faults, 160, **{"alliance.broadcast_phase": "staggered"})
    assert differences(raw, tmp_path) == []
    _, aligned = run_sim(scenario_raw(faults, 160))
    _, staggered = run_sim(raw)
    assert aligned != staggered  # the option changes what teammates hear when, hence the run
