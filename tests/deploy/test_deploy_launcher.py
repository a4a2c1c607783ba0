"""The launcher of `swarm up` with stand-in processes (deploy_fake.py): the run folder,
process exits in the report, failures, Ctrl-C, and that no process outlives it."""

from __future__ import annotations

import ast
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from tests.helpers import REPO, kill_tree, wait_until

RUNNER = str(Path(__file__).with_name("deploy_run_fake.py"))
SMALL = 'name = "small"\nticks = 100\n[[robots]]\nname = "r"\ncount = 3\n'


# Every launcher a test starts, so that teardown kills it even when an assertion or a
# wait_until raised before the test's own finish()/kill.
_started: list[subprocess.Popen] = []


def launch(tmp_path, *args, ticks=None):
    sc = tmp_path / "small.toml"
    sc.write_text(SMALL)
    out = tmp_path / "run"
    cmd = [sys.executable, RUNNER, str(sc), str(out), *args] + (["--ticks", str(ticks)] if ticks else [])
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    _started.append(p)
    return p, out


def kill_launcher(p: subprocess.Popen) -> None:
    kill_tree(p)
    if p.stdout is not None:
        p.stdout.close()


@pytest.fixture(autouse=True)
def _kill_launchers_at_teardown():
    try:
        yield
    finally:
        while _started:
            kill_launcher(_started.pop())


def descendants(p) -> list[psutil.Process]:
    try:
        return psutil.Process(p.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def finish(p, timeout=60) -> tuple[int, str]:
    try:
        text, _ = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            kill_launcher(p)
    return p.returncode, text.decode(errors="replace")


def assert_all_gone(pids):
    def gone(pid):
        try:
            return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True
    wait_until(lambda: all(gone(pid) for pid in pids), 5, what=f"no survivor among {pids}")


def watch_children(p, want: int, timeout=30) -> list[int]:
    """The pids of the launcher's children once `want` of them run (collected before the end)."""
    return [c.pid for c in wait_until(lambda: (lambda cs: cs if len(cs) >= want else None)(descendants(p)), timeout,
                                      what=f"{want} children")]


def wait_for_monitor_tick(out: Path, tick: int, timeout: float) -> None:
    """Listen on the run's bus (swarm id and endpoint from the world's logged arguments) until the
    monitor has reported `tick`: the launcher, subscribed to the same status, then has a tick > 0."""
    from swarm_bus import MonitorStatus, SessionOptions, keys, open_bus, security

    line = next(ln for ln in (out / "logs" / "world.log").read_text().splitlines() if "starting pid" in ln)
    args = ast.literal_eval(line[line.index(" args [") + len(" args "):])
    swarm_id, hub = args[args.index("--swarm-id") + 1], args[args.index("--connect") + 1]
    seen = [-1]

    def on_status(m, k):
        seen[0] = max(seen[0], m.tick)
    opts = SessionOptions(mode="peer", connect=[hub])
    if (out / "credentials").is_dir():  # the hub admits only the run's principals: listen as the operator's
        opts = security.with_identity(opts, security.load_credentials(out / "credentials"), "cli")
    with open_bus(opts, swarm_id, "test-listener") as bus:
        bus.subscribe(keys.monitor_status(swarm_id), on_status, expect=MonitorStatus)
        wait_until(lambda: seen[0] >= tick, timeout, what=f"the monitor to report tick {tick}")


def exit_pids(report) -> list[int]:
    return [e["pid"] for proc in report["processes"].values() for e in proc["exits"]]


@pytest.mark.integration
@pytest.mark.parametrize("topology", ["mesh", "router", "star"])
def test_a_run_leaves_its_folder_and_no_process(tmp_path, topology):
    router = topology == "router"
    p, out = launch(tmp_path, *{"mesh": ["--mesh"], "router": ["--router"], "star": []}[topology])
    code, text = finish(p)
    assert code == 0, text
    rep = json.loads((out / "report.json").read_text())
    names = {"world", "monitor", "robot/r0", "robot/r1", "robot/r2"} | ({"router"} if router else set())
    assert set(rep["processes"]) == names
    assert all(v["unexpected_exits"] == 0 for v in rep["processes"].values())
    assert rep["launcher"]["exit_code"] == 0 and rep["launcher"]["router"] is router
    assert rep["complete"] is True  # the monitor's report, with the launcher's sections added
    assert json.loads((out / "scenario.json").read_text())["ticks"] == 100
    for n in names:
        log = (out / "logs" / (n.replace("/", "-") + ".log")).read_text()
        assert f" {n} | " in log and ("starting pid" in log or "listening on" in log)
    robot_log = (out / "logs" / "robot-r1.log").read_text()
    assert "--id r1" in robot_log and ("--zenoh-mode client" in robot_log) is (topology != "mesh") and "--incarnation 0" in robot_log
    assert rep["launcher"]["topology"] == {"mesh": "peer mesh", "router": "router process", "star": "star (hub is a router)"}[topology]
    assert f"report: {out / 'report.json'}" in text.replace("\n", "")
    assert_all_gone(exit_pids(rep))


@pytest.mark.integration
def test_a_robot_crash_is_reported_and_the_run_goes_on(tmp_path):
    """The run goes on without the robot (ALLIANCE tolerates it), but no fault explains the
    exit: the run fails with process_crashed (issue 26: it used to end `outcome: ok`)."""
    p, out = launch(tmp_path, "--robot-args", "--crash-at 40 --crash-id r1")
    code, text = finish(p)
    assert code == 1, text
    rep = json.loads((out / "report.json").read_text())
    r1 = rep["processes"]["robot/r1"]
    assert r1["unexpected_exits"] == 1 and r1["exits"][0]["returncode"] == 3
    assert rep["processes"]["robot/r0"]["unexpected_exits"] == 0
    (crash,) = rep["crashes"]
    assert (crash["process"], crash["incarnation"], crash["exit_code"]) == ("robot/r1", 0, 3)
    assert rep["outcome"] == "failed" and "process_crashed" in [q["code"] for q in rep["problems"]]
    assert "problem: process_crashed: robot/r1 (incarnation 0) exited with code 3" in " ".join(text.split())
    assert_all_gone(exit_pids(rep))


@pytest.mark.integration
def test_a_world_failure_fails_the_run_but_still_writes_the_report(tmp_path):
    p, out = launch(tmp_path, "--world-args", "--crash-at 30")
    code, text = finish(p)
    assert code == 1, text
    assert "world exited unexpectedly with code 3" in text
    rep = json.loads((out / "report.json").read_text())
    assert rep["launcher"]["exit_code"] == 1 and "world" in rep["launcher"]["failure"]
    assert rep["complete"] is False  # the monitor was stopped and wrote what it had
    assert_all_gone(exit_pids(rep))


@pytest.mark.integration
def test_ctrl_c_stops_everything_and_writes_the_report(tmp_path):
    p, out = launch(tmp_path, "--world-args", "--rate 20", ticks=2000)
    pids = watch_children(p, 5)
    wait_until(lambda: (out / "logs" / "world.log").exists() and "starting pid" in (out / "logs" / "world.log").read_text(),
               30, what="the world to start")
    wait_for_monitor_tick(out, 3, 30)  # not a fixed sleep: the world may take seconds to start ticking
    p.send_signal(signal.SIGINT)
    code, text = finish(p, timeout=40)
    assert code == 130, text  # the shell's code for Ctrl-C: `swarm up && next` stops there
    rep = json.loads((out / "report.json").read_text())
    assert rep["launcher"]["interrupted"] is True
    assert 0 < rep["launcher"]["last_tick"] < 2000
    # stopped on purpose, not failed
    assert rep["outcome"] == "stopped" and rep["launcher"]["stopped_by"] == "Ctrl-C", rep["problems"]
    assert "outcome: stopped" in text
    assert_all_gone(pids + exit_pids(rep))


@pytest.mark.integration
def test_ctrl_c_during_start_up(tmp_path):
    p, out = launch(tmp_path, "--robot-args", "--start-delay 60")
    pids = watch_children(p, 4)  # the monitor and the first robots, still starting
    time.sleep(0.5)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    code, text = finish(p, timeout=40)
    assert code == 130, text
    assert time.monotonic() - t0 < 20
    rep = json.loads((out / "report.json").read_text())
    assert rep["launcher"]["interrupted"] is True
    assert_all_gone(pids + exit_pids(rep))


@pytest.mark.integration
def test_sigkill_of_the_launcher_leaves_no_child(tmp_path):
    p, out = launch(tmp_path, "--world-args", "--rate 20", ticks=2000)
    pids = watch_children(p, 5)
    p.kill()
    p.wait(5)
    assert_all_gone(pids)
