"""`swarm up` with the real world, monitor and robots under faults: a scheduled kill
(applied at its tick, noticed by a teammate within tau + 1/rho), a run-time `swarm fault`,
the monitor killed (by the schedule and by hand) and restarted, realtime mode, Ctrl-C.

Each run is small (4 robots, a few hundred ticks): a few seconds each on the 2-core machine.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import psutil
import pytest

from monitor import read_records
from tests.helpers import REPO, kill_tree, wait_until

pytestmark = pytest.mark.integration

BASE = """
name = "{name}"
ticks = {ticks}
seed = 5
mode = "{mode}"
tick_seconds = {tick_seconds}
[world]
targets = 4
realtime_hz = {hz}
[[robots]]
name = "r"
count = 4
{faults}
"""


def scenario(tmp_path, name="uf", ticks=400, mode="lockstep", tick_seconds=0.1, hz=10.0, faults=""):
    p = tmp_path / f"{name}.toml"
    p.write_text(BASE.format(name=name, ticks=ticks, mode=mode, tick_seconds=tick_seconds, hz=hz, faults=faults))
    return p


def kill_fault(at, target, kind="kill", params=""):
    return f'[[faults]]\nat = {at}\nkind = "{kind}"\ntarget = "{target}"\n' + (f"params = {params}\n" if params else "")


# Every `swarm up` a test starts, killed at teardown even if an assertion or wait_until raised
# before the test's own wait().
_started: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _kill_ups_at_teardown():
    try:
        yield
    finally:
        while _started:
            kill_tree(_started.pop())


class Up:
    """A `swarm up` in the background, its output in a file (read while it runs)."""

    def __init__(self, tmp_path, scn, *extra):
        self.out = tmp_path / "run"
        self.log = tmp_path / "up.log"
        self.t0 = time.monotonic()
        self.p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(scn), "--out", str(self.out),
                                   "--no-progress", *extra], cwd=REPO, stdout=open(self.log, "wb"),
                                  stderr=subprocess.STDOUT, start_new_session=True,
                                  env=dict(os.environ, PYTHONUNBUFFERED="1", COLUMNS="200"))
        _started.append(self.p)

    def text(self):
        return self.log.read_text(errors="replace")

    def fault_command(self):
        """The `swarm fault --swarm-id S --connect E [--zenoh-mode client]` the launcher prints."""
        wait_until(lambda: "faults by hand:" in self.text(), 30, what="the launcher's swarm id line")
        line = next(ln for ln in self.text().splitlines() if "faults by hand:" in ln)
        m = re.search(r"swarm fault (.*?) KIND TARGET", line)
        return m.group(1).split()

    def descendants(self):
        try:
            return psutil.Process(self.p.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            return []

    def wait(self, timeout=90):
        try:
            self.p.wait(timeout)
        finally:
            if self.p.poll() is None:
                os.killpg(self.p.pid, signal.SIGKILL)
        self.seconds = time.monotonic() - self.t0
        return self.p.returncode

    def report(self):
        return json.loads((self.out / "report.json").read_text())

    def truths(self):
        return [r["m"] for r in read_records(self.out / "trace.rec") if r["rec"] == "truth"]


def no_process_left(pids):
    def gone(pid):
        try:
            return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    wait_until(lambda: all(gone(p) for p in pids), 10, what="every process of the run gone")


def dead_from(truths, rid):
    i = truths[0]["robot_ids"].index(rid)
    dead = [t["tick"] for t in truths if not t["alive"][i]]
    return dead[0] if dead else None, dead


@pytest.mark.parametrize("router", [False, True], ids=["hub", "router"])
@pytest.mark.slow
def test_kill_at_t_applied_at_t_and_detected_within_tau_plus_broadcast_period(tmp_path, router):
    """And a run-time `swarm fault kill r3` against the running swarm, applied at the next barrier."""
    # 1200 ticks: long enough that the run-time fault (a new process that must import zenoh and
    # connect, slow on a loaded machine) lands before the run ends.
    scn = scenario(tmp_path, ticks=1200, faults=kill_fault(150, "r1"))
    up = Up(tmp_path, scn, *(["--router"] if router else []))
    cmd = up.fault_command()
    trace = up.out / "trace.rec"
    wait_until(lambda: trace.exists() and sum(1 for r in read_records(trace) if r["rec"] == "truth") >= 50, 60,
               interval=0.1, what="the run ticking")  # so that the run-time fault lands mid-run
    sent = subprocess.run([sys.executable, "-m", "deploy.cli", "fault", *cmd, "--connect-timeout-ms", "20000",
                           "--wait", "30", "kill", "r3"],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert sent.returncode == 0, sent.stdout + sent.stderr
    pids = [p.pid for p in up.descendants()]
    assert up.wait() == 0, up.text()
    rep, truths = up.report(), up.truths()
    assert [t["tick"] for t in truths] == list(range(1200))

    # the scheduled kill: world truth shows r1 dead from tick 150 exactly, and for good
    first, dead = dead_from(truths, "r1")
    assert first == 150 and dead == list(range(150, 1200))
    kill = next(f for f in rep["faults"] if f["target"] == "r1")
    assert (kill["kind"], kill["tick"], kill["result"]) == ("kill", 150, "ok")
    dets = [d for d in rep["detections"] if d["robot"] == "r1"]
    assert dets, rep["detections"]
    det = dets[0]
    tau, rho = 3.0, 1.0  # the scenario defaults ([alliance]), tick_seconds 0.1
    assert det["fault_tick"] == 150 and det["detected_by"] in ("r0", "r2", "r3")
    assert 0 < det["latency_seconds"] <= tau + 1 / rho + 1e-9, det
    assert det["latency_ticks"] == det["detected_tick"] - 150

    # the run-time fault: applied at the barrier after the monitor got the request
    recs = read_records(up.out / "trace.rec")
    req = next(i for i, r in enumerate(recs) if r["rec"] == "fault_request")
    last_barrier = max([r["tick"] for r in recs[:req] if r["rec"] == "barrier"], default=-1)
    # the world holds barriers only where something may be due (BarrierAck.next_barrier): the
    # next one after the request is at most BARRIER_STRIDE ticks after the last one before it
    next_barrier = min(r["tick"] for r in recs[req:] if r["rec"] == "barrier")
    rts = [f for f in rep["faults"] if f["target"] == "r3"]
    assert rts, ("the run-time fault was never applied", rep["faults"], rep.get("invalid_fault_requests"))
    rt = rts[0]
    from monitor._service import BARRIER_STRIDE

    assert rt["kind"] == "kill" and rt["result"] == "ok" and rt["tick"] == next_barrier and rt["tick"] >= 50
    assert 0 < next_barrier - last_barrier <= BARRIER_STRIDE and not rt.get("late"), (last_barrier, rt)
    assert dead_from(truths, "r3")[0] == rt["tick"]
    assert rep["processes"]["robot/r3"]["exits"][0]["reason"] == "kill requested"
    assert ("router" in rep["processes"]) is router
    no_process_left(pids)
    print(f"\n{'router' if router else 'hub'}: detection of r1 {det['latency_seconds']:.1f} s by {det['detected_by']}, "
          f"run-time kill of r3 at tick {rt['tick']}, run {up.seconds:.1f} s")


@pytest.mark.slow
def test_monitor_kill_fault_with_restart_after_and_kill_9_by_hand(tmp_path):
    """The schedule kills the monitor at 60 (back after 0.2 s); later the test kill -9s it; the
    launcher restarts it. Two marked gaps, nothing recorded before either kill lost, the run ends
    and the report is the restarted monitor's, ended by the world's Clock(end); the kill by hand
    lost ticks no fault explains and is itself a crash (the scheduled kill is not), so the run
    exits 1 and says both."""
    scn = scenario(tmp_path, ticks=1500, faults=kill_fault(60, "", kind="monitor-kill", params="{restart_after = 0.2}"))
    up = Up(tmp_path, scn)
    trace = up.out / "trace.rec"

    def monitor_pid():
        return next((p.pid for p in up.descendants() if "monitor" in " ".join(p.cmdline()[1:3])), None)

    # the restarted monitor has recorded truth again (after the scheduled kill's gap)
    def resumed():
        if not trace.exists():
            return False
        recs = read_records(trace)
        gi = [i for i, r in enumerate(recs) if r["rec"] == "gap"]
        return bool(gi) and sum(1 for r in recs[gi[0]:] if r["rec"] == "truth") >= 20
    wait_until(resumed, 60, interval=0.2, what="the monitor back after its scheduled kill")
    pid = monitor_pid()
    before = read_records(trace)
    os.kill(pid, signal.SIGKILL)
    pids = [p.pid for p in up.descendants()]
    assert up.wait(120) == 1, up.text()
    after = read_records(trace)
    assert after[:len(before)] == before  # nothing written before the kill -9 is lost or changed
    rep = up.report()
    assert rep["end_reason"] == "end" and rep["end_tick"] == 1500
    assert rep["outcome"] == "failed", rep["problems"]
    assert sorted(p["code"] for p in rep["problems"]) == ["process_crashed", "ticks_unscored"], rep["problems"]
    (crash,) = rep["crashes"]  # the kill by hand; the scheduled monitor-kill and both restarts are explained
    assert (crash["process"], crash["incarnation"], crash["exit_code"]) == ("monitor", 1, -9), crash
    gaps = rep["gaps"]
    assert len(gaps) == 2, gaps
    # the monitor goes down only once it has recorded the truth of the tick it was killed at
    assert gaps[0]["after_tick"] >= 60 and gaps[0]["resumed_tick"] > gaps[0]["after_tick"]
    first_gap = next(i for i, r in enumerate(after) if r["rec"] == "gap")
    assert [r["fault"]["kind"] for r in after[:first_gap] if r["rec"] == "fault"] == ["monitor-kill"]  # synced before
    last_before = max(r["m"]["tick"] for r in before if r["rec"] == "truth")
    assert gaps[1]["after_tick"] >= last_before and gaps[1]["resumed_tick"] is not None
    assert [(f["kind"], f["tick"]) for f in rep["faults"]] == [("monitor-kill", 60)]
    truth_ticks = [r["m"]["tick"] for r in after if r["rec"] == "truth"]
    assert truth_ticks == sorted(set(truth_ticks))  # no tick recorded twice
    missing = rep["unrecorded_ticks"]
    assert missing == 1500 - len(truth_ticks) and missing > 0
    for g in gaps:  # the gap is exactly the ticks without truth
        assert not any(g["after_tick"] < t < g["resumed_tick"] for t in truth_ticks)
    mon = rep["processes"]["monitor"]
    assert mon["incarnations"] == 3 and mon["exits"][0]["reason"] == "kill requested" and mon["unexpected_exits"] == 1
    no_process_left(pids)
    print(f"\nmonitor gaps {[(g['after_tick'], g['resumed_tick']) for g in gaps]}, {missing} ticks unrecorded, "
          f"run {up.seconds:.1f} s")


def test_monitor_restarted_after_the_end_still_reports(tmp_path):
    """A monitor-kill near the end: the world finishes while it is down; the launcher relays the
    world's Clock(end) to the restarted monitor, whose report marks the gap as reaching the end."""
    scn = scenario(tmp_path, ticks=120, faults=kill_fault(100, "", kind="monitor-kill", params="{restart_after = 1.0}"))
    up = Up(tmp_path, scn)
    assert up.wait(90) == 0, up.text()
    rep = up.report()
    assert rep["end_reason"] == "end" and rep["end_tick"] == 120
    (gap,) = rep["gaps"]
    assert gap["until_end"] and gap["resumed_tick"] == 120 and gap["after_tick"] >= 100
    assert rep["processes"]["monitor"]["incarnations"] == 2


def test_realtime_run_reports_deadline_misses_and_a_kill_is_applied_and_detected(tmp_path):
    """20 Hz, 100 ticks of 0.05 s; tau 1 s and rho 4/s (so that detection fits in the 5 s run)."""
    faults = kill_fault(30, "r1") + "[alliance]\ntau = 1.0\nrho = 4.0\n"
    scn = scenario(tmp_path, name="rt", ticks=100, mode="realtime", tick_seconds=0.05, hz=20.0, faults=faults)
    up = Up(tmp_path, scn)
    assert up.wait(90) == 0, up.text()
    rep, truths = up.report(), up.truths()
    assert rep["mode"] == "realtime" and rep["end_reason"] == "end"
    world = json.loads((up.out / "world.json").read_text())
    assert world["outcome"] == "completed" and world["mode"] == "realtime" and "deadline_misses" in world
    assert rep["world"]["deadline_misses"] == world["deadline_misses"]  # the launcher puts it in the report
    assert "world.deadline_misses" in up.text()  # and in the summary
    kill = next(f for f in rep["faults"] if f["target"] == "r1")
    first, dead = dead_from(truths, "r1")
    # realtime: applied when the monitor sees the world pass `at`; the body dies when the world hears of it
    assert kill["tick"] >= 30 and first is not None and kill["tick"] <= first <= kill["tick"] + 10
    det = next(d for d in rep["detections"] if d["robot"] == "r1")
    assert 0 < det["latency_seconds"] <= 1.0 + 1 / 4.0 + 0.5, det  # half a second of wall slack in realtime
    print(f"\nrealtime: kill at {kill['tick']}, dead from {first}, detected after {det['latency_seconds']:.2f} s, "
          f"{world['deadline_misses']} deadline misses, run {up.seconds:.1f} s")


def test_ctrl_c_mid_run_with_real_services_leaves_nothing_and_writes_the_report(tmp_path):
    scn = scenario(tmp_path, ticks=5000)
    up = Up(tmp_path, scn)
    trace = up.out / "trace.rec"
    wait_until(lambda: trace.exists() and sum(1 for r in read_records(trace) if r["rec"] == "truth") >= 30, 60,
               interval=0.2, what="the run ticking")
    pids = [p.pid for p in up.descendants()]
    assert len(pids) >= 6  # world, monitor, 4 robots
    os.kill(up.p.pid, signal.SIGINT)
    assert up.wait(60) == 130, up.text()
    no_process_left(pids)
    rep = up.report()
    # the world, stopped first, still sends Clock(end) with the ticks it ran; or SIGTERM ends the monitor
    assert rep["launcher"]["interrupted"] and rep["end_reason"] in ("end", "signal") and 30 <= rep["ticks"] < 5000
    assert json.loads((up.out / "world.json").read_text())["outcome"] == "stopped"


STRIDE = """
name = "stride"
ticks = 400
seed = 5
mode = "lockstep"
tick_seconds = 0.1
[world]
targets = 4
[[robots]]
name = "r"
count = 3
[[robots]]
name = "s"
count = 1
controller = "tests.deploy.slow_controller:Slow"
controller_params = {{ seconds = {seconds} }}
"""


@pytest.mark.slow
def test_a_run_time_fault_inside_the_barrier_stride_lands_on_its_tick(tmp_path):
    """With nothing due, the world holds a barrier only every BARRIER_STRIDE ticks. A request
    for a tick inside that stride is applied on it (the monitor lowers its promise), not at
    the stride's next barrier: sent at barrier b for b + 6, the kill lands at b + 6 (b + 10
    before). A slow robot (20 ms a tick) gives the request 120 ms to arrive."""
    import argparse
    import random
    import threading

    import swarm_bus
    from monitor._service import BARRIER_STRIDE
    from swarm_bus import Bus, ClockMessage, Fault, keys

    scn = tmp_path / "stride.toml"
    scn.write_text(STRIDE.format(seconds=0.02))
    up = Up(tmp_path, scn, "--insecure")
    ap = argparse.ArgumentParser()
    ap.add_argument("--swarm-id")
    swarm_bus.add_session_arguments(ap)
    args = ap.parse_args([*up.fault_command(), "--connect-timeout-ms", "20000"])
    barriers: list[int] = []
    sent: list[int] = []
    with swarm_bus.open_session(swarm_bus.options_from_args(args)) as session:
        bus = Bus(session, args.swarm_id, "cli", listen_impairment_control=False,
                  seq_base=random.SystemRandom().getrandbits(40) << 20)
        ready = threading.Event()

        def on_clock(msg, key):
            if msg.phase == "barrier" and msg.tick >= 60 and not sent:
                barriers.append(msg.tick)
                ready.set()

        try:
            bus.subscribe(keys.clock(args.swarm_id), on_clock, expect=ClockMessage)
            assert ready.wait(60), up.text()
            b = barriers[0]
            sent.append(b + 6)
            bus.publish(keys.fault_request(args.swarm_id), Fault(kind="kill", target="r2", at=float(b + 6)))
        finally:
            bus.close()
    assert up.wait(120) == 0, up.text()
    b = barriers[0]
    rep, truths = up.report(), up.truths()
    (kill,) = [f for f in rep["faults"] if f["target"] == "r2"]
    assert (kill["at"], kill["tick"], kill["result"]) == (b + 6, b + 6, "ok"), (b, kill)
    assert dead_from(truths, "r2")[0] == b + 6
    assert 6 < BARRIER_STRIDE  # the tick lies inside the stride the barrier at b promised
