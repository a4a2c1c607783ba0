"""The Husky driver as a real process over real Zenoh, played against by `swarm check-driver`:
every check passes; with --ignore-stop (it keeps driving when its agent's token goes)
exactly agent-gone fails."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed: pip install './examples/husky-driver[sim]'")

# Standing, Bullet's contacts let the Husky creep about 2.4 um a tick (0.0024 units of 1 mm):
# the odometry's noise at rest, which check-driver's default of 0.001 units would call moving.
STANDING_NOISE = "0.01"


def driver_argv(hub: str, swarm_id: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "husky_driver", "--robot", "r0", "--swarm-id", swarm_id, "--zenoh-mode", "client",
            "--connect", hub, *extra]


def check_driver_argv(hub: str, swarm_id: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", "check-driver", "--robot", "r0", "--swarm-id", swarm_id,
            "--zenoh-mode", "client", "--connect", hub, "--position-noise", STANDING_NOISE, "--duration", "1", "--json",
            *extra]


def log(p) -> str:
    return Path(p.log_path).read_text(errors="replace")[-3000:]


def test_the_husky_passes_every_check_and_without_the_stop_on_agent_gone_fails_only_that(start, hub, swarm_id):
    """Both drivers at once, on swarm ids of their own: the script is ~12 s of wall time each."""
    correct, ignoring = swarm_id + "ok", swarm_id + "ignore"
    drivers = {
        correct: start(driver_argv(hub, correct), "driver"),
        # its command timeout (0.8 s) stops it within check-driver's 1.5 s silence limit but
        # well after the 0.5 s in which the token's loss must stop it: only that rule is missing
        ignoring: start(driver_argv(hub, ignoring, "--ignore-stop", "--command-timeout", "0.8"), "driver-ignore-stop"),
    }
    checks = {
        correct: start(check_driver_argv(hub, correct), "check"),
        ignoring: start(check_driver_argv(hub, ignoring, "--command-timeout", "1.5"), "check-ignore-stop"),
    }
    for p in checks.values():
        p.wait(120)
    reports = {sid: json.loads(Path(p.out_path).read_text() or "{}") for sid, p in checks.items()}
    assert all(reports.values()), {sid: Path(p.log_path).read_text() for sid, p in checks.items()}
    ok, bad = reports[correct], reports[ignoring]
    assert checks[correct].returncode == 0 and ok["passed"], (json.dumps(ok["checks"], indent=1), log(drivers[correct]))
    assert [c["name"] for c in ok["checks"]] == ["schema", "rate", "jitter", "latency", "stop", "silence", "liveliness",
                                                 "agent-gone", "restart"]
    assert ok["messages"]["invalid"] == 0 and ok["messages"]["sensors"] > 80
    assert checks[ignoring].returncode == 1 and bad["failed"] == ["agent-gone"], (
        json.dumps(bad["checks"], indent=1), log(drivers[ignoring]))
    for p in drivers.values():
        assert p.poll() is None, log(p)  # still serving: it outlives its agents

