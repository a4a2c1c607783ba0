"""Processes started by hand, as on several hosts (issue 18): a `swarm router`, the robots, the
world and the monitor each started on its own. The world waits for the monitor (saying so),
so the first tick is recorded; every process exits by itself at the end of the run; a robot
whose world never comes exits after --world-timeout; `swarm fault` says what the monitor
answered and exits 2 when it rejects the fault, as invalid or because no supervisor can carry it out."""

from __future__ import annotations

import subprocess
import sys

import pytest

from monitor import read_records
from robot_agent._process import WORLD_GONE_EXIT, WorldWatch
from swarm_bus import dump_scenario, parse_scenario
from tests.helpers import REPO, wait_until

pytestmark = pytest.mark.integration


def scenario(tmp_path, ticks=60):
    sc = parse_scenario({"name": "by-hand", "ticks": ticks, "seed": 7, "robots": [{"name": "r", "count": 2}],
                         "world": {"targets": 3}, "monitor": {"plots": False}})
    path = tmp_path / "scenario.json"
    dump_scenario(sc, path)
    return path


def hub(spawn, port, swarm_id):
    ep = f"tcp/127.0.0.1:{port}"
    spawn("deploy.cli", "router", "--listen", ep, "--insecure", "--swarm-id", swarm_id, name="router")
    return ["--zenoh-mode", "client", "--connect", ep, "--connect-timeout-ms", "-1"]


def fault(swarm_id, client, *args):
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "fault", *args, "--swarm-id", swarm_id, *client,
                        "--wait", "20"], cwd=REPO, capture_output=True, text=True, timeout=90)
    return p.returncode, p.stdout + p.stderr


def test_hand_started_processes_wait_for_each_other_and_exit_at_the_end(tmp_path, spawn, port, swarm_id):
    sc = scenario(tmp_path)
    out = tmp_path / "run"
    client = hub(spawn, port, swarm_id)
    common = ["--scenario", str(sc), "--swarm-id", swarm_id, *client]
    robots = [spawn("robot_agent", "--id", r, *common, name=f"robot-{r}") for r in ("r0", "r1")]
    world = spawn("world_service", *common, "--out", str(out), name="world")
    # no monitor yet: the world says what it waits for, and does not tick
    wait_until(lambda: "waiting for the monitor" in spawn.log(world), 60, what="the world naming the monitor")
    assert not (out / "world.ckpt.0").exists()  # it checkpoints at every tick it starts: none yet
    monitor = spawn("monitor", *common, "--out", str(out), name="monitor")
    for p in (world, monitor, *robots):  # nobody stops them: each ends by itself
        assert p.wait(timeout=120) == 0, spawn.log(p)[-3000:]
    truths = [r["m"]["tick"] for r in read_records(out / "trace.rec") if r["rec"] == "truth"]
    assert truths[:1] == [0] and len(truths) == 60  # recorded from the first tick
    assert "end of the run" in spawn.log(robots[0])


def test_a_robot_with_no_world_exits_after_its_world_timeout(tmp_path, spawn, port, swarm_id):
    sc = scenario(tmp_path)
    client = hub(spawn, port, swarm_id)
    robot = spawn("robot_agent", "--id", "r0", "--scenario", str(sc), "--swarm-id", swarm_id, *client,
                  "--world-timeout", "2", name="robot-r0")
    assert robot.wait(timeout=60) == WORLD_GONE_EXIT, spawn.log(robot)[-2000:]
    assert "no world on the bus" in spawn.log(robot)


def test_world_watch_counts_absence_on_its_injected_clock():
    now = [0.0]
    w = WorldWatch(10.0, now=lambda: now[0])
    now[0] = 9.9
    assert not w.gone()
    now[0] = 10.1
    assert w.gone()  # never seen
    w.alive(True)
    now[0] = 1000.0
    assert not w.gone()  # present, however long
    w.alive(False)
    now[0] = 1005.0
    w.heard()  # a clock of a world whose token is gone (a lease race): still there
    now[0] = 1014.0
    assert not w.gone()
    now[0] = 1015.5
    assert w.gone()
    assert not WorldWatch(0.0, now=lambda: 1e9).gone()  # 0 = wait forever


def test_swarm_fault_waits_for_the_monitors_answer(tmp_path, spawn, port, swarm_id):
    sc = scenario(tmp_path)
    client = hub(spawn, port, swarm_id)
    common = ["--scenario", str(sc), "--swarm-id", swarm_id, *client]
    spawn("monitor", *common, "--out", str(tmp_path / "run"), name="monitor")  # no supervisor, no world
    code, text = fault(swarm_id, client, "kill", "r9")
    assert code == 2 and "rejected by the monitor" in text and "unknown robot" in text, text
    code, text = fault(swarm_id, client, "kill", "r0")
    assert code == 2 and "no supervisor" in text, text  # nobody could carry it out: refused, nothing changed
    code, text = fault(swarm_id, client, "loss", "r0", "--param", "probability=0.5")
    assert code == 0 and "accepted: loss r0" in text, text
