"""The broadcast cadence after a clock jump: the next broadcast is computed in one step, not by
adding 1/rho once per skipped period (a sensors message that moved a robot's clock 1e15 s ahead
spun `make chaos`'s fuzz test for good), and it is the value the old loop gave."""

from __future__ import annotations

import math
import random

from robot_agent import RobotBrain
from robot_agent._brain import next_broadcast_after
from swarm_bus import ManualClock, Sensors, parse_scenario

EPS = 1e-9  # the cadence's slack (RobotBrain._due)


def looped(nb: float, now: float, period: float) -> float:
    """The cadence as it was: one addition per period skipped."""
    while nb <= now + EPS:
        nb += period
    return nb


class CountingPeriod(float):
    """A period that counts the additions made with it, and stops a loop over skipped periods."""

    added = 0

    def __radd__(self, other):
        CountingPeriod.added += 1
        assert CountingPeriod.added < 1000, "the cadence adds the period once per skipped period"
        return float(other) + float(self)

    __add__ = __radd__


def test_a_clock_jump_of_1e15_seconds_costs_a_few_steps_and_broadcasts_once():
    scen = parse_scenario({"name": "t", "tick_seconds": 0.1, "alliance": {"rho": 10.0}, "robots": [{"name": "r", "count": 2}]})
    clock = ManualClock()
    brain = RobotBrain(scen.robot("r0"), scen, clock, seed=1)
    brain.period = CountingPeriod(brain.period)
    sent = []
    for tick, t in ((0, 0.0), (1, 0.1), (2, 1e15), (3, 1e15 + 0.01)):
        clock.set(t)
        CountingPeriod.added = 0
        _, out = brain.on_sensors(Sensors(robot="r0", tick=tick, time=t, pose=[0.0, 0.0, 0.0], sensing_range=10.0))
        sent.append(len(out))
    assert sent == [1, 1, 1, 0]  # after the jump: one broadcast, then the cadence from there
    assert 1e15 < brain._next_broadcast <= 1e15 + 0.1 + 1e-1  # within one period (and its rounding) of the jump


def test_the_next_broadcast_is_the_loops_whenever_the_loop_takes_a_few_steps():
    rng = random.Random(7)
    periods = [0.1, 1 / 3, 1 / 0.333, 0.05, 1.0, 3.0, 0.7, 1e-3, 2.0 ** -20, 1 / 30]
    n = 0
    for _ in range(20_000):
        period = rng.choice(periods)
        nb = rng.choice([0.0, rng.uniform(0, 1e4), rng.randrange(0, 1000) * period, rng.uniform(0, 1e9)])
        steps = rng.choice([0, 1, 1, 1, 2, 3, 5, 8])
        # now exactly on a grid point, just around it (the 1e-9 slack), or between
        now = nb + steps * period + rng.choice([0.0, EPS, -EPS, 2 * EPS, -2 * EPS, 0.5 * period, math.ulp(nb)])
        if now + EPS < nb:
            continue
        assert next_broadcast_after(nb, now, period) == looped(nb, now, period), (nb, now, period)
        n += 1
    assert n > 15_000


def test_a_far_jump_lands_on_the_same_grid_point_as_the_loop_would():
    for nb, now, period in ((0.0, 1e15, 0.1), (5.0, 1e17, 1 / 3), (0.25, 123456.789, 0.001), (1e9, 1e9 + 1e6, 0.1),
                            (0.0, 1e300, 0.1), (3.0, 3.0 + 10_000 * 0.7, 0.7)):
        nxt = next_broadcast_after(nb, now, period)
        assert nxt > now + EPS
        # the first grid point after now; where the period is below the clock's resolution, the next float
        assert nxt - period <= now + EPS * 2 or nxt == math.nextafter(now + EPS, math.inf)
    for now in (1234.5 + k * 0.001 for k in range(2000)):  # the loop's own figure where it is cheap
        assert abs(next_broadcast_after(0.5, now, 0.1) - looped(0.5, now, 0.1)) < 1e-9


def test_not_due_is_unchanged():
    assert next_broadcast_after(5.0, 4.0, 1.0) == 5.0
