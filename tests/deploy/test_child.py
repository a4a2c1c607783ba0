"""deploy/_child.py, called directly (no process started): what an incarnation's output and
return code say about its exit, and the flags a (re)started robot is given."""

from __future__ import annotations

import json

from deploy._child import Child, ExitRecord, OutputScan, ProcessSpec, exit_detail, exit_reason, impairment_flags

DISK_FULL = 75


def scanned(*lines: bytes) -> OutputScan:
    scan = OutputScan()
    for line in lines:
        scan.feed(line)
    return scan


def test_the_error_is_the_last_tracebacks_exception_line_else_the_last_line():
    scan = scanned(b"robot_agent ERROR robot/c0 crashed at tick 17", b"Traceback (most recent call last):",
                   b'  File "x.py", line 1, in <module>', b"KeyError: 'first'", b"", b"During handling ...",
                   b"Traceback (most recent call last):", b"  File \"x.py\", line 3", b"ValueError: boom", b"  ")
    assert (scan.said(), scan.crash_tick) == ("ValueError: boom", 17)
    assert scanned(b"world: bad things", b"", b"   ").said() == "world: bad things"
    assert scanned().said() == "" and scanned().crash_tick is None
    assert scanned(b"crashed at tick " + b"9" * 5000).crash_tick is None  # no int() of thousands of digits
    assert len(scanned(b"x" * 1000).said()) == 300


def test_an_exit_is_expected_when_asked_for_after_the_end_or_clean_at_the_end():
    assert exit_reason("kill requested", "", -9, False, DISK_FULL) == (True, "kill requested")
    assert exit_reason("", "exited after the end of the run", 3, False, DISK_FULL) == (
        True, "exited after the end of the run")
    assert exit_reason("", "", 0, True, DISK_FULL) == (True, "exited at the end of the run")
    assert exit_reason("", "", 0, False, DISK_FULL) == (False, "exited by itself")
    assert exit_reason("", "", 1, True, DISK_FULL) == (False, "unexpected")
    assert exit_reason("", "", DISK_FULL, False, DISK_FULL) == (False, "disk full")


def test_an_unplanned_exits_detail_says_its_tick_and_error_a_planned_one_its_reason():
    crash = ExitRecord(2, 10, 1, False, "unexpected", 1.0, "ValueError: boom", 30)
    assert exit_detail(crash) == "unexpected (crashed at tick 30): ValueError: boom"
    assert exit_detail(ExitRecord(0, 10, -9, False, "unexpected", 1.0)) == "unexpected"
    assert exit_detail(ExitRecord(0, 10, -9, True, "kill requested", 1.0, "x", 4)) == "kill requested"


def test_a_robots_argv_takes_its_replace_impairments_and_incarnation_a_service_none():
    robot = Child(ProcessSpec("robot/r0", ["py", "-m", "robot_agent"], incarnation_flag=True))
    robot.incarnation, robot.overrides = 2, ["--body", "genghis"]
    robot.impair = impairment_flags([{"kind": "loss", "p": 0.5}, {"kind": "delay", "ticks": 1}])
    assert robot.argv() == ["py", "-m", "robot_agent", "--body", "genghis",
                            "--impair", '{"kind":"loss","p":0.5}', "--impair", '{"kind":"delay","ticks":1}',
                            "--incarnation", "2"]
    assert json.loads(robot.argv()[6]) == {"kind": "loss", "p": 0.5}
    world = Child(ProcessSpec("world", ["py", "-m", "world_service"]))
    world.incarnation = 1
    assert world.argv() == ["py", "-m", "world_service"] and not world.running and world.pid == 0
