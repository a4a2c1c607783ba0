"""`swarm up`'s printed summary: what a box run shows and what it leaves out (pure, no processes)."""

from pathlib import Path

from rich.console import Console

from deploy._up import _box_score, print_summary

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
