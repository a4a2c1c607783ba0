"""`swarm up` end to end with the real world, monitor and robots over real Zenoh on loopback."""

from __future__ import annotations

import json

import psutil
import pytest

from tests.helpers import REPO, run_swarm_up, wait_until

SMALL = """
name = "small"
ticks = 100
seed = 4
[[robots]]
name = "r"
count = 3
[[faults]]
at = 30
kind = "kill"
target = "r1"
[[faults]]
at = 60
kind = "restart"
target = "r1"
"""


def run_up(tmp_path, *extra, timeout=120):
    sc = tmp_path / "small.toml"
    sc.write_text(SMALL)
    out = tmp_path / "run"
    code, text = run_swarm_up(str(sc), "--out", str(out), *extra, timeout=timeout)
    return code, text, out


def gone(pid):
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.mark.integration
@pytest.mark.parametrize("topology", ["hub", "mesh", "router"])
@pytest.mark.slow
def test_swarm_up_small_run_folder(tmp_path, topology):
    router = topology == "router"
    code, text, out = run_up(tmp_path, *{"hub": [], "mesh": ["--mesh"], "router": ["--router"]}[topology])
    assert code == 0, text
    for f in ("scenario.json", "report.json", "trace.rec", "logs/world.log", "logs/monitor.log", "logs/robot-r0.log"):
        assert (out / f).exists(), f
    rep = json.loads((out / "report.json").read_text())
    assert rep["cmommt"]["ticks"] == 100 and 0.0 <= rep["cmommt"]["observed_fraction"] <= 1.0
    assert [(f["kind"], f["target"], f["tick"]) for f in rep["faults"]] == [("kill", "r1", 30), ("restart", "r1", 60)]
    r1 = rep["processes"]["robot/r1"]
    assert r1["incarnations"] == 2 and r1["exits"][0]["reason"] == "kill requested"
    assert "--incarnation 1" in (out / "logs" / "robot-r1.log").read_text()
    assert all(p["unexpected_exits"] == 0 for p in rep["processes"].values()), rep["processes"]
    assert ("router" in rep["processes"]) is router
    assert rep["launcher"]["topology"] == {"hub": "star (hub is a router)", "mesh": "peer mesh",
                                           "router": "router process"}[topology]
    assert list((out / "plots").glob("*.png"))
    assert "report:" in text and "plots:" in text
    wait_until(lambda: all(gone(e["pid"]) for p in rep["processes"].values() for e in p["exits"]), 5)
    if topology == "hub":
        # lockstep is a pure function of (scenario, seed, faults): the in-process run agrees
        from deploy.cli import main

        assert main(["sim", str(tmp_path / "small.toml"), "--out", str(tmp_path / "sim"), "--no-progress"]) == 0
        sim = json.loads((tmp_path / "sim" / "report.json").read_text())
        assert sim["cmommt"]["A"] == rep["cmommt"]["A"]


@pytest.mark.integration
def test_a_shorter_ticks_says_which_faults_it_drops_and_records_them(tmp_path):
    code, text, out = run_up(tmp_path, "--ticks", "50")
    assert code == 0, text
    assert "--ticks 50 drops 1 fault: restart r1 @60" in text
    rep = json.loads((out / "report.json").read_text())
    assert rep["launcher"]["faults_dropped"] == [{"at": 60, "kind": "restart", "target": "r1"}]
    assert [f["kind"] for f in rep["faults"]] == ["kill"]


def test_sim_with_a_shorter_ticks_says_which_faults_it_drops(tmp_path, capsys):
    from deploy.cli import main

    sc = tmp_path / "small.toml"
    sc.write_text(SMALL)
    assert main(["sim", str(sc), "--ticks", "20", "--out", str(tmp_path / "sim"), "--no-progress"]) == 0
    assert "--ticks 20 drops 2 faults: kill r1 @30, restart r1 @60" in capsys.readouterr().out
    rep = json.loads((tmp_path / "sim" / "report.json").read_text())
    assert [(f["kind"], f["at"]) for f in rep["sim"]["faults_dropped"]] == [("kill", 30), ("restart", 60)]
    # nothing dropped, nothing said
    assert main(["sim", str(sc), "--ticks", "61", "--out", str(tmp_path / "sim2"), "--no-progress"]) == 0
    assert "drops" not in capsys.readouterr().out


def test_a_robot_whose_join_a_shorter_ticks_drops_is_not_in_the_run(tmp_path, capsys):
    from deploy.cli import main

    out = tmp_path / "b"
    assert main(["sim", "boxpush-heterogeneity-nolearning", "--ticks", "840", "--out", str(out), "--no-progress"]) == 0
    assert "(GENGHIS never joins: not in the run)" in capsys.readouterr().out
    rep = json.loads((out / "report.json").read_text())
    # it would otherwise run from tick 0, as if it had never been a joiner
    assert rep["robots"] == ["GREEN", "BLUE"] and "GENGHIS" not in rep["broadcasts"]
