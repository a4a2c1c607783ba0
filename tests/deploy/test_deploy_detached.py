"""`swarm up -d`, `ps`, `logs`, `fault`, `down` (issue 18) with real processes: the run goes on
after `up -d` returns, `ps` lists its processes, `logs` reads them, `fault` says the monitor's
answer, `down` stops everything cleanly with the report written. Whatever fails, the
detached launcher (a session leader) and its children are killed at teardown."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import psutil
import pytest

from deploy import _runs
from monitor import read_records
from tests.helpers import kill_detached_run, wait_until

pytestmark = pytest.mark.integration

LONG = """
name = "detached"
ticks = 200000
seed = 4
[world]
targets = 3
[monitor]
plots = false
[[robots]]
name = "r"
count = 2
"""


@pytest.fixture
def swarm(tmp_path, monkeypatch, capsys):
    """`swarm ARGS` in this process, run from tmp_path (its runs/ holds the run, found by its id);
    `up -d` leaves its launcher running in a session of its own, as from a shell."""
    from deploy.cli import main

    monkeypatch.chdir(tmp_path)

    def run(*args):
        capsys.readouterr()
        code = main(list(args))
        got = capsys.readouterr()
        return code, got.out, got.err

    return run


@pytest.fixture
def run_dir(tmp_path):
    out = tmp_path / "runs" / "first"
    try:
        yield out
    finally:
        kill_detached_run(out)


def test_up_detached_ps_logs_fault_down_round_trip(tmp_path, run_dir, swarm):
    sc = tmp_path / "detached.toml"
    sc.write_text(LONG)
    t0 = time.monotonic()
    code, out, err = swarm("up", str(sc), "-d", "--out", "runs/first", "--set", "world.targets=2")
    assert code == 0, out + err
    run_id = out.splitlines()[0]
    info = _runs.read_json(run_dir / _runs.RUN_FILE)
    assert info["swarm_id"] == run_id and _runs.launcher_alive(info)
    assert time.monotonic() - t0 < 60  # returned while the run goes on

    def processes():
        return (_runs.read_json(run_dir / _runs.PROCESSES_FILE) or {}).get("processes") or {}

    wait_until(lambda: {"monitor", "world", "robot/r0", "robot/r1"} <= {n for n, r in processes().items()
                                                                       if r["state"] == "running"},
               90, interval=0.2, what="every process running")
    code, out, err = swarm("ps", str(run_dir))
    assert code == 0 and "running" in out.splitlines()[0], out + err
    assert any(ln.startswith("robot/r1") and " running " in ln for ln in out.splitlines()), out
    code, out, err = swarm("ps")  # every run under ./runs, by its id
    assert code == 0 and run_id in out and "running" in out, out + err
    code, out, err = swarm("logs", str(run_dir), "world")
    assert code == 0 and " world | " in out, out + err
    code, out, err = swarm("logs", str(run_dir))
    assert code == 0 and " monitor | " in out and " robot/r0 | " in out
    assert swarm("logs", run_id, "nobody")[0] == 2
    # a follower prints lines as they come, until the run ends
    follower = subprocess.Popen([sys.executable, "-m", "deploy.cli", "logs", "-f", run_id, "r1"], cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        assert "or, on this machine: swarm fault runs/first KIND TARGET" in (run_dir / "launcher.log").read_text()
        hand = [a for a in (run_dir / "launcher.log").read_text().split() if a]  # the printed `swarm fault` line
        i = hand.index("fault")
        fault_args = hand[i + 1:hand.index("KIND", i)]
        code, out, err = swarm("fault", "kill", "r9", *fault_args, "--wait", "20")
        assert code == 2 and "unknown robot" in err, out + err
        code, out, err = swarm("fault", "degrade", "r0", "--param", "max_speed=10", *fault_args, "--wait", "20")
        assert code == 0 and "accepted: degrade r0" in out, out + err
        # as down and logs: the run by its id or folder, its endpoint and cli credential from the folder
        code, out, err = swarm("fault", run_id, "degrade", "r1", "--param", "max_speed=9", "--wait", "20")
        assert code == 0 and "accepted: degrade r1" in out, out + err
        code, out, err = swarm("fault", str(run_dir), "kill", "r9", "--wait", "20")
        assert code == 2 and "unknown robot" in err, out + err
        code, out, err = swarm("fault", "no-such-run", "kill", "r1")
        assert code == 2 and err.startswith("swarm fault: no run 'no-such-run'"), out + err
        # accepted now, applied at the next barrier the world holds: in the trace before we stop
        wait_until(lambda: sum(r["rec"] == "fault" for r in read_records(run_dir / "trace.rec")) >= 2, 30,
                   interval=0.1, what="both degrades applied")

        code, out, err = swarm("down", run_id)
        # a stop asked for is no failure: outcome stopped, and the launcher exits 0
        assert code == 0 and "stopped run" in out and "outcome stopped" in out, out + err
        text, _ = follower.communicate(timeout=30)
    finally:
        if follower.poll() is None:
            os.killpg(follower.pid, signal.SIGKILL)
            follower.wait(10)
    assert follower.returncode == 0 and " robot/r1 | " in text and "exited with code" in text
    # the message counters each process logs (at exit too) only when asked for
    assert "bus_stats {" not in text
    assert "bus_stats {" not in swarm("logs", run_id)[1]
    code, out, err = swarm("logs", run_id, "r1", "--bus-stats")
    assert code == 0 and "bus_stats {" in out, out + err
    rep = json.loads((run_dir / "report.json").read_text())
    assert rep["launcher"]["stopped_by"] == "swarm down" and rep["cmommt"]["ticks"] > 0
    assert rep["outcome"] == "stopped" and rep["problems"] == [], rep["problems"]
    assert rep["notes"][0]["code"] == "stopped" and "ended_early" in {n["code"] for n in rep["notes"]}
    assert rep["launcher"]["exit_code"] == 0 and _runs.read_json(run_dir / _runs.RUN_FILE)["exit_code"] == 0
    assert _runs.run_state(run_dir) == "stopped"
    # rebuilt from the trace, it is still a stop, not a failure
    code, out, err = swarm("report", str(run_dir), "--stdout")
    assert code == 0 and json.loads(out)["outcome"] == "stopped", out + err
    assert sorted((f["kind"], f["target"]) for f in rep["faults"]) == [("degrade", "r0"), ("degrade", "r1")]
    assert not _runs.launcher_alive(info) and _runs.run_state(run_dir) != "running"
    for r in processes().values():
        assert r["state"] in ("exited", "not started"), r
    pids = [e["pid"] for p in rep["processes"].values() for e in p["exits"]]
    wait_until(lambda: not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE
                               for p in pids), 10, what="no process left")
    code, out, err = swarm("down", run_id)
    assert code == 0 and "not running" in out, out + err
    code, out, err = swarm("fault", run_id, "kill", "r1")
    assert code == 2 and "is not running" in err, out + err


@pytest.mark.parametrize("verb", ["ps", "logs", "down"])
def test_a_verb_on_a_run_that_does_not_exist_exits_2_and_says_so(verb, tmp_path):
    code = "import sys; from deploy.cli import main; sys.exit(main(sys.argv[1:]))"
    out = subprocess.run([sys.executable, "-c", code, verb, "no-such-run"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=60,
                         env=dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.dirname(__file__)))))
    assert out.returncode == 2
    assert out.stderr.startswith(f"swarm {verb}: no run 'no-such-run'"), out.stderr
