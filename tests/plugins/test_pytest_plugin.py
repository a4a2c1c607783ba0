"""The pytest plugin's `swarm` fixture on a real swarm, and its trace properties held
against the monitor's report and against doctored traces (a property that cannot fail
proves nothing)."""

from __future__ import annotations

import copy

import pytest

from deploy.pytest_plugin import Report, Swarm, SwarmRunFailed, _processes_marked
from monitor._properties import Trace

pytest_plugins = ["pytester"]

SMALL = {"name": "plugin-small", "ticks": 120, "seed": 3, "world": {"targets": 4},
         "robots": [{"name": "r", "count": 3}]}
KILL = {"at": 40, "kind": "kill", "target": "r1"}
TAU = 3.0  # alliance.tau, the seed's default: a silent teammate is presumed dead after it


@pytest.mark.integration
def test_up_runs_real_processes_and_the_trace_agrees_with_the_report(swarm):
    run = swarm.up(SMALL, faults=[KILL], seed=3)
    assert isinstance(run.report, Report) and run.code == 0 and run.report.outcome == "ok"
    assert run.report.robots == ["r0", "r1", "r2"] and run.report.cmommt.ticks == 120
    found = run.trace.assert_every_kill_detected(within_s=TAU + 0.5)
    (d,) = found
    (row,) = run.report.detections  # the monitor's own computation, from the same broadcasts
    assert (d.robot, d.detected_tick, d.detected_by) == (row.robot, row.detected_tick, row.detected_by)
    run.trace.assert_no_body_driven_after_death()
    before, after = run.trace.observed_before_after(40, 30)
    assert 0.0 <= after <= 1.0 and 0.0 <= before <= 1.0
    assert run.trace.observed_fraction() == pytest.approx(run.report.cmommt.observed_fraction)
    assert "ready" in run.log("robot/r0")
    with pytest.raises(AssertionError, match="bound 1 s"):
        run.trace.assert_every_kill_detected(within_s=1.0)  # tau is 3 s: a tighter bound must fail


def test_sim_gives_the_same_report_type_and_trace_properties(swarm):
    run = swarm.sim(SMALL, faults=[KILL], seed=3)
    assert run.report.cmommt.ticks == 120 and run.report.seed == 3
    (d,) = run.trace.assert_every_kill_detected(within_s=TAU + 0.5)
    assert (d.robot, d.detected_tick) == (run.report.detections[0].robot, run.report.detections[0].detected_tick)
    run.trace.assert_no_body_driven_after_death()
    assert run.trace.observed_fraction() == pytest.approx(run.report.cmommt.observed_fraction)


def _records(run) -> list[dict]:
    return copy.deepcopy(run._records)


def test_the_properties_fail_on_traces_that_break_them(swarm):
    run = swarm.sim(SMALL, faults=[KILL], seed=3)
    recs = _records(run)
    # a dead body that moves: r1 (index 1) nudged at tick 60
    for r in recs:
        if r["rec"] == "truth" and r["m"]["tick"] == 60:
            r["m"]["poses"][1][0] += 5.0
    bad = Trace(recs, 0.1)
    with pytest.raises(AssertionError, match="r1 at tick 60: dead, yet moved 5"):
        bad.assert_no_body_driven_after_death()
    # a body alive while its robot is down
    recs = _records(run)
    for r in recs:
        if r["rec"] == "truth" and r["m"]["tick"] == 70:
            r["m"]["alive"][1] = True
    with pytest.raises(AssertionError, match="alive while its robot was down"):
        Trace(recs, 0.1).assert_no_body_driven_after_death()
    # nobody notices: every teammate keeps listing r1
    recs = _records(run)
    for r in recs:
        if r["rec"] == "activity" and r["m"]["robot"] != "r1" and "r1" not in r["m"]["robots_present"]:
            r["m"]["robots_present"].append("r1")
    with pytest.raises(AssertionError, match="no teammate ever noticed"):
        Trace(recs, 0.1).assert_every_kill_detected(within_s=100)
    # no fault at all: the kill properties refuse to pass vacuously
    quiet = Trace([r for r in _records(run) if r["rec"] != "fault"], 0.1)
    with pytest.raises(AssertionError, match="nothing to detect"):
        quiet.assert_every_kill_detected(within_s=100)


def test_a_failed_run_raises_unless_asked_not_to(swarm):
    # a world that must wait for a robot nobody starts (join at the end) ends early: exit != 0
    raw = {**SMALL, "ticks": 40, "world": {"targets": 2, "start_timeout": 0.0}}
    with pytest.raises(SwarmRunFailed, match="exit code"):
        swarm.up(raw, args=["--start-timeout", "0.001"], timeout=120)


def test_cleanup_kills_what_a_run_left_behind(tmp_path):
    import subprocess
    import sys
    import time

    s = Swarm(tmp_path)
    env = {**__import__("os").environ, "ALLIANCE_SWARM_TEST_RUN": s.mark}
    orphan = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 10  # until the child has exec'd (with its environment)
        while _processes_marked(s.mark) != [orphan.pid] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _processes_marked(s.mark) == [orphan.pid]
        s_left = s.close()
        assert s_left == [orphan.pid] and orphan.wait(timeout=10) == -9
        assert _processes_marked(s.mark) == []
    finally:
        if orphan.poll() is None:
            orphan.kill()


def test_long_runs_are_skipped_unless_asked_for(pytester):
    pytester.makepyfile("""
        import pytest

        @pytest.mark.swarm_long
        def test_long():
            pass

        def test_short():
            pass
    """)
    pytester.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=1, skipped=1)
    pytester.runpytest("-p", "no:cacheprovider", "--swarm-long").assert_outcomes(passed=2)


def test_a_detection_at_one_tick_names_the_first_in_robot_order_not_in_arrival_order():
    def act(robot, tick, present):
        return {"rec": "activity", "m": {"robot": robot, "tick": tick, "robots_present": present, "task": "",
                                         "completed": []}}

    truth = {"rec": "truth", "m": {"tick": 0, "robot_ids": ["r0", "r1", "r2"], "alive": [True] * 3,
                                   "poses": [[0, 0, 0]] * 3, "targets": [], "observing": [[], [], []]}}
    recs = [truth, act("r2", 0, ["r0", "r1"]), act("r0", 0, ["r1", "r2"]),
            {"rec": "fault", "fault": {"kind": "kill", "target": "r1", "tick": 5, "result": "ok"}},
            act("r2", 30, ["r0"]), act("r0", 30, ["r2"])]
    (d,) = Trace(recs, 0.1).detections()
    assert (d.detected_tick, d.detected_by, d.latency_s) == (30, "r0", 2.5)
