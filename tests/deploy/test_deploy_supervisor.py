"""The supervisor with real child processes: logs, signals, restarts over the bus, and no survivors."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from deploy.supervisor import ProcessSpec, Supervisor
from tests.helpers import wait_until

CHILD = str(Path(__file__).with_name("deploy_child.py"))


def child(name: str, *args: str, robot: bool = False) -> ProcessSpec:
    return ProcessSpec(name, [sys.executable, CHILD, "--name", name, *args], incarnation_flag=robot)


def gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.fixture
def sup(tmp_path):
    s = Supervisor(tmp_path / "logs", stop_timeout=2.0)
    yield s
    s.close()


def test_output_goes_to_a_log_per_process_with_a_prefix(sup, tmp_path):
    c = sup.start(child("robot/a", "--exit-after", "0.2", "--code", "3", robot=True))
    wait_until(lambda: c.exits, 10, what="exit")
    log = (tmp_path / "logs" / "robot-a.log").read_text()
    lines = [l for l in log.splitlines() if "hello from" in l or "stderr" in l]
    assert len(lines) == 2
    for l in lines:
        assert " robot/a | " in l  # time, name, then the child's own line
    assert "incarnation 0" in log
    rec = c.exits[0]
    assert (rec.returncode, rec.expected, rec.reason) == (3, False, "unexpected")


def test_kill_stop_pause_resume(sup, tmp_path):
    a = sup.start(child("a"))
    b = sup.start(child("b"))
    # "hello" is printed once the child's SIGTERM handler is installed
    wait_until(lambda: all("hello from" in (tmp_path / "logs" / f"{n}.log").read_text() for n in "ab"), 20, what="children up")
    sup.signal("a", "pause")
    wait_until(lambda: psutil.Process(a.pid).status() == psutil.STATUS_STOPPED, 5, what="stopped")
    sup.signal("a", "resume")
    wait_until(lambda: psutil.Process(a.pid).status() != psutil.STATUS_STOPPED, 5, what="running again")
    sup.signal("a", "stop")
    wait_until(lambda: a.exits, 10, what="a exits on SIGTERM")
    assert a.exits[0].returncode == 0 and a.exits[0].expected  # the child's handler exits cleanly
    sup.signal("b", "pause")
    sup.signal("b", "kill")  # a paused process can be killed
    wait_until(lambda: b.exits, 10, what="b killed")
    assert b.exits[0].returncode == -signal.SIGKILL and b.exits[0].reason == "kill requested"
    with pytest.raises(RuntimeError, match="not running"):
        sup.signal("b", "pause")
    with pytest.raises(KeyError, match="supervised: a, b"):
        sup.signal("nobody", "kill")


def test_restart_without_bus_bumps_the_incarnation(sup, tmp_path):
    r = sup.start(child("robot/r1", robot=True))
    pid0 = r.pid
    sup.restart("robot/r1", {"body": "genghis", "controller": "local"}, wait_live=False)
    assert r.pid != pid0 and r.incarnation == 1
    wait_until(lambda: "incarnation 1 body=genghis controller=local" in (tmp_path / "logs" / "robot-r1.log").read_text(), 10)
    assert r.exits[0].reason == "restart requested"
    sup.restart("robot/r1", wait_live=False)  # the replacement body and controller stay
    wait_until(lambda: "incarnation 2 body=genghis" in (tmp_path / "logs" / "robot-r1.log").read_text(), 10)


def test_close_leaves_nothing_even_a_child_that_ignores_sigterm(tmp_path):
    before = {p.pid for p in psutil.Process().children(recursive=True)}  # an earlier test's (multiprocessing's tracker)
    s = Supervisor(tmp_path / "logs", stop_timeout=0.5)
    stubborn = s.start(child("stubborn", "--ignore-term", "--grandchild"))
    paused = s.start(child("paused"))
    found = wait_until(lambda: re.search(r"\| grandchild (\d+)", (tmp_path / "logs" / "stubborn.log").read_text()), 10, what="grandchild")
    grand = int(found.group(1))
    s.signal("paused", "pause")
    pids = [stubborn.pid, paused.pid, grand]
    t0 = time.monotonic()
    s.close()
    assert time.monotonic() - t0 < 10
    for pid in pids:
        # SIGKILL to the group is delivered asynchronously: the grandchild (no child of close's to
        # reap) may still be on its way out for a moment on a loaded machine (seen in CI: gone(1621))
        wait_until(lambda: gone(pid), 5, what=f"pid {pid} gone")
    assert all(gone(p.pid) for p in psutil.Process().children(recursive=True) if p.pid not in before)


SCRIPT = """
import sys, time
sys.path.insert(0, {repo!r})
from deploy.supervisor import Supervisor, ProcessSpec
s = Supervisor({logs!r})
c = s.start(ProcessSpec("victim", [sys.executable, {child!r}, "--name", "victim"]))
print(c.pid, flush=True)
time.sleep(600)
"""


def readline_within(stream, timeout: float) -> bytes:
    """One line from a child's pipe, or an AssertionError after `timeout` s (a bare readline
    would hang the test forever if the child never prints)."""
    line: list[bytes] = []
    reader = threading.Thread(target=lambda: line.append(stream.readline()), daemon=True)
    reader.start()
    wait_until(lambda: line, timeout, what="the launcher to print its child's pid")
    return line[0]


def test_children_die_when_the_launcher_is_sigkilled(tmp_path):
    repo = str(Path(__file__).resolve().parents[2])
    code = SCRIPT.format(repo=repo, logs=str(tmp_path / "logs"), child=CHILD)
    launcher = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, start_new_session=True)
    try:
        pid = int(readline_within(launcher.stdout, 30))
        assert not gone(pid)
        launcher.kill()
        launcher.wait(5)
        wait_until(lambda: gone(pid), 5, what="the orphan to die (PR_SET_PDEATHSIG)")
    finally:
        with_kill = [launcher.pid]
        for p in with_kill:
            try:
                os.killpg(p, signal.SIGKILL)
            except ProcessLookupError:
                pass


@pytest.mark.integration
def test_process_control_over_the_bus(tmp_path, port, swarm_id):
    from swarm_bus import ProcessControl, ProcessReport, SessionOptions, keys, open_bus

    hub = f"tcp/127.0.0.1:{port}"
    reports: list = []
    got = threading.Condition()

    def on_report(msg, key):
        with got:
            reports.append(msg)
            got.notify_all()

    def wait_report(pred, timeout=20):
        deadline = time.monotonic() + timeout
        with got:
            while True:
                for m in reports:
                    if pred(m):
                        return m
                left = deadline - time.monotonic()
                assert left > 0, f"no such report; got {[(m.target, m.event, m.request, m.detail) for m in reports]}"
                got.wait(left)

    with open_bus(SessionOptions(mode="peer", listen=[hub]), swarm_id, "supervisor") as bus, \
            open_bus(SessionOptions(mode="peer", connect=[hub]), swarm_id, "monitor") as cli:  # the supervisor takes controls from the monitor only
        cli.subscribe(keys.supervisor_report(swarm_id), on_report, expect=ProcessReport)
        s = Supervisor(tmp_path / "logs", bus, swarm_id=swarm_id, stop_timeout=2.0, live_timeout=20)
        try:
            spec = child("robot/r1", "--swarm-id", swarm_id, "--connect", hub, robot=True)
            r = s.start(spec)
            s.wait_live("robot/r1")
            pid0 = r.pid
            ctl = keys.supervisor_control(swarm_id)
            cli.publish(ctl, ProcessControl(action="restart", target="robot/r1", request=11))
            done = wait_report(lambda m: m.request == 11)
            assert done.event == "done", done.detail
            assert r.pid != pid0 and r.incarnation == 1 and s.alive["robot/r1"]
            assert done.pid == r.pid  # done names the new process, which is live by now
            cli.publish(ctl, ProcessControl(action="replace", target="robot/r1", params={"body": "genghis", "controller": "random"}, request=12))
            assert wait_report(lambda m: m.request == 12).event == "done"
            assert "incarnation 2 body=genghis controller=random" in (tmp_path / "logs" / "robot-r1.log").read_text()
            cli.publish(ctl, ProcessControl(action="kill", target="robot/r1", request=13))
            assert wait_report(lambda m: m.request == 13).event == "done"
            ex = wait_report(lambda m: m.event == "exited" and m.returncode == -9)
            assert ex.target == "robot/r1"
            wait_until(lambda: not s.alive.get("robot/r1"), 5, what="liveliness DELETE")
            cli.publish(ctl, ProcessControl(action="pause", target="robot/r1", request=14))
            bad = wait_report(lambda m: m.request == 14)
            assert bad.event == "failed" and "not running" in bad.detail
            cli.publish(ctl, ProcessControl(action="start", target="robot/r1", request=15))
            assert wait_report(lambda m: m.request == 15).event == "done"
            cli.publish(ctl, ProcessControl(action="kill", target="robot/nobody", request=16))
            assert wait_report(lambda m: m.request == 16).event == "failed"
        finally:
            s.close()


@pytest.mark.integration
def test_kill_with_restart_after_brings_a_service_back(tmp_path, port, swarm_id):
    from swarm_bus import ProcessControl, SessionOptions, keys, open_bus

    hub = f"tcp/127.0.0.1:{port}"
    with open_bus(SessionOptions(mode="peer", listen=[hub]), swarm_id, "supervisor") as bus, \
            open_bus(SessionOptions(mode="peer", connect=[hub]), swarm_id, "monitor") as mon:
        s = Supervisor(tmp_path / "logs", bus, swarm_id=swarm_id, stop_timeout=2.0, live_timeout=20)
        try:
            w = s.start(child("world", "--swarm-id", swarm_id, "--connect", hub))
            s.wait_live("world")
            pid0 = w.pid
            mon.publish(keys.supervisor_control(swarm_id), ProcessControl(action="kill", target="world", params={"restart_after": 0.5}, request=1))
            wait_until(lambda: w.exits and w.running and w.pid != pid0 and s.alive.get("world"), 20, what="world back")
            assert w.exits[0].reason == "kill requested" and w.incarnation == 1
            assert "--incarnation" not in " ".join(w.argv())  # services do not take one
        finally:
            s.close()
