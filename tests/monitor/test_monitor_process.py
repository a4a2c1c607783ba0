"""The monitor process over real zenoh, against in-test stand-ins for the world and the supervisor.

The stand-in world runs the lockstep barrier of docs/architecture.md: Clock(barrier, t),
wait for BarrierAck(t), then Truth(t) with the bodies the ack killed marked dead at t.
"""

import json
import os
import signal
import threading

import pytest

import monitor
from monitor import read_records
from tests.helpers import wait_until
from swarm_bus import (
    Activity, BarrierAck, Bus, ClockMessage, ProcessControl, ProcessReport, SessionOptions, Truth, dump_scenario, keys,
    open_session, parse_scenario,
)

pytestmark = pytest.mark.integration
IDS = ["r0", "r1", "r2"]


class StandIns:
    """World + supervisor on one session of the test process."""

    def __init__(self, session, sid):
        self.sid = sid
        self.world = Bus(session, sid, "world", listen_impairment_control=False)
        self.sup = Bus(session, sid, "supervisor", listen_impairment_control=False)
        # each robot's broadcasts under its own name: the monitor refuses anyone else's
        self.robots = {r: Bus(session, sid, f"robot/{r}", listen_impairment_control=False) for r in IDS}
        self.acks, self.controls, self.impairments, self.status = {}, [], [], []
        self.cond = threading.Condition()
        self.alive = set()
        self.dead = set()
        self.world.subscribe(keys.barrier_ack(sid), self._on_ack, expect=BarrierAck)
        self.world.subscribe(keys.impairment(sid), lambda m, k: self.impairments.append(m))
        self.world.subscribe(keys.monitor_status(sid), lambda m, k: self.status.append(m))
        self.sup.subscribe(keys.supervisor_control(sid), self._on_control, expect=ProcessControl)
        self.world.watch_alive(self._on_alive)
        self.world.declare_alive("world")
        self.sup.declare_alive("supervisor")

    def _on_alive(self, name, alive):
        with self.cond:
            (self.alive.add if alive else self.alive.discard)(name)
            self.cond.notify_all()

    def _on_ack(self, msg, key):
        with self.cond:
            self.acks[msg.tick] = msg
            self.cond.notify_all()

    def _on_control(self, msg, key):
        self.controls.append(msg)
        # answer like the supervisor would, from another thread (never block zenoh's)
        threading.Thread(target=self.sup.publish, args=(keys.supervisor_report(self.sid),
                         ProcessReport(target=msg.target, event="done", request=msg.request))).start()

    def wait(self, pred, timeout=15.0):
        with self.cond:
            return self.cond.wait_for(pred, timeout)

    def tick(self, t):
        self.world.publish(keys.clock(self.sid), ClockMessage(tick=t, time=t * 0.1, phase="barrier"))
        assert self.wait(lambda: t in self.acks), f"no BarrierAck for tick {t}"
        for f in self.acks[t].applied:
            if f["kind"] in ("kill", "stop"):
                self.dead.add(f["target"])
            if f["kind"] == "restart":
                self.dead.discard(f["target"])
        alive = [r not in self.dead for r in IDS]
        self.world.publish(keys.clock(self.sid), ClockMessage(tick=t, time=t * 0.1, phase="tick"))
        self.world.publish(keys.truth(self.sid), Truth(tick=t, time=t * 0.1, robot_ids=IDS,
                           poses=[[10.0 * t, 5.0 * i, 0.0] for i in range(3)], alive=alive,
                           targets=[[0, 0], [9, 9]], observing=[[0], [1], []]))
        for i, r in enumerate(IDS):
            if alive[i]:
                present = [x for x in IDS if x != r and x not in self.dead_seen(t)]
                self.robots[r].publish(keys.activity(self.sid, r), Activity(robot=r, tick=t, time=t * 0.1, task="observe",
                                   robots_present=present, motivation={"observe": 0.1 * t}))

    def dead_seen(self, t):
        # teammates notice a death one tick later (what tau would do, shortened)
        return {r for r in self.dead if any(f["target"] == r and f["tick"] < t for a in self.acks.values() for f in a.applied)}

    def end(self, t):
        self.world.publish(keys.clock(self.sid), ClockMessage(tick=t, time=t * 0.1, phase="end"))

    def close(self):
        self.world.close()
        self.sup.close()
        for b in self.robots.values():
            b.close()


def scenario_file(tmp_path, faults, ticks=10):
    scn = parse_scenario({"name": "mon", "seed": 3, "ticks": ticks, "robots": [{"name": "r", "count": 3}],
                          "world": {"targets": 2}, "monitor": {"plots": False, "fsync_interval": 0.2}, "faults": faults})
    path = tmp_path / "scenario.json"
    dump_scenario(scn, path)
    return path


@pytest.fixture
def standins(port, swarm_id):
    ep = f"tcp/127.0.0.1:{port}"
    with open_session(SessionOptions(listen=[ep])) as session:
        s = StandIns(session, swarm_id)
        s.endpoint = ep
        try:
            yield s
        finally:
            s.close()


def start_monitor(spawn, scn, out, s):
    return spawn("monitor", "--scenario", str(scn), "--swarm-id", s.sid, "--out", str(out),
                 "--connect", s.endpoint, "--listen", "tcp/127.0.0.1:0", name="monitor")


def wait_for_record(out, pred, what, timeout=15.0):
    """Until the monitor's trace (written record by record, readable while it runs) holds a
    record matching `pred`: no fixed sleep that a loaded machine can outlast."""
    trace = out / "trace.rec"
    wait_until(lambda: trace.exists() and any(pred(r) for r in read_records(trace)), timeout, interval=0.05, what=what)


def test_faults_applied_at_their_tick_recorded_and_reported(tmp_path, spawn, standins):
    s = standins
    scn = scenario_file(tmp_path, [
        {"at": 3, "kind": "kill", "target": "r1"},
        {"at": 2, "kind": "loss", "target": "r0", "params": {"probability": 0.5}, "duration": 2},
        {"at": 4, "kind": "degrade", "target": "r2", "params": {"max_speed": 5}},
    ])
    out = tmp_path / "run"
    mon = start_monitor(spawn, scn, out, s)
    assert s.wait(lambda: "monitor" in s.alive), spawn.log(mon)
    for t in range(6):
        s.tick(t)
        if t == 4:  # a run-time request, as `swarm fault` sends it: applied at the next barrier
            assert monitor.fault_main(["pause", "r2", "--swarm-id", s.sid, "--connect", s.endpoint]) == 0
            # the request must reach the monitor before tick 5's barrier: wait for its record
            wait_for_record(out, lambda r: r["rec"] == "fault_request", "the pause request recorded")
    s.end(6)
    assert mon.wait(timeout=30) == 0, spawn.log(mon)

    applied = {t: [(f["kind"], f["target"]) for f in a.applied] for t, a in s.acks.items()}
    assert applied[2] == [("loss", "r0")] and applied[3] == [("kill", "r1")]
    assert applied[4] == [("degrade", "r2"), ("heal", "fault2")] and applied[5] == [("pause", "r2")]
    assert [(c.action, c.target) for c in s.controls] == [("kill", "robot/r1"), ("pause", "robot/r2")]
    assert [(m.op, m.tick) for m in s.impairments] == [("add", 2), ("remove", 4)]

    rep = json.loads((out / "report.json").read_text())
    assert rep["scenario"] == "mon" and rep["seed"] == 3 and rep["mode"] == "lockstep" and rep["ticks"] == 6
    assert rep["robots"] == IDS and rep["targets"] == 2
    # ticks 0-2: {0,1}; ticks 3-5: r1 dead -> {0}
    assert rep["cmommt"]["A"] == pytest.approx(1.5) and rep["cmommt"]["observed_fraction"] == pytest.approx(0.75)
    kill = [f for f in rep["faults"] if f["kind"] == "kill"][0]
    assert kill["tick"] == 3 and kill["target"] == "r1" and kill["wall_time"] > 0
    det = [d for d in rep["detections"] if d["robot"] == "r1"]
    assert det and det[0]["fault_tick"] == 3 and det[0]["detected_tick"] == 4 and det[0]["detected_by"] in ("r0", "r2")
    assert rep["messages"]["received"] > 0 and rep["gaps"] == []

    recs = read_records(out / "trace.rec")
    assert [r["m"]["tick"] for r in recs if r["rec"] == "truth"] == list(range(6))
    fault_recs = [r for r in recs if r["rec"] == "fault"]
    assert [(r["tick"], r["fault"]["kind"]) for r in fault_recs][:2] == [(2, "loss"), (3, "kill")]
    assert s.status and s.status[-1].done and s.status[-1].tick == 5


def test_kill_9_of_the_monitor_and_restart_leave_a_marked_gap(tmp_path, spawn, standins):
    s = standins
    scn = scenario_file(tmp_path, [{"at": 2, "kind": "kill", "target": "r0"}, {"at": 6, "kind": "kill", "target": "r2"}])
    out = tmp_path / "run"
    mon = start_monitor(spawn, scn, out, s)
    assert s.wait(lambda: "monitor" in s.alive), spawn.log(mon)
    for t in range(4):
        s.tick(t)
    wait_for_record(out, lambda r: r["rec"] == "truth" and r["m"]["tick"] == 3, "the truth of tick 3 recorded")
    before = read_records(out / "trace.rec")
    os.killpg(mon.pid, signal.SIGKILL)
    mon.wait(timeout=10)
    assert s.wait(lambda: "monitor" not in s.alive)
    mon2 = start_monitor(spawn, scn, out, s)
    assert s.wait(lambda: "monitor" in s.alive), spawn.log(mon2)
    for t in range(4, 8):
        s.tick(t)
    s.end(8)
    assert mon2.wait(timeout=30) == 0, spawn.log(mon2)

    after = read_records(out / "trace.rec")
    assert after[:len(before)] == before  # nothing written before the kill is lost or changed
    assert [r["m"]["tick"] for r in before if r["rec"] == "truth"] == [0, 1, 2, 3]
    gaps = [r for r in after if r["rec"] == "gap"]
    assert len(gaps) == 1 and gaps[0]["after_tick"] == 3
    rep = json.loads((out / "report.json").read_text())
    assert len(rep["gaps"]) == 1 and rep["gaps"][0]["after_tick"] == 3 and rep["gaps"][0]["resumed_tick"] == 4
    # the kill of r0 (tick 2) was applied once, by the first monitor; the second applied only r2's
    assert [(f["kind"], f["target"], f["tick"]) for f in rep["faults"]] == [("kill", "r0", 2), ("kill", "r2", 6)]
    assert [c.target for c in s.controls] == ["robot/r0", "robot/r2"]
    assert rep["ticks"] == 8 and rep["cmommt"]["per_robot"]["r0"]["ticks_alive"] == 2


def test_sigterm_still_writes_the_report(tmp_path, spawn, standins):
    s = standins
    scn = scenario_file(tmp_path, [])
    out = tmp_path / "run"
    mon = start_monitor(spawn, scn, out, s)
    assert s.wait(lambda: "monitor" in s.alive), spawn.log(mon)
    for t in range(2):
        s.tick(t)
    wait_for_record(out, lambda r: r["rec"] == "truth" and r["m"]["tick"] == 1, "the truth of tick 1 recorded")
    os.kill(mon.pid, signal.SIGTERM)
    assert spawn.wait_or_stacks(mon, 20) == 0, spawn.log(mon)
    rep = json.loads((out / "report.json").read_text())
    assert rep["end_reason"] == "signal" and rep["ticks"] == 2
    assert read_records(out / "trace.rec")[-1]["rec"] == "close"
