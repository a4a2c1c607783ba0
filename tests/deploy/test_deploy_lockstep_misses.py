"""A lockstep run that waited out its deadline is not the deterministic run, and says so.

Pure: the rule on hand-built reports. Real: `swarm up` in lockstep with one robot (r1) whose
controller takes longer than world.lockstep_deadline for every tick: the world waits out the
deadline and runs each tick on r1's older command, where `swarm sim` (the same scenario and
seed) used the command; the run exits 1 with `lockstep_diverged` naming the ticks. It exited 0
before. With monitor.lockstep_misses = "note" the same run exits 0 with a note (the ablation:
it is this rule that fails it). (Impairments no longer cause misses: every link's messages are
decided at their arrival, tests/chaos/test_chaos_replay.py.)"""

from __future__ import annotations

import json

import pytest

from monitor import assess_lockstep_misses, with_verdict
from tests.helpers import REPO, run_swarm_up


def report(per_robot, ticks=(), mode="lockstep"):
    return {"world": {"mode": mode, "deadline_misses": sum(per_robot.values()),
                      "deadline_misses_per_robot": dict(per_robot), "deadline_miss_ticks": list(ticks),
                      "robot_ticks": 400}}


def test_lockstep_misses_are_a_problem_naming_the_ticks_unless_accepted():
    problems, notes = assess_lockstep_misses(report({"r1": 3, "r0": 1}, [12, 40, 41]))
    assert [p["code"] for p in problems] == ["lockstep_diverged"] and not notes
    assert "4 lockstep robot-tick(s)" in problems[0]["message"] and "ticks 12, 40, 41, ..." in problems[0]["message"]
    assert "most: r1 3, r0 1" in problems[0]["message"] and "swarm sim" in problems[0]["message"]
    problems, notes = assess_lockstep_misses(report({"r1": 3}, [12]), "note")
    assert not problems and [n["code"] for n in notes] == ["lockstep_misses"]
    assert assess_lockstep_misses(report({"r1": 0})) == ([], [])
    assert assess_lockstep_misses(report({"r1": 5}, mode="realtime")) == ([], [])  # realtime has its own rule
    rep = with_verdict(report({"r1": 2}, [7, 9]), max_missed_share=0.05)
    assert rep["outcome"] == "failed" and "lockstep_diverged" in [p["code"] for p in rep["problems"]]


SLOW_ROBOT = """
name = "slow-robot"
ticks = 12
seed = 4
mode = "lockstep"
[world]
targets = 3
lockstep_deadline = 0.2
[[robots]]
ids = ["r0", "r2"]
[[robots]]
ids = ["r1"]
controller = "tests.deploy.slow_controller:Slow"
controller_params = {{ seconds = 0.3 }}
{monitor}
"""


@pytest.mark.integration
@pytest.mark.parametrize("rule", ["problem", "note"])
@pytest.mark.slow
def test_a_lockstep_run_that_waited_out_its_deadline_fails_naming_the_ticks(tmp_path, rule):
    sc = tmp_path / "slow.toml"
    sc.write_text(SLOW_ROBOT.format(monitor='[monitor]\nlockstep_misses = "note"' if rule == "note" else ""))
    out = tmp_path / "run"
    code, text = run_swarm_up(str(sc), "--out", str(out), timeout=240)
    rep = json.loads((out / "report.json").read_text())
    world = json.loads((out / "world.json").read_text())
    misses = world["deadline_misses_per_robot"]
    assert misses.get("r1", 0) >= 3 and set(misses) == {"r1"}, misses  # the premise: r1 too slow
    ticks = world["deadline_miss_ticks"]
    assert ticks == sorted(ticks) and len(ticks) == min(misses["r1"], 32), world
    if rule == "problem":
        assert code == 1, text
        (p,) = [p for p in rep["problems"] if p["code"] == "lockstep_diverged"]
        assert f"ticks {', '.join(map(str, ticks[:10]))}" in p["message"] and "most: r1" in p["message"]
        assert "lockstep_diverged" in text
        # `swarm report` rebuilds the same verdict from the trace and the launcher's sections
        import subprocess
        import sys

        again = subprocess.run([sys.executable, "-m", "deploy.cli", "report", str(out)], cwd=REPO,
                               capture_output=True, text=True, timeout=120)
        rebuilt = json.loads((out / "report.json").read_text())
        assert again.returncode == 1 and "lockstep_diverged" in [p["code"] for p in rebuilt["problems"]], again.stderr
    else:
        assert code == 0, text
        assert rep["outcome"] == "ok" and "lockstep_misses" in [n["code"] for n in rep["notes"]], rep["notes"]
