"""The driver's pure core: the agent's command to the Husky's wheels and its wheels back to a
pose, with the Husky's limits (no simulator, no Zenoh)."""

import math

import pytest

from husky_driver._drive import HUSKY, Odometry, Ramp, Units, command_to_twist, to_arena_pose, wheel_speeds

MM_AT_10HZ = Units(metres_per_unit=0.001, seconds_per_tick=0.1)


def test_a_command_per_tick_in_arena_units_becomes_si():
    # 40 units (mm) per tick at 10 Hz is 0.4 m/s; 0.1 rad per tick is 1 rad/s
    assert command_to_twist(40.0, 0.1, MM_AT_10HZ) == pytest.approx((0.4, 1.0))


def test_a_command_beyond_the_husky_is_clipped_to_it():
    v, w = command_to_twist(5000.0, -3.0, MM_AT_10HZ)
    assert (v, w) == (HUSKY.max_speed, -HUSKY.max_turn_rate)
    assert command_to_twist(-5000.0, 3.0, MM_AT_10HZ) == (-HUSKY.max_speed, HUSKY.max_turn_rate)


def test_the_ramp_keeps_the_acceleration_limits():
    ramp = Ramp(HUSKY)
    dt = 1 / 240
    speeds = [ramp.step((1.0, 2.0), dt) for _ in range(240)]
    dv = [b[0] - a[0] for a, b in zip([(0.0, 0.0)] + speeds, speeds)]
    dw = [b[1] - a[1] for a, b in zip([(0.0, 0.0)] + speeds, speeds)]
    assert max(dv) == pytest.approx(HUSKY.max_acceleration * dt)
    assert max(dw) == pytest.approx(HUSKY.max_angular_acceleration * dt)
    # 1 m/s takes a third of a second at 3 m/s^2; 2 rad/s the same at 6 rad/s^2
    assert speeds[78][0] < 1.0 and speeds[78][1] < 2.0 and speeds[80] == pytest.approx((1.0, 2.0))
    # and down again: a stop from full speed takes as long, never jumps
    stops = [ramp.step((0.0, 0.0), dt) for _ in range(81)]
    assert stops[0][0] == pytest.approx(1.0 - HUSKY.max_acceleration * dt) and stops[-1] == (0.0, 0.0)


def test_wheel_speeds_turn_a_skid_steer_as_its_controller_does():
    left, right = wheel_speeds(0.5, 0.0, HUSKY)
    assert left == right == pytest.approx(0.5 / HUSKY.wheel_radius)
    left, right = wheel_speeds(0.0, 1.0, HUSKY)
    separation = HUSKY.track * HUSKY.separation_multiplier
    assert right == -left == pytest.approx(separation / 2 / HUSKY.wheel_radius)


def test_odometry_integrates_the_wheels_back_to_the_commanded_motion():
    odo = Odometry(HUSKY, (1.0, 2.0, math.pi / 2))
    left, right = wheel_speeds(0.5, 0.0, HUSKY)
    for _ in range(100):
        odo.update(left * 0.01, right * 0.01)  # 1 s at 0.5 m/s, heading +y
    assert odo.pose == pytest.approx((1.0, 2.5, math.pi / 2))
    left, right = wheel_speeds(0.0, 1.0, HUSKY)
    for _ in range(100):
        odo.update(left * 0.01, right * 0.01)  # 1 s at 1 rad/s, on the spot
    assert odo.pose == pytest.approx((1.0, 2.5, math.pi / 2 + 1.0))
    assert odo.distance == pytest.approx(0.5)  # the turn on the spot drove nowhere


def test_the_arena_pose_is_in_units_with_the_heading_wrapped():
    x, y, heading = to_arena_pose((1.5, -0.25, 3 * math.pi / 2), MM_AT_10HZ)
    assert (x, y) == pytest.approx((1500.0, -250.0)) and heading == pytest.approx(-math.pi / 2)


def test_units_must_be_positive():
    with pytest.raises(ValueError, match="metres-per-unit"):
        Units(metres_per_unit=0.0, seconds_per_tick=0.1)
    with pytest.raises(ValueError, match="rate"):
        Units(metres_per_unit=0.001, seconds_per_tick=-1.0)
