"""The Husky's drive as pure maths (no simulator, no Zenoh): the agent's command in arena units
per tick to a twist in SI within the robot's limits, the twist to wheel speeds, and the
wheels' turning back to an odometry pose."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Body:
    """A skid-steer base. Lengths in metres, times in seconds, angles in radians."""

    wheel_radius: float
    track: float  # between the left and the right wheels' centres
    # a skid steer turns slower than its wheels say: its controller computes the wheels as if
    # they were this much further apart (and so must its odometry)
    separation_multiplier: float
    max_speed: float
    max_turn_rate: float
    max_acceleration: float
    max_angular_acceleration: float


# Wheel radius and track from pybullet_data's husky/husky.urdf; the multiplier, the turn rate
# and both accelerations from Clearpath's husky_control (control.yaml); 1 m/s is the
# Husky A200's top speed on its data sheet.
HUSKY = Body(wheel_radius=0.17775, track=0.5708, separation_multiplier=1.875, max_speed=1.0, max_turn_rate=2.0,
             max_acceleration=3.0, max_angular_acceleration=6.0)


@dataclass(frozen=True)
class Units:
    """The scenario's arena unit and tick in SI."""

    metres_per_unit: float
    seconds_per_tick: float

    def __post_init__(self) -> None:
        if not (self.metres_per_unit > 0 and math.isfinite(self.metres_per_unit)):
            raise ValueError(f"--metres-per-unit must be a positive number, not {self.metres_per_unit!r}")
        if not (self.seconds_per_tick > 0 and math.isfinite(self.seconds_per_tick)):
            raise ValueError(f"--rate must be a positive number of Hz (a tick of {self.seconds_per_tick!r} s)")


def clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


def command_to_twist(speed: float, turn_rate: float, units: Units, body: Body = HUSKY) -> tuple[float, float]:
    """(units per tick, rad per tick) -> (m/s, rad/s), clipped to what the body can do."""
    v = speed * units.metres_per_unit / units.seconds_per_tick
    w = turn_rate / units.seconds_per_tick
    return clip(v, body.max_speed), clip(w, body.max_turn_rate)


class Ramp:
    """The twist the wheels are driven at: it follows the target within the body's accelerations."""

    def __init__(self, body: Body = HUSKY):
        self.body = body
        self.v = 0.0
        self.w = 0.0

    def step(self, target: tuple[float, float], dt: float) -> tuple[float, float]:
        self.v += clip(target[0] - self.v, self.body.max_acceleration * dt)
        self.w += clip(target[1] - self.w, self.body.max_angular_acceleration * dt)
        return self.v, self.w


def wheel_speeds(v: float, w: float, body: Body = HUSKY) -> tuple[float, float]:
    """(m/s, rad/s) -> (left, right) wheel speeds in rad/s."""
    half = body.track * body.separation_multiplier / 2
    return (v - w * half) / body.wheel_radius, (v + w * half) / body.wheel_radius


class Odometry:
    """Dead reckoning from the wheels' turning, in metres and radians, from a start pose."""

    def __init__(self, body: Body, start: tuple[float, float, float]):
        self.body = body
        self.pose = start
        self.distance = 0.0  # metres driven, forward or back

    def update(self, left: float, right: float) -> None:
        """`left`, `right`: how far each side's wheels turned since the last update, radians."""
        r = self.body.wheel_radius
        forward = (left + right) / 2 * r
        turn = (right - left) * r / (self.body.track * self.body.separation_multiplier)
        self.distance += abs(forward)
        x, y, heading = self.pose
        mid = heading + turn / 2  # the chord of a short arc points along its mean heading
        self.pose = (x + forward * math.cos(mid), y + forward * math.sin(mid), heading + turn)


def wrap(angle: float) -> float:
    """An angle in [-pi, pi)."""
    return (angle + math.pi) % (2 * math.pi) - math.pi


def to_arena_pose(pose: tuple[float, float, float], units: Units) -> list[float]:
    """(x m, y m, heading rad) -> [x, y, heading] in arena units, heading wrapped."""
    return [pose[0] / units.metres_per_unit, pose[1] / units.metres_per_unit, wrap(pose[2])]


def from_arena_pose(pose: tuple[float, float, float], units: Units) -> tuple[float, float, float]:
    return pose[0] * units.metres_per_unit, pose[1] * units.metres_per_unit, pose[2]
