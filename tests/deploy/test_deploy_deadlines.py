"""Realtime deadline misses in the run's verdict (monitor.assess_deadlines).

Pure: the rule on hand-built reports (which misses count, which a fault explains, the limit).
Real: `swarm up` in realtime with one robot too slow for its rate fails with
`deadlines_missed`; the same run with the limit at 1 (the rule off) exits 0, so it is the
rule that fails it."""

from __future__ import annotations

import json

import pytest

from monitor import assess_deadlines, with_verdict
from tests.deploy.test_deploy_up_faults import Up


def report(per_robot, robot_ticks=400, mode="realtime", faults=()):
    return {"world": {"mode": mode, "deadline_misses": sum(per_robot.values()),
                      "deadline_misses_per_robot": dict(per_robot), "robot_ticks": robot_ticks},
            "faults": [dict(f) for f in faults]}


def codes(entries):
    return [e["code"] for e in entries]


def test_more_misses_than_the_limit_is_a_problem_and_fewer_a_note():
    problems, notes = assess_deadlines(report({"r0": 30, "r1": 1}), 0.05)
    assert codes(problems) == ["deadlines_missed"] and not notes
    assert "31 of 400 robot-ticks (7.8 %)" in problems[0]["message"] and "r0 30" in problems[0]["message"]
    problems, notes = assess_deadlines(report({"r0": 19}), 0.05)
    assert not problems and codes(notes) == ["deadline_misses"]
    assert assess_deadlines(report({}), 0.05) == ([], [])


def test_the_limit_at_one_turns_the_rule_off():
    assert assess_deadlines(report({"r0": 400}), 1.0)[0] == []


def test_a_process_faults_robot_does_not_count_and_link_faults_make_it_a_note():
    kill = {"kind": "kill", "target": "r0", "tick": 10}
    assert assess_deadlines(report({"r0": 300}, faults=[kill]), 0.05) == ([], [])
    problems, _ = assess_deadlines(report({"r0": 300, "r1": 40}, faults=[kill]), 0.05)
    assert codes(problems) == ["deadlines_missed"]  # r1's misses still count
    loss = {"kind": "loss", "target": "r1", "tick": 10}
    problems, notes = assess_deadlines(report({"r1": 40}, faults=[loss]), 0.05)
    assert not problems and codes(notes) == ["deadline_misses_by_fault"] and "loss" in notes[0]["message"]
    problems, notes = assess_deadlines(report({"r1": 40}), 0.05, links_impaired=True)
    assert not problems and "bus impairments" in notes[0]["message"]


def test_lockstep_and_a_report_without_the_worlds_account_are_left_alone():
    assert assess_deadlines(report({"r0": 300}, mode="lockstep"), 0.05) == ([], [])
    assert assess_deadlines({"faults": []}, 0.05) == ([], [])
    assert assess_deadlines(report({"r0": 300}, robot_ticks=0), 0.05) == ([], [])


def test_with_verdict_fails_the_run_only_when_given_the_limit():
    rep = report({"r0": 300})
    rep.update(ticks_planned=100, ticks=100, end_tick=100)
    assert with_verdict(dict(rep))["outcome"] == "ok"  # the monitor's own verdict has no world account
    assert with_verdict(dict(rep), max_missed_share=0.05)["outcome"] == "failed"


SLOW = """name = "slow"
seed = 3
ticks = {ticks}
mode = "realtime"
tick_seconds = 0.1
[world]
targets = 2
realtime_hz = 10.0
[[robots]]
name = "r"
count = 2
[[robots]]
name = "s"
count = 1
controller = "tests.deploy.slow_controller:Slow"
{faults}
"""


def slow_scenario(tmp_path, ticks=40, faults=""):
    p = tmp_path / "slow.toml"
    p.write_text(SLOW.format(ticks=ticks, faults=faults))
    return p


@pytest.mark.integration
@pytest.mark.slow
def test_a_realtime_run_with_a_robot_too_slow_for_its_rate_fails_and_says_why(tmp_path):
    up = Up(tmp_path, slow_scenario(tmp_path))
    assert up.wait(120) == 1, up.text()
    rep = up.report()
    assert rep["end_reason"] == "end" and rep["outcome"] == "failed"
    (problem,) = [p for p in rep["problems"] if p["code"] == "deadlines_missed"]
    world = json.loads((up.out / "world.json").read_text())
    assert world["deadline_misses_per_robot"].get("s0", 0) >= 30, world  # nearly every one of its 40 ticks
    assert world["robot_ticks"] >= 3 * 40 - 3, world
    assert "s0" in problem["message"] and "deadlines_missed" in up.text()
    assert [p["code"] for p in rep["problems"]] == ["deadlines_missed"], rep["problems"]  # nothing else wrong


@pytest.mark.integration
def test_the_same_run_with_the_limit_at_one_is_green(tmp_path):
    """Ablation: the rule is what fails the run above, not something else the slow robot does."""
    up = Up(tmp_path, slow_scenario(tmp_path), "--set", "monitor.max_missed_share=1.0")
    assert up.wait(120) == 0, up.text()
    rep = up.report()
    assert rep["outcome"] == "ok" and rep["world"]["deadline_misses"] >= 30, rep["world"]
    assert any(n["code"] == "deadline_misses" for n in rep["notes"]), rep["notes"]
