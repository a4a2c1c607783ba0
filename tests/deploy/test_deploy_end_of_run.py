"""A robust end of run (issue 18): a link fault still in force at the end does not fail a
completed run, and every process's message counters reach report.json."""

from __future__ import annotations

import json

import pytest

from tests.helpers import run_swarm_up

pytestmark = pytest.mark.integration

# Every sender loses every message from tick 30 on, to the end: the world's end clock to the
# launcher included, unless end-of-run messages are exempt from impairment.
LOSS_AT_END = """
name = "loss-at-end"
ticks = 36
seed = 3
[world]
targets = 3
lockstep_deadline = 0.2
[[robots]]
name = "r"
count = 2
[monitor]
# every sensors message is lost from tick 30 on, so the lockstep world waits out its deadline
# each tick: on purpose here (this test is about the end getting through, not about replay)
lockstep_misses = "note"
[[faults]]
at = 30
kind = "loss"
target = ""
params = {probability = 1.0}
"""


def test_a_loss_rule_in_force_at_the_end_still_ends_the_run_green(tmp_path):
    sc = tmp_path / "loss.toml"
    sc.write_text(LOSS_AT_END)
    out = tmp_path / "run"
    code, text = run_swarm_up(str(sc), "--out", str(out), timeout=240)
    rep = json.loads((out / "report.json").read_text())
    assert code == 0, text
    assert rep["world"]["outcome"] == "completed", rep.get("world")
    assert rep["outcome"] == "ok", rep.get("problems")
    # the end itself got through the rule: to the launcher, and to the robots, which exited on it
    assert rep["launcher"]["end_clock_seen"] is True
    for rid in ("r0", "r1"):
        (ex,) = rep["processes"][f"robot/{rid}"]["exits"]
        assert ex["returncode"] == 0 and ex["reason"] != "stopped at the end of the run", ex
    # the counters of every process reach the report: the robots dropped what the rule cut
    by = rep["messages"]["by_process"]
    for name in ("world", "robot/r0", "robot/r1", "monitor"):
        assert name in by, sorted(by)
    assert by["robot/r0"]["dropped_by_impairment"] > 0 and by["robot/r1"]["dropped_by_impairment"] > 0
    assert rep["messages"]["dropped_by_impairment"] >= by["robot/r0"]["dropped_by_impairment"]
