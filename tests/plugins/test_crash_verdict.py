"""A robot process that crashes (its controller plugin raises) fails the run: `swarm up`
exits 1 with a `process_crashed` problem naming the robot, its incarnation, the tick and
the error's last line, and the pytest plugin's Run says so. With `[monitor] crashes =
"note"` the same run is green and the crash a note (ablation: the rule fails the run)."""

from __future__ import annotations

import json

import pytest

from deploy.cli import main as swarm_cli

CONTROLLER = "tests.plugins.raising_controller:Raising"
AT = 30


def crashing(crashes: str | None = None) -> dict:
    sc = {"name": "plugin-crash", "ticks": 60, "seed": 3, "world": {"targets": 2},
          "robots": [{"name": "r", "count": 2},
                     {"name": "c", "count": 1, "controller": CONTROLLER, "controller_params": {"at": AT}}]}
    if crashes is not None:
        sc["monitor"] = {"crashes": crashes}
    return sc


@pytest.mark.integration
def test_a_controller_that_raises_fails_the_run_and_names_the_crash(swarm, capsys):
    run = swarm.up(crashing(), check=False)
    assert run.code == 1, run.output[-3000:]
    assert run.report.outcome == "failed"
    (crash,) = run.report.crashes
    assert (crash.process, crash.incarnation, crash.exit_code) == ("robot/c0", 0, 1)
    assert crash.error == f"ValueError: boom at tick {AT}"
    assert crash.tick == AT, crash  # as the robot logged it: the world ticks on without it meanwhile
    (problem,) = [p for p in run.report.problems if p.code == "process_crashed"]
    assert "robot/c0" in problem.message and "incarnation 0" in problem.message
    assert f"tick {crash.tick}" in problem.message and f"ValueError: boom at tick {AT}" in problem.message
    assert "problem: process_crashed" in run.output
    assert run.report.end_tick == 60  # the run went on without c0, as ALLIANCE tolerates
    assert [p.code for p in run.report.problems] == ["process_crashed"], run.report.problems
    # `swarm report` rebuilds the report from the trace, keeps the launcher's crashes and judges them alike
    assert swarm_cli(["report", str(run.out), "--stdout"]) == 1
    rebuilt = json.loads(capsys.readouterr().out)
    assert rebuilt["crashes"] == run.report.raw["crashes"] and rebuilt["outcome"] == "failed"
    assert [p["code"] for p in rebuilt["problems"]] == ["process_crashed"]


@pytest.mark.integration
def test_the_same_crash_is_a_note_when_the_scenario_counts_crashes_in(swarm):
    run = swarm.up(crashing("note"), check=False)
    assert run.code == 0, run.output[-3000:]
    assert run.report.outcome == "ok" and not run.report.problems
    (crash,) = run.report.crashes
    assert crash.process == "robot/c0" and crash.error == f"ValueError: boom at tick {AT}"
    (note,) = [n for n in run.report.raw["notes"] if n["code"] == "process_crashed"]
    assert "robot/c0" in note["message"] and "monitor.crashes" in note["message"]
    assert swarm_cli(["report", str(run.out), "--stdout"]) == 0
