"""A full disk under the run folder (issue 26): a real `swarm up` on a real 2 MiB tmpfs that
a filler file fills mid-run, or the run's own trace. The run must end as a clean failure: exit 1, problem `disk_full`
in report.json, no traceback, run.json `failed`, no process left, the trace readable to its
last whole record, and `swarm report` afterwards rebuilding from it while keeping the old
report as report.json.prev."""

from __future__ import annotations

import json
import subprocess
import sys

import psutil
import pytest

from tests.helpers import REPO, kill_tree, wait_until
from tests.tmpfs import fill, small_tmpfs

LONG = """
name = "diskfull"
ticks = 1500
seed = 4
[world]
targets = 3
[monitor]
plots = false
[[robots]]
name = "r"
count = 3
"""


@pytest.fixture
def tmpfs():
    with small_tmpfs() as where:
        yield where


def gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def leftovers(swarm_id: str) -> list[str]:
    """Live processes (not zombies) whose command line names this swarm."""
    found = []
    for p in psutil.process_iter(["cmdline", "status"]):
        try:
            if p.info["status"] != psutil.STATUS_ZOMBIE and swarm_id in " ".join(p.info["cmdline"] or []):
                found.append(f"{p.pid}: {' '.join(p.info['cmdline'])}")
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            pass
    return found


@pytest.mark.integration
@pytest.mark.parametrize("filled_by", ["a filler file", "the trace"])
def test_a_full_disk_ends_the_run_as_a_clean_failure_and_swarm_report_keeps_the_old_report(tmp_path, tmpfs, filled_by):
    sc = tmp_path / "long.toml"
    # the trace alone: every robot's sensors and commands recorded, ~4 kB a tick, fill 2 MiB in ~500 ticks
    sc.write_text(LONG if filled_by == "a filler file" else LONG.replace("ticks = 1500", "ticks = 5000")
                  .replace("plots = false", "plots = false\nrecord_io_every = 1"))
    out = tmpfs / "run"
    launcher = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(sc), "--out", str(out), "--no-progress"],
                                cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    try:
        def ticking():
            info = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else {}
            return info.get("state") == "running" and (out / "trace.rec").exists() and (out / "trace.rec").stat().st_size > 20000
        wait_until(lambda: ticking() or launcher.poll() is not None, 120, interval=0.05, what="the run to tick")
        assert launcher.poll() is None, launcher.communicate()
        swarm_id = json.loads((out / "run.json").read_text())["swarm_id"]
        started = [p.pid for p in psutil.Process(launcher.pid).children(recursive=True)]  # forked robots too
        filler = fill(tmpfs) if filled_by == "a filler file" else None
        stdout, stderr = launcher.communicate(timeout=240)
    finally:
        kill_tree(launcher)
    text = stdout.decode(errors="replace") + stderr.decode(errors="replace")
    assert launcher.returncode == 1, text
    assert "Traceback" not in text, text
    # the launcher says which folder is full and how much space is left
    assert f"{out}" in text and "left" in text and "disk_full" in text, text
    info = json.loads((out / "run.json").read_text())
    assert info["state"] == "failed" and info["exit_code"] == 1, info
    report_bytes = (out / "report.json").read_bytes()
    rep = json.loads(report_bytes)
    assert "disk_full" in [p["code"] for p in rep["problems"]], rep["problems"]
    assert rep["outcome"] == "failed"
    # recording stopped: the monitor is not restarted again and again
    assert rep["processes"]["monitor"]["incarnations"] == 1, rep["processes"]["monitor"]
    assert not list(out.glob("*.tmp")), list(out.iterdir())
    assert len(started) >= 5  # monitor, world, 3 robots (and the robots' fork server)
    wait_until(lambda: not leftovers(swarm_id) and all(gone(pid) for pid in started), 10,
               what=f"no process of swarm {swarm_id} left: {leftovers(swarm_id)}, {[p for p in started if not gone(p)]}")
    # the trace ends with its last whole record
    from monitor._record import scan

    res = scan(out / "trace.rec")
    assert res.records and res.torn_tail_bytes == 0 and res.corrupt == [], (res.torn_tail_bytes, res.corrupt)
    # space again: `swarm report` rebuilds from the trace and keeps the launcher's report
    if filler is not None:
        filler.unlink()
    again = subprocess.run([sys.executable, "-m", "deploy.cli", "report", str(out)], cwd=REPO, capture_output=True,
                           text=True, timeout=120)
    assert again.returncode == 1 and "Traceback" not in again.stderr, again.stdout + again.stderr
    assert (out / "report.json.prev").read_bytes() == report_bytes
    rebuilt = json.loads((out / "report.json").read_text())
    assert rebuilt["rebuilt_from_trace"]["records"] == len(res.records)
    assert "disk_full" in [p["code"] for p in rebuilt["problems"]], rebuilt["problems"]


def test_a_monitor_that_stops_for_a_full_disk_is_not_restarted_into_it(tmp_path):
    """The launcher's rule: a crashed monitor is restarted (up to MONITOR_RESTARTS), one that
    exited DISK_FULL_EXIT is not: the run fails with disk_full, naming the folder."""
    import io
    from types import SimpleNamespace

    from rich.console import Console

    from deploy._up import Launcher
    from deploy.supervisor import ExitRecord
    from swarm_bus import parse_scenario
    from swarm_bus.disk import DISK_FULL_EXIT

    sc = parse_scenario({"name": "m", "ticks": 5, "robots": [{"name": "r", "count": 2}]})
    restarts = []
    for code in (1, DISK_FULL_EXIT):
        launcher = Launcher(sc, tmp_path / "run", console=Console(file=io.StringIO()))
        launcher.sup = SimpleNamespace(children={}, restart_later=lambda name, delay: restarts.append((code, name)))
        monitor = SimpleNamespace(spec=SimpleNamespace(name="monitor"), last_line="monitor: disk full: ...")
        launcher._on_exit(monitor, ExitRecord(0, 4242, code, False, "unexpected", 1.0))
        if code == 1:
            assert restarts == [(1, "monitor")] and not launcher.disk_full
    assert restarts == [(1, "monitor")]
    assert str(tmp_path / "run") in launcher.disk_full and "left of" in launcher.disk_full
    assert launcher.state.failure == f"disk full: {launcher.disk_full}"
