"""The Husky in PyBullet's physics (no Zenoh, no wall clock): it moves as commanded within its
acceleration limits, and its wheel odometry follows where the body really goes."""

import math

import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed: pip install './examples/husky-driver[sim]'")

from husky_driver._body import Husky  # noqa: E402
from husky_driver._drive import HUSKY  # noqa: E402

TICK = 0.1


def speeds(husky: Husky, target: tuple[float, float], ticks: int) -> list[float]:
    """The forward speed the odometry shows in each tick, m/s."""
    out = []
    for _ in range(ticks):
        a = husky.odometry.pose
        husky.advance(target, TICK)
        b = husky.odometry.pose
        out.append(math.hypot(b[0] - a[0], b[1] - a[1]) / TICK)
    return out


def test_it_drives_straight_at_the_commanded_speed_and_the_odometry_agrees_with_the_body():
    husky = Husky((1.0, -2.0, math.pi / 2))
    try:
        assert husky.tracked_pose() == pytest.approx((1.0, -2.0, math.pi / 2), abs=0.01)
        v = speeds(husky, (0.5, 0.0), 30)
        assert v[-1] == pytest.approx(0.5, rel=0.02)
        x, y, heading = husky.tracked_pose()
        ox, oy, oheading = husky.odometry.pose
        # 3 s at 0.5 m/s less the 1/6 s ramp up, along +y
        assert y + 2.0 == pytest.approx(0.5 * 3.0 - 0.5 * 0.5 / 6, rel=0.03) and x == pytest.approx(1.0, abs=0.02)
        assert math.hypot(ox - x, oy - y) < 0.02 and abs(oheading - heading) < 0.01
    finally:
        husky.close()


def test_it_speeds_up_and_stops_no_faster_than_a_husky():
    husky = Husky((0.0, 0.0, 0.0))
    try:
        up = speeds(husky, (1.0, 0.0), 6)
        # at 3 m/s^2 the mean speed over the first tick is at most 0.15 m/s, 0.3 m/s after 0.2 s...
        for k, v in enumerate(up):
            assert v <= HUSKY.max_acceleration * TICK * (k + 0.5) * 1.05 + 1e-3, (k, up)
        assert up[-1] == pytest.approx(1.0, rel=0.02)
        down = speeds(husky, (0.0, 0.0), 6)
        assert down[0] > 0.5 and down[1] > 0.2  # a third of a second to stop from 1 m/s
        assert max(down[4:]) < 1e-4  # then it stands (a few microns of Bullet's contact creep)
    finally:
        husky.close()


def test_a_turn_on_the_spot_turns_the_body():
    husky = Husky((0.0, 0.0, 0.0), pose="tracked")
    try:
        speeds(husky, (0.0, 1.0), 20)
        x, y, heading = husky.pose()
        # skid steer: the body turns, though less than the wheels' kinematics say (the odometry),
        # about a point near its rear axle (0.26 m behind the centre: its mass sits behind)
        assert 0.5 < heading < husky.odometry.pose[2] - 0.1 and math.hypot(x, y) < 0.5
    finally:
        husky.close()


def test_at_100_hz_a_tick_of_physics_is_a_tick_of_time():
    """0.01 s is 2.4 of Bullet's default steps: the steps are made shorter, not the tick."""
    husky = Husky((0.0, 0.0, 0.0), tick=0.01)
    try:
        for _ in range(300):
            husky.advance((0.5, 0.0), 0.01)
        assert husky.odometry.pose[0] == pytest.approx(0.5 * 3.0 - 0.5 * 0.5 / 6, rel=0.03)
    finally:
        husky.close()
