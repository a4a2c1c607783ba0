"""Crashes in the run's verdict (monitor.assess_crashes, with_verdict), on hand-made reports:
report.json's `crashes` (the launcher's unplanned exits) fail the run, one problem each naming
process, incarnation, tick, exit code and error; monitor.crashes = "note" makes them a note."""

from __future__ import annotations

from monitor import assess_crashes, with_verdict

WHOLE = {"ticks_planned": 100, "ticks": 100, "end_tick": 100}
BOOM = {"process": "robot/c0", "incarnation": 1, "tick": 42, "exit_code": 1, "error": "ValueError: boom"}


def codes(entries):
    return [e["code"] for e in entries]


def test_a_crash_is_a_problem_that_names_it():
    problems, notes = assess_crashes({"crashes": [BOOM]})
    assert codes(problems) == ["process_crashed"] and not notes
    text = problems[0]["message"]
    for part in ("robot/c0", "incarnation 1", "exited with code 1", "at tick 42", "ValueError: boom", "logs/robot-c0.log"):
        assert part in text, (part, text)
    assert 'monitor.crashes = "note"' in text  # says how a scenario counts crashes in


def test_a_kill_by_a_signal_says_the_signal_and_no_error_says_so():
    (p,), _ = assess_crashes({"crashes": [dict(BOOM, exit_code=-9, error="")]})
    assert "killed by signal 9" in p["message"] and "no error in its log" in p["message"]


def test_with_the_scenario_counting_crashes_in_they_are_one_note():
    problems, notes = assess_crashes({"crashes": [BOOM, dict(BOOM, process="world", incarnation=0)]}, "note")
    assert not problems and codes(notes) == ["process_crashed"]
    assert "2 process(es)" in notes[0]["message"] and "world (incarnation 0)" in notes[0]["message"]


def test_many_crashes_are_named_up_to_five():
    rows = [dict(BOOM, process=f"robot/r{i}") for i in range(8)]
    problems, _ = assess_crashes({"crashes": rows})
    assert len(problems) == 6 and "3 more" in problems[-1]["message"]


def test_no_crashes_nothing_said():
    assert assess_crashes({}) == ([], []) and assess_crashes({"crashes": []}) == ([], [])
    assert assess_crashes({"crashes": ["junk", 3]}) == ([], [])


def test_with_verdict_fails_a_whole_run_with_a_crash_and_not_with_the_note():
    assert with_verdict(dict(WHOLE))["outcome"] == "ok"
    rep = with_verdict(dict(WHOLE, crashes=[BOOM]))
    assert rep["outcome"] == "failed" and codes(rep["problems"]) == ["process_crashed"]
    rep = with_verdict(dict(WHOLE, crashes=[BOOM]), crashes="note")
    assert rep["outcome"] == "ok" and codes(rep["notes"]) == ["process_crashed"] and not rep["problems"]


def test_a_stop_asked_for_is_outcome_stopped_and_only_what_it_explains_becomes_a_note():
    from monitor import with_verdict

    cut = {"ticks_planned": 1000, "ticks": 412, "end_tick": 412}
    rep = with_verdict(dict(cut), stopped_by="swarm down")
    assert rep["outcome"] == "stopped" and rep["problems"] == []
    assert [n["code"] for n in rep["notes"]] == ["stopped", "ended_early"]
    assert rep["notes"][0]["message"] == "the run was stopped at tick 412 by swarm down"
    # another failure still fails the run
    rep = with_verdict(dict(cut), [{"code": "launcher_failure", "message": "x"}], stopped_by="Ctrl-C")
    assert rep["outcome"] == "failed" and [p["code"] for p in rep["problems"]] == ["launcher_failure"]
    # stopped once it had reached its end: it is whole
    rep = with_verdict({"ticks_planned": 1000, "ticks": 1000, "end_tick": 1000}, stopped_by="SIGTERM")
    assert rep["outcome"] == "ok" and rep["notes"][0]["code"] == "stopped"
    # not stopped: as before
    assert with_verdict(dict(cut))["outcome"] == "failed"
