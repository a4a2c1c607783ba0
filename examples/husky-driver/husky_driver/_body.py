"""The Husky in PyBullet (DIRECT mode: no window): wheels driven by velocity motors at the
twist the acceleration ramp allows, and its pose read back as wheel odometry or as a
tracking system would see it. Imports pybullet, not Zenoh."""

from __future__ import annotations

import contextlib
import os
from typing import Iterator

from ._drive import HUSKY, Body, Odometry, Ramp, wheel_speeds

PHYSICS_HZ = 240.0  # Bullet's default step, at most: a tick is a whole number of steps
WHEEL_TORQUE = 100.0  # N m per wheel motor: enough to skid-steer its ~50 kg on the spot
URDF = "husky/husky.urdf"


class SimulatorMissing(Exception):
    """pybullet is not installed."""


@contextlib.contextmanager
def quiet_stdio() -> Iterator[None]:
    """Bullet's C code prints its build time and URDF warnings on fd 1 and 2: keep the driver's log readable."""
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def import_pybullet():
    try:
        with quiet_stdio():
            import pybullet
            import pybullet_data
    except ImportError as e:
        raise SimulatorMissing("pybullet is not installed (pip install 'husky-driver[sim]')") from e
    return pybullet, pybullet_data


class Husky:
    """One Husky on a plane, in its own physics client. `start` is (x m, y m, heading rad); `tick`
    the driver's tick in seconds."""

    def __init__(self, start: tuple[float, float, float], pose: str = "odometry", body: Body = HUSKY,
                 tick: float = 0.1):
        self.p, data = import_pybullet()
        self.body, self.pose_source = body, pose
        self.dt = tick / max(1, round(tick * PHYSICS_HZ))
        p = self.p
        with quiet_stdio():
            self.client = p.connect(p.DIRECT)
            p.setAdditionalSearchPath(data.getDataPath(), physicsClientId=self.client)
            p.setGravity(0, 0, -9.81, physicsClientId=self.client)
            p.setTimeStep(self.dt, physicsClientId=self.client)
            p.loadURDF("plane.urdf", physicsClientId=self.client)
            self.id = p.loadURDF(URDF, [start[0], start[1], 0.2], p.getQuaternionFromEuler([0, 0, start[2]]),
                                 physicsClientId=self.client)
        names = {p.getJointInfo(self.id, j, physicsClientId=self.client)[1].decode(): j
                 for j in range(p.getNumJoints(self.id, physicsClientId=self.client))}
        # the order wheel_speeds' (left, right) pair is spread over
        self.wheels = [names[n] for n in
                       ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")]
        self.ramp = Ramp(body)
        # standing, the wheels' velocity motors at 0 let the body creep about 2.4 um a tick (a
        # Bullet contact artefact, the same at 10x the torque or 4x the solver iterations;
        # holding the wheels' angles instead rocks them by up to 67 um after a turn)
        self._drive(0.0, 0.0)
        for _ in range(round(1.0 / self.dt)):  # a second to drop onto its wheels and settle
            p.stepSimulation(physicsClientId=self.client)
        self.odometry = Odometry(body, self.tracked_pose())
        self._angles = self._wheel_angles()
        self.steps = 0

    def _wheel_angles(self) -> list[float]:
        return [s[0] for s in self.p.getJointStates(self.id, self.wheels, physicsClientId=self.client)]

    def _drive(self, v: float, w: float) -> None:
        left, right = wheel_speeds(v, w, self.body)
        self.p.setJointMotorControlArray(self.id, self.wheels, self.p.VELOCITY_CONTROL,
                                         targetVelocities=[left, right, left, right], forces=[WHEEL_TORQUE] * 4,
                                         physicsClientId=self.client)

    def advance(self, target: tuple[float, float], seconds: float) -> None:
        """Drive toward the twist `target` (m/s, rad/s) for `seconds` of simulated time."""
        for _ in range(max(1, round(seconds / self.dt))):
            self._drive(*self.ramp.step(target, self.dt))
            self.p.stepSimulation(physicsClientId=self.client)
            self.steps += 1
            angles = self._wheel_angles()
            turned = [a - b for a, b in zip(angles, self._angles)]
            self._angles = angles
            self.odometry.update((turned[0] + turned[2]) / 2, (turned[1] + turned[3]) / 2)

    def tracked_pose(self) -> tuple[float, float, float]:
        """Where the body really is (what a motion-capture system would report)."""
        pos, q = self.p.getBasePositionAndOrientation(self.id, physicsClientId=self.client)
        return pos[0], pos[1], self.p.getEulerFromQuaternion(q)[2]

    def pose(self) -> tuple[float, float, float]:
        return self.odometry.pose if self.pose_source == "odometry" else self.tracked_pose()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.p.disconnect(physicsClientId=self.client)

