"""`swarm ps RUN` after its launcher was SIGKILLed: the children it recorded as running died
with it (PR_SET_PDEATHSIG), and ps says "gone" for each, by its recorded pid and start time,
not "running?"; a live process under a recorded pid with another start time (a reused pid) is
not taken for the child."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import psutil
import pytest

from deploy import _runs
from deploy.cli import main
from tests.helpers import REPO, kill_tree, wait_until

LONG = """
name = "ps-dead"
ticks = 200000
seed = 4
[world]
targets = 2
[monitor]
plots = false
[[robots]]
name = "r"
count = 2
"""
NAMES = {"monitor", "world", "robot/r0", "robot/r1"}


def ps(capsys, out) -> tuple[int, dict[str, str]]:
    capsys.readouterr()
    code = main(["ps", str(out)])
    text = capsys.readouterr().out
    states = {}
    for line in text.splitlines()[2:]:
        cells = line.split()
        states[cells[0]] = cells[3]
    return code, states


@pytest.mark.integration
def test_ps_after_a_sigkilled_launcher_says_its_children_are_gone(tmp_path, capsys):
    sc = tmp_path / "ps-dead.toml"
    sc.write_text(LONG)
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(sc), "--out", str(out), "--no-progress"],
                         cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT, start_new_session=True)
    pids: list[int] = []
    try:
        def rows():
            return (_runs.read_json(out / _runs.PROCESSES_FILE) or {}).get("processes") or {}

        wait_until(lambda: NAMES <= {n for n, r in rows().items() if r["state"] == "running"}, 90, interval=0.2,
                   what="every process running")
        pids = [r["pid"] for r in rows().values()]
        code, states = ps(capsys, out)
        assert code == 0 and {states[n] for n in NAMES} == {"running"}, states
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
        wait_until(lambda: not any(psutil.pid_exists(q) and psutil.Process(q).status() != psutil.STATUS_ZOMBIE
                                   for q in pids), 20, interval=0.1, what="the children dead with their launcher")
        code, states = ps(capsys, out)
        assert code == 0 and {states[n] for n in NAMES} == {"gone"}, states
    finally:
        kill_tree(p)
        for q in pids:  # were PR_SET_PDEATHSIG not to work
            try:
                os.kill(q, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def test_a_reused_pid_is_not_the_child_and_a_row_without_start_time_cannot_say(tmp_path):
    me = os.getpid()
    started = _runs.process_start_time(me)
    assert _runs.child_alive({"pid": me, "start_time": started}) is True
    assert _runs.child_alive({"pid": me, "start_time": started - 1}) is False  # another process under that pid
    assert _runs.child_alive({"pid": me}) is None
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait(10)
    assert _runs.child_alive({"pid": dead.pid, "start_time": started}) is False
    assert _runs.child_alive({"pid": None}) is False
