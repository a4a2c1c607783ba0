"""`swarm up`'s printed summary: what a box run shows and what it leaves out (pure, no processes), and
what `swarm sim`, `swarm fault`, bad flags and a real box run's monitor say."""

from pathlib import Path

import pytest
from rich.console import Console

from deploy._summary import print_summary
from deploy._up import _box_score

BOX_REPORT = {
    "scenario": "boxpush-heterogeneity", "seed": 1, "mode": "lockstep", "ticks": 2800, "targets": 0,
    "cmommt": {"A": 0.0, "observed_fraction": 0.0, "ticks": 2800},
    "box": {"progress": 54.0, "max_misalignment": 2.0},
    "faults": [{"tick": 800, "kind": "replace", "target": "GREEN", "result": "ok", "params": {"body": "genghis"}}],
    "detections": [{"robot": "GREEN", "fault_tick": 800, "detected_by": "BLUE", "detected_tick": 892,
                    "latency_seconds": 9.200000000000001}],
    "takeovers": [{"robot": "GREEN", "task": "push_left", "fault_tick": 800, "taken_by": "BLUE", "taken_tick": 901,
                   "latency_seconds": 10.100000000000001}],
    "broadcasts": {"GREEN": {"incarnations": [0, 1], "last_tick": 2790, "body": "genghis"}},
}


def summary(report) -> str:
    con = Console(record=True, width=160, force_terminal=False)
    print_summary(con, report, Path("/tmp/run"), 0)
    return con.export_text()


def test_box_run_summary():
    text = summary(BOX_REPORT)
    assert "box.progress" in text and "cmommt." not in text
    assert "9.2 " in text and "10.1 " in text and "9.200000000000001" not in text
    assert "push_left" in text  # the takeover table
    assert "GREEN replaced (body genghis) at tick 800" in text and "restarted" not in text


def test_cmommt_run_summary_keeps_its_rows_and_says_why_no_takeovers():
    rep = {"scenario": "c", "ticks": 10, "cmommt": {"A": 1.5, "observed_fraction": 0.75},
           "faults": [{"tick": 3, "kind": "restart", "target": "r1", "result": "ok"}],
           "takeovers": [], "takeovers_note": "none reported: in CMOMMT every robot does the same tasks",
           "broadcasts": {"r1": {"incarnations": [0, 1], "last_tick": 9}}}
    text = summary(rep)
    assert "cmommt.A" in text and "cmommt.observed_fraction" in text
    assert "r1 restarted at tick 3" in text and "in CMOMMT every robot" in text


def test_box_score_from_the_status_text():
    assert _box_score("tick 5/3000  box 54.0/1000  misalignment 2.0  robots alive 2/2  faults 0") \
        == "box 54.0/1000  "
    assert _box_score("") == ""


def test_an_undo_says_what_it_ends_not_its_rule_id():
    rep = {"scenario": "c", "ticks": 100, "cmommt": {"A": 1.0},
           "faults": [{"tick": 30, "kind": "loss", "target": "", "ident": 1, "params": {"probability": 0.5}},
                      {"tick": 40, "kind": "pause", "target": "r1", "ident": 2},
                      {"tick": 50, "kind": "resume", "target": "r1", "ident": 1000002, "undoes": 2},
                      {"tick": 60, "kind": "heal", "target": "fault1", "ident": 1000001, "undoes": 1}]}
    text = summary(rep)
    assert "heal (end of loss from tick 30)" in text and "fault1" not in text
    assert "resume (end of pause r1 from tick 40)" in text
    # a heal by hand (swarm fault heal fault1) names the rule the same way
    rep["faults"] = rep["faults"][:1] + [{"tick": 35, "kind": "heal", "target": "fault1", "ident": 2000001}]
    text = summary(rep)
    assert "heal (end of loss from tick 30)" in text and "fault1" not in text


def test_the_robots_row_without_robots_listed_above_is_not_other_robots():
    exit_ok = {"incarnations": 1, "unexpected_exits": 0, "exits": [{"returncode": 0, "reason": "exited at the end"}]}
    procs = {"world": dict(exit_ok), **{f"robot/r{i}": dict(exit_ok) for i in range(4)}}
    text = summary({"scenario": "c", "processes": procs})
    assert "4 robots" in text and "other" not in text
    procs["robot/r0"] = {"incarnations": 2, "unexpected_exits": 0,
                         "exits": [{"returncode": -9, "reason": "kill requested"}, exit_ok["exits"][0]]}
    assert "3 other robots" in summary({"scenario": "c", "processes": procs})


def test_a_box_run_shows_no_targets_and_counts_the_robots_that_took_part():
    text = summary(BOX_REPORT)
    assert not any(line.strip("│┃ ").startswith("targets ") for line in text.splitlines()), text
    # GENGHIS's join was never reached: in the scenario, not in the run
    rep = dict(BOX_REPORT, robots=["GREEN", "BLUE", "GENGHIS"],
               broadcasts={"GREEN": {"incarnations": [0]}, "BLUE": {"incarnations": [0]}},
               processes={"robot/GENGHIS": {"incarnations": 0, "unexpected_exits": 0, "exits": []}})
    row = next(line for line in summary(rep).splitlines() if "robots (count)" in line)
    assert "2 of 3" in row
    rep["broadcasts"] = dict(rep["broadcasts"], GENGHIS={"incarnations": [0]})
    row = next(line for line in summary(rep).splitlines() if "robots (count)" in line)
    assert row.rstrip("│ ").endswith("3") and " of " not in row


def test_a_fault_with_no_target_is_accepted_without_a_double_space():
    from monitor._fault_cli import accepted_line

    assert accepted_line({"kind": "loss", "target": "", "at": 1801.0}, "loss", "", 0.0, "s") \
        == "accepted: loss at tick 1801 by the monitor of s"
    assert accepted_line({}, "kill", "r3", 412.0, "s") == "accepted: kill r3 at tick 412 by the monitor of s"


def test_a_multi_seed_sim_says_why_it_has_no_plots(tmp_path, capsys):
    from deploy.cli import main

    out = tmp_path / "sim2"
    assert main(["sim", "cmommt-paper", "--seeds", "2", "--ticks", "20", "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "plots:  none for a multi-seed sim" in text and "(none written)" not in text


def test_a_bad_flag_of_a_verb_prints_that_verbs_usage(capsys):
    from deploy.cli import main

    with pytest.raises(SystemExit) as e:
        main(["up", "cmommt-paper", "--bogus"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.startswith("usage: swarm up ") and "unrecognized arguments: --bogus" in err
    with pytest.raises(SystemExit):
        main(["--bogus"])
    assert capsys.readouterr().err.startswith("usage: swarm [-h]")


@pytest.mark.integration
def test_a_box_run_logs_its_box_score_not_a_cmommt_one(tmp_path):
    """A real box-pushing swarm up: the monitor's last line and the summary speak of the box."""
    import json

    from tests.helpers import run_swarm_up

    out = tmp_path / "run"
    code, text = run_swarm_up("boxpush-heterogeneity-nolearning", "--ticks", "60", "--out", str(out), timeout=180)
    assert code == 0, text
    log = (out / "logs" / "monitor.log").read_text()
    assert "report written: box progress=" in log and "A=" not in log
    assert "box.progress" in text and "box" in json.loads((out / "report.json").read_text())


def test_a_box_sim_prints_no_observed_fraction(tmp_path, capsys):
    from deploy.cli import main

    assert main(["sim", "boxpush-heterogeneity-nolearning", "--ticks", "30", "--out", str(tmp_path / "b"),
                 "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "box.progress" in text and "observed fraction" not in text
