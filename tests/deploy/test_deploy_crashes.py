"""What the supervisor and the launcher make of an exit nobody asked for (report.json
`crashes`): real child processes for the supervisor's exit records (the error's last line and
the tick a robot logged), the launcher's rules (deploy/_run_end.py) on hand-made exit rows."""

from __future__ import annotations

import sys
import textwrap

import pytest

from deploy._run_end import crashes
from deploy.supervisor import ProcessSpec, Supervisor
from tests.helpers import wait_until


@pytest.fixture
def sup(tmp_path):
    s = Supervisor(tmp_path / "logs", stop_timeout=2.0)
    yield s
    s.close()


def python(name: str, code: str) -> ProcessSpec:
    return ProcessSpec(name, [sys.executable, "-c", textwrap.dedent(code)])


def test_an_exit_record_has_the_last_tracebacks_error_and_the_tick_the_process_logged(sup):
    c = sup.start(python("robot/c0", """
        import logging, sys
        logging.basicConfig(level=logging.INFO, format="%(name)s %(levelname)s %(message)s")
        logging.getLogger("robot_agent").error("robot/c0 crashed at tick 17")
        try:
            raise KeyError("first")
        except KeyError:
            raise ValueError("boom\\nsecond line")
        """))
    wait_until(lambda: c.exits, 20, what="the exit")
    (rec,) = c.exits
    assert (rec.returncode, rec.expected, rec.reason) == (1, False, "unexpected")
    assert rec.error == "ValueError: boom" and rec.tick == 17  # the chained exception's, not KeyError's


def test_without_a_traceback_the_error_is_the_last_line_and_a_requested_kill_is_expected(sup):
    c = sup.start(python("world", "import sys; print('world: bad things'); print(); sys.exit(4)"))
    wait_until(lambda: c.exits, 20, what="the exit")
    assert (c.exits[0].error, c.exits[0].tick, c.exits[0].expected) == ("world: bad things", None, False)
    k = sup.start(python("robot/k", "import time; print('up', flush=True); time.sleep(60)"))
    wait_until(lambda: "up" in (sup.log_dir / "robot-k.log").read_text(), 20, what="robot/k up")
    sup.signal("robot/k", "kill")
    wait_until(lambda: k.exits, 20, what="the kill")
    assert (k.exits[0].returncode, k.exits[0].expected, k.exits[0].reason) == (-9, True, "kill requested")


def row(process: str, code: int, **more) -> dict:
    return dict({"process": process, "incarnation": 0, "tick": 5, "exit_code": code, "error": ""}, **more)


def test_the_launcher_counts_unplanned_exits_but_not_a_clean_one_at_the_end():
    exits = [(10.0, row("robot/r0", 1)), (10.0, row("robot/r1", 0)), (19.5, row("world", 0)),
             (20.5, row("monitor", -9))]
    # the world's exit with 0 half a second before the end was heard is the end
    assert [c["process"] for c in crashes(exits, 20.0, [], set())] == ["robot/r0", "robot/r1", "monitor"]
    assert len(crashes(exits, None, [], set())) == 4  # no end ever: any exit by itself is a crash


def test_a_process_on_another_host_crashes_by_its_nodes_report():
    """Its tick as the robot logged it (the node's detail), else the monitor's when the report came."""
    reports = [{"target": "robot/r1", "event": "exited", "expected": False, "returncode": 1, "incarnation": 2,
                "tick": 33, "detail": "unexpected (crashed at tick 30): ValueError: boom"},
               {"target": "robot/r1", "event": "exited", "expected": False, "returncode": -9, "incarnation": 3,
                "tick": 40, "detail": "unexpected"},
               {"target": "robot/r1", "event": "exited", "expected": True, "returncode": -9, "detail": "kill requested"},
               {"target": "robot/r0", "event": "exited", "expected": False, "returncode": 1, "detail": "unexpected"}]
    assert crashes([], None, reports, {"robot/r1"}) == [
        {"process": "robot/r1", "incarnation": 2, "tick": 30, "exit_code": 1, "error": "ValueError: boom"},
        {"process": "robot/r1", "incarnation": 3, "tick": 40, "exit_code": -9, "error": ""}]


def test_a_crash_tick_of_thousands_of_digits_is_no_number():
    """A child's output is read line by line into its log; a 'crashed at tick' with thousands of
    digits made int() raise in that loop, which then stopped draining the child's pipe."""
    from deploy._child import CRASH_TICK

    assert int(CRASH_TICK.search(b"robot r0 crashed at tick 30: ValueError").group(1)) == 30
    assert CRASH_TICK.search(b"crashed at tick " + b"9" * 5000) is None
