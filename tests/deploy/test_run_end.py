"""The launcher's end-of-run decision (deploy/_run_end.py), called directly: no process, no
session, no file. What an exit means, when the wait after the end is over, and the verdict and
exit code from the exit records, the faults and the monitor's report."""

from __future__ import annotations

import signal
from pathlib import Path
from types import SimpleNamespace

import pytest

from deploy import _run_end as end
from deploy._run_end import MonitorView
from swarm_bus import parse_scenario

DISK_FULL = 75


def action(name: str, expected: bool = False, code: int = 1, **more) -> str:
    kw = dict(disk_full_exit=DISK_FULL, interrupted=False, failed=False, monitor_restarts=0) | more
    return end.exit_action(name, expected, code, **kw)


def test_what_an_exit_means():
    assert action("monitor") == "restart_monitor"
    assert action("monitor", monitor_restarts=end.MONITOR_RESTARTS) == "service_exit"  # no more restarts
    assert action("monitor", interrupted=True) == action("monitor", failed=True) == "service_exit"
    assert action("monitor", code=DISK_FULL) == action("robot/r0", expected=True, code=DISK_FULL) == "disk_full"
    assert action("world") == action("router") == "service_exit"
    assert action("robot/r0") == "" and action("world", expected=True) == ""


def test_a_service_gone_before_the_end_fails_the_run_once_the_end_had_its_second():
    exits = [(10.0, "world", SimpleNamespace(returncode=3))]
    logs = Path("/runs/x/logs")
    assert end.service_failure(exits, False, 10.5, logs) == ""  # the end message may be just behind
    assert end.service_failure(exits, False, 11.5, logs) == (
        "world exited unexpectedly with code 3 (see /runs/x/logs/world.log)")
    assert end.service_failure(exits, True, 99.0, logs) == ""  # the end explains it


def monitor(running=True, live=True, started_at=0.0, restart_pending=False) -> MonitorView:
    return MonitorView(running, live, started_at, restart_pending)


def test_the_wait_after_the_end_is_over_when_the_report_is_there_or_the_monitor_cannot_write_one():
    assert not end.end_wait_over(monitor(), 100.0, False, 101.0)
    assert end.end_wait_over(monitor(), 100.0, True, 101.0)
    assert end.end_wait_over(monitor(running=False), 100.0, False, 101.0)
    assert not end.end_wait_over(monitor(running=False, restart_pending=True), 100.0, False, 101.0)  # it comes back
    late = monitor(started_at=105.0)  # started after the end: SIGTERM (at shutdown) makes it write what it has
    assert not end.end_wait_over(late, 100.0, False, 105.0 + end.LATE_MONITOR_SECONDS - 1)
    assert end.end_wait_over(late, 100.0, False, 105.0 + end.LATE_MONITOR_SECONDS + 1)
    assert end.end_wait_over(monitor(), 100.0, False, 100.0 + end.END_GRACE_SECONDS + 1)


def test_the_end_is_relayed_once_a_second_to_a_live_monitor_after_the_end_and_its_start():
    assert not end.relay_end_due(monitor(), 100.0, 0.0, 100.5)
    assert end.relay_end_due(monitor(), 100.0, 0.0, 101.5)
    assert not end.relay_end_due(monitor(), 100.0, 101.5, 102.0)  # relayed half a second ago
    assert not end.relay_end_due(monitor(started_at=101.0), 100.0, 0.0, 101.5)  # it only just started
    assert not end.relay_end_due(monitor(live=False), 100.0, 0.0, 102.0)
    assert end.stall(0.0, end.STALL_SECONDS - 1, 7) == ""
    assert end.stall(0.0, end.STALL_SECONDS + 1, 7) == f"no progress for {end.STALL_SECONDS:.0f}s at tick 7"


def test_who_stopped_the_run():
    assert end.stopped_by(False, True, signal.SIGINT) == ""
    assert end.stopped_by(True, True, signal.SIGTERM) == "swarm down"
    assert end.stopped_by(True, False, signal.SIGINT) == "Ctrl-C"
    assert end.stopped_by(True, False, signal.SIGHUP) == "SIGHUP"


def test_the_processes_rows_and_the_refusals_merged():
    exits = {"world": [{"expected": True}], "robot/r0": [{"expected": False}, {"expected": True}]}
    assert end.process_rows(exits, {"world": 1, "robot/r0": 2}) == {
        "world": {"incarnations": 1, "exits": exits["world"], "unexpected_exits": 0},
        "robot/r0": {"incarnations": 2, "exits": exits["robot/r0"], "unexpected_exits": 1}}
    report = {"world": {"refused": {"tick": 2}, "forged": {}}, "refusals": {"world": {"refused": {"tick": 5, "x": 1}}}}
    end.add_refusals(report, {"refused": {"k": 1}, "forged": {}})
    assert report["refusals"] == {"world": {"refused": {"tick": 5, "x": 1}, "forged": {}},
                                  "supervisor": {"refused": {"k": 1}, "forged": {}}}
    quiet = {}
    end.add_refusals(quiet, {"refused": {}, "forged": {}})
    assert quiet == {}


def codes(problems: list[dict]) -> list[str]:
    return [p["code"] for p in problems]


def test_the_problems_only_the_launcher_knows():
    report = {"faults": [{"request": 7}], "processes": {"monitor": {"exits": [{"returncode": -9, "reason": "unexpected"}]}}}
    controls = [{"action": "kill", "target": "robot/r0", "request": 7, "src": "monitor"},
                {"action": "kill", "target": "robot/r1", "request": 9, "src": "intruder"}]
    found = end.launcher_problems(report, monitor_wrote=False, controls_done=controls, disk_full="", failure="")
    assert codes(found) == ["monitor_lost", "unrequested_process_control"]
    assert "(-9: unexpected)" in found[0]["message"] and "request 9" in found[1]["message"]
    full = end.launcher_problems({}, monitor_wrote=True, controls_done=[], disk_full="the run folder is full",
                                 failure="disk full: the run folder is full")
    assert codes(full) == ["disk_full"]  # its failure is the disk's, said once
    assert codes(end.launcher_problems({}, monitor_wrote=True, controls_done=[], disk_full="",
                                       failure="start-up failed: x")) == ["launcher_failure"]


SC = parse_scenario({"name": "end", "ticks": 10, "robots": [{"name": "r", "count": 1}]})


def report_of(**launcher) -> dict:
    return {"scenario": "end", "complete": True, "cmommt": {"A": 1.0}, "problems": [], "notes": [], "ticks": 10,
            "ticks_planned": 10, "end_tick": 10,
            "launcher": dict({"stopped_by": ""}, **launcher)}


@pytest.mark.parametrize("loop_code, stopped_by, problems, code", [
    (0, "", [], 0),
    (0, "", [{"code": "launcher_failure", "message": "x"}], 1),  # a problem makes 0 a 1
    (130, "Ctrl-C", [], 130),
    (130, "swarm down", [], 0),  # asked for, and it stopped cleanly
    (130, "swarm down", [{"code": "launcher_failure", "message": "x"}], 1),
    (1, "", [], 1),
])
def test_the_exit_code(loop_code, stopped_by, problems, code):
    report = report_of(stopped_by=stopped_by)
    assert end.decide(report, SC, problems, loop_code) == code
    assert report["launcher"]["exit_code"] == code and report["launcher_problems"] == problems
    assert report["outcome"] and (report["problems"] != []) == bool(problems)
