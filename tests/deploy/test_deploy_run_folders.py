"""Run folders that cannot mix (issue 18): a second run into a used folder is refused (exit 2,
nothing changed) unless --resume or --force; the monitor and the world refuse another run's
trace and checkpoint; the default folder stays under runs/."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from deploy import _runs
from deploy.cli import main
from swarm_bus import parse_scenario
from tests.helpers import REPO, kill_tree, run_swarm_up, wait_until

SMALL = """
name = "folders"
ticks = 30
seed = 2
[world]
targets = 3
[[robots]]
name = "r"
count = 3
[[faults]]
at = 12
kind = "kill"
target = "r2"
"""


def small(tmp_path):
    sc = tmp_path / "folders.toml"
    sc.write_text(SMALL)
    return sc


@pytest.mark.integration
def test_a_second_up_into_a_used_folder_is_refused_and_changes_nothing(tmp_path, capsys):
    sc, out = small(tmp_path), tmp_path / "run"
    code, text = run_swarm_up(str(sc), "--out", str(out), timeout=180)
    assert code == 0, text
    rep = json.loads((out / "report.json").read_text())
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    # the refusals come before anything starts: `swarm up`'s own entry point, in this process
    assert main(["up", str(sc), "--out", str(out), "--no-progress"]) == 2
    text = capsys.readouterr().err
    assert "already holds a run" in text and "--resume" in text and "--force" in text, text
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before
    # a completed run has nothing to continue; another scenario is not this run
    assert main(["up", str(sc), "--out", str(out), "--no-progress", "--resume"]) == 2
    assert "completed" in capsys.readouterr().err
    assert main(["up", str(sc), "--out", str(out), "--no-progress", "--resume", "--set", "world.targets=4"]) == 2
    assert "another scenario" in capsys.readouterr().err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == before
    # every process's counters are in the report; r2, killed, published none: its log has them
    by = rep["messages"]["by_process"]
    assert {"world", "monitor", "robot/r0", "robot/r1", "robot/r2"} <= set(by), sorted(by)
    assert by["robot/r0"]["source"] == "bus_stats" and by["robot/r2"]["source"] == "log", by["robot/r2"]
    assert by["robot/r0"]["received"] > 0 and rep["messages"]["received"] >= by["robot/r0"]["received"]


def test_sim_refuses_a_used_folder_unless_force(tmp_path, capsys):
    sc, out = small(tmp_path), tmp_path / "sim"
    assert main(["sim", str(sc), "--out", str(out), "--no-progress", "--ticks", "10"]) == 0
    first = (out / "report.json").read_text()
    capsys.readouterr()
    assert main(["sim", str(sc), "--out", str(out), "--no-progress", "--ticks", "10"]) == 2
    assert "already holds a run" in capsys.readouterr().err and (out / "report.json").read_text() == first
    assert main(["sim", str(sc), "--out", str(out), "--no-progress", "--resume"]) == 2
    assert "cannot continue" in capsys.readouterr().err
    assert main(["sim", str(sc), "--out", str(out), "--no-progress", "--ticks", "12", "--force"]) == 0
    assert json.loads((out / "report.json").read_text())["ticks"] == 12


def test_force_deletes_only_a_run_folder(tmp_path, capsys):
    sc = small(tmp_path)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("precious")
    assert main(["sim", str(sc), "--out", str(mine), "--no-progress", "--force"]) == 2
    assert "does not look like a run folder" in capsys.readouterr().err and (mine / "thesis.tex").exists()


def test_the_default_folder_stays_under_runs_whatever_the_name():
    for name in ("../x", "a/b", ".hidden", "", "ok-name"):
        assert "/" not in _runs.safe_name(name) and not _runs.safe_name(name).startswith(".")
    sc = parse_scenario({"name": "cmommt-paper.v2", "robots": [{"name": "r", "count": 1}]})
    out = _runs.default_out(sc, "runs")
    assert out.parent.as_posix() == "runs" and out.name.startswith("cmommt-paper.v2-")


def test_the_monitor_refuses_the_trace_of_another_swarm_or_scenario(tmp_path):
    from monitor._service import MonitorService, TraceMismatch

    sc = parse_scenario({"name": "m", "ticks": 5, "robots": [{"name": "r", "count": 2}],
                         "monitor": {"plots": False}})
    first = MonitorService(sc, "swarm-a", tmp_path)
    first.writer.close()
    size = (tmp_path / "trace.rec").stat().st_size
    with pytest.raises(TraceMismatch, match="swarm 'swarm-a'"):
        MonitorService(sc, "swarm-b", tmp_path)
    with pytest.raises(TraceMismatch, match="another scenario"):
        MonitorService(sc.with_overrides(seed=9), "swarm-a", tmp_path)
    assert (tmp_path / "trace.rec").stat().st_size == size  # nothing appended
    again = MonitorService(sc, "swarm-a", tmp_path)  # the same run: a restarted monitor appends
    assert again.restarted
    again.writer.close()


@pytest.mark.integration
@pytest.mark.slow
def test_resume_continues_an_interrupted_run_as_the_same_swarm(tmp_path):
    sc, out = tmp_path / "long.toml", tmp_path / "run"
    sc.write_text(SMALL.replace("ticks = 30", "ticks = 2500").replace("[[faults]]\nat = 12\nkind = \"kill\"\ntarget = \"r2\"\n",
                                                                    "[monitor]\nplots = false\n"))
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(sc), "--out", str(out), "--no-progress"],
                         cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_until(lambda: ((_runs.read_json(out / _runs.PROCESSES_FILE) or {}).get("tick", -1)) > 200, 120,
                   interval=0.2, what="200 ticks run")
        os.kill(p.pid, signal.SIGINT)
        assert p.wait(60) == 130
    finally:
        kill_tree(p)
    first = json.loads((out / "report.json").read_text())
    assert first["cmommt"]["ticks"] < 2500
    code, text = run_swarm_up(str(sc), "--out", str(out), "--resume", timeout=240)
    assert code == 0, text
    rep = json.loads((out / "report.json").read_text())
    assert rep["launcher"]["swarm_id"] == first["launcher"]["swarm_id"] and rep["launcher"]["resumed"] is True
    assert rep["cmommt"]["ticks"] == 2500 and rep["world"]["resumed_from"] and len(rep["gaps"]) == 1
    assert rep["processes"]["robot/r0"]["exits"][0]["incarnation"] == 1  # counting on from the first run's
