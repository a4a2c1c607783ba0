"""A real robot among simulated ones (mixed.toml): the Husky's driver reports its pose to the
world (--external-body), which places h0 among nine simulated teammates and ten targets and
senses for its agent. `swarm up` in realtime with a kill of r3 and a kill of h0's agent: the
run is whole, all ten robots are scored, both kills are detected by teammates, and the Husky
stops once its agent is gone."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pybullet", reason="pybullet is not installed: pip install './examples/husky-driver[sim]'")

HERE = Path(__file__).resolve().parents[1]
REPO = HERE.parents[1]
TICKS = 260  # h0's agent is killed at 200: 6 s of run after it
KILL_H0 = 200
STOP_TICKS = 15  # the driver's command timeout (0.5 s) and its ramp down, with room for load


def wait_for_run_file(out: Path, timeout: float) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            info = json.loads((out / "run.json").read_text())
            if info.get("endpoint") and info.get("credentials"):
                return info
        except (OSError, ValueError):
            pass
        time.sleep(0.2)
    raise AssertionError(f"no hub endpoint in {out / 'run.json'} after {timeout:g} s")


def truths(out: Path) -> list[dict]:
    from monitor import read_records

    return [r["m"] for r in read_records(out / "trace.rec") if r.get("rec") == "truth"]


def test_a_husky_among_nine_simulated_robots(start, tmp_path):
    out = tmp_path / "run"
    up = start([sys.executable, "-m", "deploy.cli", "up", str(HERE / "mixed.toml"), "--out", str(out), "--ticks", str(TICKS),
                "--no-progress"], "up")
    try:
        info = wait_for_run_file(out, 120)
        creds = Path(info["credentials"])
        driver = start([sys.executable, "-m", "husky_driver", "--robot", "h0", "--swarm-id", info["swarm_id"],
                        "--external-body", "--zenoh-mode", "client", "--connect", info["endpoint"],
                        "--user", "driver-h0", "--password-file", str(creds / "driver-h0.password")], "driver")
        code = up.wait(240)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
    text = Path(up.log_path).read_text(errors="replace") + Path(up.out_path).read_text(errors="replace")
    assert code == 0, text[-3000:] + "\ndriver:\n" + Path(driver.log_path).read_text(errors="replace")[-2000:]
    report = json.loads((out / "report.json").read_text())
    ids = ["h0"] + [f"r{i}" for i in range(9)]
    assert sorted(report["cmommt"]["per_robot"]) == sorted(ids)
    detected = {d["robot"] for d in report["detections"]}
    assert {"r3", "h0"} <= detected, report["detections"]
    world = json.loads((out / "world.json").read_text())
    h0 = world["external_bodies"]["h0"]
    assert h0["ticks_placed"] > KILL_H0 // 2 and h0["pose_age_max_s"] < 1.0, h0
    # the Husky moved under its agent, and stood still once the agent was gone
    rows = truths(out)
    i = rows[0]["robot_ids"].index("h0")
    pose = {r["tick"]: r["poses"][i] for r in rows}
    ages = [r["pose_age"]["h0"] for r in rows if "h0" in r.get("pose_age", {})]
    assert ages and max(ages) < 1.0  # the age of the pose used, per tick, is in the trace
    moving = [t for t in range(1, KILL_H0) if t in pose and t - 1 in pose
              and math.dist(pose[t][:2], pose[t - 1][:2]) > 1.0]
    assert len(moving) > 20, "the Husky never drove"
    after = [pose[t] for t in range(KILL_H0 + STOP_TICKS, TICKS) if t in pose]
    assert len(after) > 10 and max(math.dist(p[:2], after[0][:2]) for p in after) < 5.0, after[:3]
