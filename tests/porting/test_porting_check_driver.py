"""`swarm check-driver` against live drivers over real Zenoh: the world service in
realtime passes; each of our broken drivers fails its own check by name."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import swarm_bus
from tests.helpers import REPO

pytestmark = pytest.mark.integration

HERE = Path(__file__).parent


@pytest.fixture
def hub(port):
    """A router session in the test: the driver and both of check-driver's incarnations are its clients."""
    endpoint = f"tcp/127.0.0.1:{port}"
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="router", listen=[endpoint])):
        yield endpoint


def check_driver_argv(hub: str, swarm_id: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "deploy.cli", "check-driver", "--robot", "r0", "--swarm-id", swarm_id,
            "--zenoh-mode", "client", "--connect", hub, "--duration", "1.0", "--restart-timeout", "3",
            "--command-timeout", "0.8", "--json", *extra]


def check_driver(hub: str, swarm_id: str, *extra: str) -> tuple[int, dict, str]:
    p = subprocess.run(check_driver_argv(hub, swarm_id, *extra), cwd=REPO, capture_output=True, text=True, timeout=90)
    return p.returncode, json.loads(p.stdout), p.stderr


def test_the_world_service_in_realtime_passes(spawn, hub, swarm_id, tmp_path):
    world = spawn("world_service", "--scenario", str(HERE / "porting.toml"), "--swarm-id", swarm_id, "--zenoh-mode", "client",
                  "--connect", hub, "--out", str(tmp_path / "run"), "--monitor-timeout", "0", name="world")
    rc, rep, err = check_driver(hub, swarm_id)
    assert rc == 0, (json.dumps(rep, indent=1), err, spawn.log(world)[-2000:])
    assert rep["failed"] == [] and [c["name"] for c in rep["checks"]] == [
        "schema", "rate", "jitter", "latency", "stop", "silence", "liveliness", "agent-gone", "restart"]
    assert rep["messages"]["invalid"] == 0 and rep["messages"]["sensors"] > 40


# Each flag breaks one part of the contract; the check named after it, and only it, fails.
# (driver flags, check-driver flags): the driver that ignores its agent's exit keeps a
# silence watchdog of 1.2 s, within the check's 1.5 s, so only the token rule is missing.
BROKEN = {
    "schema": (["--bad-schema"], []),
    "rate": (["--slow"], []),
    "jitter": (["--jitter"], []),
    "stop": (["--ignore-stop"], []),
    "silence": (["--no-silence-stop"], []),
    "liveliness": (["--no-token"], []),
    "agent-gone": (["--ignore-agent-gone", "--command-timeout", "1.2"], ["--command-timeout", "1.5"]),
    "restart": (["--no-restart"], []),
}


def test_each_broken_driver_fails_its_own_check(spawn, hub, swarm_id):
    """All eight at once (a swarm id each, so they never cross): the script is a fixed
    ~10 s of wall time, and one after the other they cost a minute and more."""
    checks = {}
    for check, (driver_flags, check_flags) in BROKEN.items():
        sid = f"{swarm_id}{check.replace('-', '')}"
        spawn("tests.porting.broken_driver", "--robot", "r0", "--swarm-id", sid, "--zenoh-mode", "client", "--connect", hub,
              *driver_flags, name=f"driver-{check}")
        checks[check] = subprocess.Popen(check_driver_argv(hub, sid, *check_flags), cwd=REPO, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    wrong = {}
    try:
        for check, p in checks.items():
            out, err = p.communicate(timeout=120)
            rep = json.loads(out)
            if p.returncode != 1 or rep["failed"] != [check] or f"failed checks: {check}" not in err:
                wrong[check] = (p.returncode, rep["failed"], [c["detail"] for c in rep["checks"] if not c["passed"]])
    finally:
        for p in checks.values():
            if p.poll() is None:
                p.kill()
                p.wait(10)
    assert not wrong, f"broken drivers that did not fail exactly their own check: {wrong}"


def test_the_correct_driver_passes(spawn, hub, swarm_id):
    """The ablation twin of the broken ones: the same driver without a flag passes every check."""
    spawn("tests.porting.broken_driver", "--robot", "r0", "--swarm-id", swarm_id, "--zenoh-mode", "client",
          "--connect", hub, name="driver")
    rc, rep, err = check_driver(hub, swarm_id)
    assert rc == 0 and rep["passed"], json.dumps(rep["checks"], indent=1)


def test_bad_arguments_exit_2_and_start_nothing():
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "check-driver", "--robot", "r/0"], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "robot id" in p.stderr


def test_no_driver_is_one_line_not_eight_failures(hub, swarm_id):
    p = subprocess.run(check_driver_argv(hub, swarm_id, "--wait", "1"), cwd=REPO, capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 1 and p.stdout == "", p.stdout
    assert p.stderr.strip() == (f"swarm check-driver: no sensors from r0 on swarm '{swarm_id}' in 1 s: is its driver "
                                "running, on this swarm id and router?")


def test_an_unreachable_router_is_one_line(port):
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "check-driver", "--robot", "r0", "--zenoh-mode", "client",
                        "--connect", f"tcp/127.0.0.1:{port}"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert p.returncode == 1 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.startswith(f"swarm check-driver: cannot reach the bus at tcp/127.0.0.1:{port}"), p.stderr
