"""A real agent (python -m robot_agent, husky.toml) drives the Husky through the driver, and
its kill stops it: the distance driven after the kill is what its command timeout allows."""

from __future__ import annotations

import math
import os
import signal
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed: pip install './examples/husky-driver[sim]'")

import swarm_bus  # noqa: E402
from swarm_bus import Sensors, keys  # noqa: E402

SCENARIO = Path(__file__).resolve().parents[1] / "husky.toml"
MAX_SPEED = 40.0  # husky.toml's bodies.husky.max_speed, units per tick
COMMAND_TIMEOUT_TICKS = 5  # the driver's default 0.5 s at 10 Hz
RAMP_TICKS = 2  # 0.4 m/s down at 3 m/s^2 is 0.13 s


class Poses:
    """Every pose the driver publishes, heard on a session of the test's own."""

    def __init__(self, hub: str, swarm_id: str):
        self.lock = threading.Lock()
        self.poses: list[list[float]] = []
        self._session = swarm_bus.open_session(swarm_bus.SessionOptions(mode="client", connect=[hub]))
        session = self._session.__enter__()
        self._sub = session.declare_subscriber(keys.sensors(swarm_id, "r0"), self._on_sample)

    def _on_sample(self, sample) -> None:
        pose = swarm_bus.decode(bytes(sample.payload.to_bytes()), Sensors).pose
        with self.lock:
            self.poses.append(list(pose))

    def snapshot(self) -> list[list[float]]:
        with self.lock:
            return list(self.poses)

    def close(self) -> None:
        self._sub.undeclare()
        self._session.__exit__(None, None, None)


def path_length(poses: list[list[float]]) -> float:
    return sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(poses, poses[1:]))


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"no {what} in {timeout:g} s"
        time.sleep(0.05)


def test_an_agent_drives_the_husky_and_its_kill_stops_it(start, hub, swarm_id):
    poses = Poses(hub, swarm_id)
    try:
        driver = start([sys.executable, "-m", "husky_driver", "--robot", "r0", "--swarm-id", swarm_id,
                        "--zenoh-mode", "client", "--connect", hub], "driver")
        agent = start([sys.executable, "-m", "robot_agent", "--id", "r0", "--scenario", str(SCENARIO),
                       "--swarm-id", swarm_id, "--zenoh-mode", "client", "--connect", hub], "agent")
        wait_for(lambda: path_length(poses.snapshot()) > 300.0, 60, "30 cm driven by the agent")
        os.killpg(agent.pid, signal.SIGKILL)
        killed_at = len(poses.snapshot())
        # then it stands: ten messages in a row still (to Bullet's creep of a few microns)
        wait_for(lambda: len(poses.snapshot()) > killed_at + 10
                 and path_length(poses.snapshot()[-11:]) < 0.1, 30, "standing after the kill")
        after = path_length(poses.snapshot()[killed_at - 1:])
        assert after <= MAX_SPEED * (COMMAND_TIMEOUT_TICKS + RAMP_TICKS + 1), after
        assert driver.poll() is None, Path(driver.log_path).read_text()
    finally:
        poses.close()
