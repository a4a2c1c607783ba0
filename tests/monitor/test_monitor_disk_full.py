"""The trace on a full disk (issue 26), on a real 2 MiB tmpfs: a record that does not fit is
cut off again, so the trace ends with its last whole record; a monitor restarted on a full
run folder exits DISK_FULL_EXIT at once with one line naming the folder, not a traceback."""

from __future__ import annotations

import errno
import os
import subprocess
import sys

import pytest

from monitor._record import RecordWriter, frame, scan
from swarm_bus import dump_scenario, parse_scenario
from swarm_bus.disk import DISK_FULL_EXIT
from tests.helpers import REPO
from tests.tmpfs import fill, small_tmpfs


@pytest.fixture
def tmpfs():
    with small_tmpfs() as where:
        yield where


def test_a_record_that_does_not_fit_is_cut_and_nothing_follows_it(tmpfs):
    path = tmpfs / "trace.rec"
    w = RecordWriter(path)
    w.append({"rec": "open", "wall": 1.0, "pad": "x" * 500})  # the file ends inside a page: room for part of a record
    fill(tmpfs)
    with pytest.raises(OSError) as got:
        w.append({"rec": "event", "wall": 2.0, "pad": "y" * 8000})
    assert got.value.errno == errno.ENOSPC
    with pytest.raises(OSError):  # a record after a hole would read as corruption in the middle
        w.append({"rec": "event", "wall": 3.0})
    w.close()
    res = scan(path)
    assert [r["rec"] for r in res.records] == ["open"] and res.clean, (res.torn_tail_bytes, res.corrupt)


def test_a_monitor_restarted_on_a_full_run_folder_exits_disk_full_and_leaves_the_trace_whole(tmp_path, tmpfs):
    scenario = tmp_path / "scenario.json"
    dump_scenario(parse_scenario({"name": "full", "ticks": 5, "robots": [{"name": "r", "count": 2}]}), scenario)
    out = tmpfs / "run"
    out.mkdir()
    opened = {"rec": "open", "wall": 1.0, "swarm_id": "full-1", "scenario": "full", "pad": ""}
    page = os.sysconf("SC_PAGE_SIZE")
    while len(frame(opened)) % page:  # a trace of whole pages: no room left in its last one
        opened["pad"] += "x"
    with RecordWriter(out / "trace.rec") as w:
        w.append(opened)
    before = (out / "trace.rec").read_bytes()
    fill(tmpfs)
    got = subprocess.run([sys.executable, "-m", "monitor", "--scenario", str(scenario), "--swarm-id", "full-1",
                          "--out", str(out)], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert got.returncode == DISK_FULL_EXIT, got.stderr
    assert "Traceback" not in got.stderr and f"the run folder {out} is full" in got.stderr, got.stderr
    assert (out / "trace.rec").read_bytes() == before


def test_plots_that_do_not_fit_still_leave_the_report_and_say_disk_full(tmp_path, monkeypatch):
    """Plots are not worth failing a report for, but a full disk is the run's problem: the
    report is written first, then the error goes up (the monitor exits DISK_FULL_EXIT)."""
    import json

    from monitor import _plots
    from monitor.report import RunObserver

    def no_space(out, observer):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "plots" / "trajectories.png"))

    monkeypatch.setattr(_plots, "write_plots", no_space)
    sc = parse_scenario({"name": "full", "ticks": 5, "robots": [{"name": "r", "count": 2}]})
    with pytest.raises(OSError) as got:
        _plots.write_report_and_plots(tmp_path, RunObserver(sc), {"scenario": "full"})
    assert got.value.errno == errno.ENOSPC
    assert "No space left" in json.loads((tmp_path / "report.json").read_text())["plots_error"]
