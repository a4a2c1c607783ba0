"""The world process killed (-9) mid-run and started again with the same arguments resumes from
its checkpoint; its events reach the bus (and the monitor's trace); realtime deadline misses are
counted and reported. Real processes over Zenoh on loopback, stand-in robots."""

import json
import os
import signal
import subprocess
import threading

import pytest

import swarm_bus
from monitor import read_records
from swarm_bus import ClockMessage, Event, Truth, keys
from tests.world.world_helpers import scenario_file
from tests.helpers import wait_until

pytestmark = pytest.mark.integration


class Recorder:
    """The test's session (the hub): truth in arrival order, clock ends, world events."""

    def __init__(self, port, swarm_id):
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self._cm = swarm_bus.open_bus(swarm_bus.SessionOptions(listen=[self.endpoint]), swarm_id, "cli")
        self.bus = self._cm.__enter__()
        self.lock = threading.Lock()
        self.truth: list[Truth] = []
        self.ends: list[int] = []
        self.events: list[Event] = []
        self.bus.subscribe(keys.truth(swarm_id), lambda m, k: self._add(self.truth, m), expect=Truth)
        self.bus.subscribe(keys.all_clocks(swarm_id), self._on_clock, expect=ClockMessage)
        self.bus.subscribe(keys.event(swarm_id, "world"), lambda m, k: self._add(self.events, m), expect=Event)

    def _add(self, where, m):
        with self.lock:
            where.append(m)

    def _on_clock(self, m, k):
        if m.phase == "end":
            self._add(self.ends, m.tick)

    def reset(self):
        with self.lock:
            self.truth.clear()
            self.ends.clear()
            self.events.clear()

    def named(self, name):
        with self.lock:
            return [e for e in self.events if e.name == name]

    def ticks(self):
        with self.lock:
            return [t.tick for t in self.truth]

    def close(self):
        self._cm.__exit__(None, None, None)


@pytest.fixture
def rec(port, swarm_id):
    r = Recorder(port, swarm_id)
    yield r
    r.close()


def world_args(scen, swarm_id, rec, out):
    return ["--scenario", str(scen), "--swarm-id", swarm_id, "--connect", rec.endpoint, "--out", str(out),
            "--monitor-timeout", "0"]  # no monitor (one test starts one first)


def robots(spawn, swarm_id, rec, ids, delay=None):
    return [spawn("tests.world.standin_robot", "--id", r, "--swarm-id", swarm_id, "--connect", rec.endpoint,
                  *(["--delay", str(delay[1])] if delay and delay[0] == r else []), name=f"robot-{r}") for r in ids]


def finish(spawn, world, out, timeout=60):
    try:
        rc = world.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError("world did not finish:\n" + spawn.log(world)[-3000:])
    assert rc == 0, spawn.log(world)[-3000:]
    return json.loads((out / "world.json").read_text())


def stop_all(spawn):
    for p in spawn.procs:
        if p.poll() is None:
            p.terminate()
    for p in spawn.procs:
        p.wait(timeout=15)


TICKS = 300


@pytest.mark.slow
def test_a_world_killed_mid_run_resumes_where_it_stopped_and_ends_at_ticks(spawn, rec, swarm_id, tmp_path):
    scen = scenario_file(tmp_path, ticks=TICKS)
    ids = ["r0", "r1", "r2"]
    # the uninterrupted run: the stand-ins steer by their sensors only, so it is the reference trajectory
    ref_out = tmp_path / "ref"
    world = spawn("world_service", *world_args(scen, swarm_id, rec, ref_out), name="world-ref")
    robots(spawn, swarm_id, rec, ids)
    ref_summary = finish(spawn, world, ref_out)
    assert ref_summary["outcome"] == "completed" and ref_summary["checkpoint"]["written"] == TICKS + 1  # every tick and the end
    wait_until(lambda: len(rec.truth) >= TICKS, 5, what="the reference truth")
    reference = {t.tick: t.poses for t in rec.truth}
    stop_all(spawn)
    rec.reset()

    out = tmp_path / "run"
    args = world_args(scen, swarm_id, rec, out)
    world = spawn("world_service", *args, name="world-1")
    robots(spawn, swarm_id, rec, ids)
    wait_until(lambda: len(rec.truth) >= 40, 30, what="40 ticks before the kill")
    os.killpg(world.pid, signal.SIGKILL)
    world.wait(timeout=10)
    before = rec.ticks()
    assert not rec.ends, "the run ended before the kill: make it longer"
    assert max(before) < TICKS - 1
    assert (out / "world.ckpt.0").exists() and not (out / "world.json").exists()

    world = spawn("world_service", *args, name="world-2")  # exactly what the supervisor's restart_after does
    summary = finish(spawn, world, out)
    wait_until(lambda: rec.ends and rec.named("run_ended"), 5, what="the end")
    after = rec.ticks()[len(before):]
    resumed = summary["resumed_from"]
    assert len(resumed) == 1
    c = resumed[0]
    assert max(before) <= c <= max(before) + 1  # the checkpoint of the last tick begun
    assert after[0] == c, f"the restarted world began at tick {after[0]}, not at its checkpoint {c}"
    assert sorted(set(after)) == list(range(c, TICKS))  # no restart from 0, nothing skipped
    assert rec.ends == [TICKS]
    assert summary["outcome"] == "completed" and summary["ticks_run"] == TICKS
    # deterministic continuation: every tick's poses as in the uninterrupted run
    got = {t.tick: t.poses for t in rec.truth}
    assert got == reference
    ev = rec.named("run_resumed")
    assert [e.fields["from_tick"] for e in ev] == [c] and ev[0].tick == c and f"tick {c}" in ev[0].text
    assert len(rec.named("run_started")) == 1
    assert rec.named("run_ended")[0].fields["resumed_from"] == [c]

    # started once more on the completed run: nothing is run again
    rec.reset()
    world = spawn("world_service", *args, name="world-3")
    assert world.wait(timeout=30) == 0, spawn.log(world)[-2000:]
    assert rec.ticks() == [] and json.loads((out / "world.json").read_text())["ticks_run"] == TICKS


def test_realtime_deadline_misses_are_counted_and_reported(spawn, rec, swarm_id, tmp_path):
    scen = scenario_file(tmp_path, ticks=40, mode="realtime", **{"world.realtime_hz": 20.0})
    out = tmp_path / "run"
    world = spawn("world_service", *world_args(scen, swarm_id, rec, out), name="world")
    robots(spawn, swarm_id, rec, ["r0", "r1", "r2"], delay=("r2", 0.12))  # slower than the 50 ms tick
    summary = finish(spawn, world, out)
    assert summary["outcome"] == "completed" and summary["ticks_run"] == 40
    per_robot = summary["deadline_misses_per_robot"]
    assert per_robot["r2"] >= 30, summary
    assert per_robot["r2"] > 3 * max(per_robot.get("r0", 0), per_robot.get("r1", 0), 1)
    assert summary["deadline_misses"] == sum(per_robot.values())
    wait_until(lambda: rec.named("run_ended"), 5, what="the run_ended event")
    end = rec.named("run_ended")[0]
    assert end.fields["deadline_misses_per_robot"] == per_robot
    assert end.fields["deadline_misses"] == summary["deadline_misses"]
    reports = [e for e in rec.named("deadline_missed") if e.fields["robot"] == "r2"]
    # at most one per second (a 2 s run: the first at once, then one a second), counts adding up
    assert 1 <= len(reports) <= summary["wall_seconds"] + 1, reports
    assert reports[0].fields["misses"] == 1
    assert sum(r.fields["misses"] for r in reports) <= per_robot["r2"]
    assert reports[-1].fields["total"] == sum(r.fields["misses"] for r in reports)
    assert summary["checkpoint"]["written"] == 41  # every tick and the end


def test_the_monitor_records_the_world_events_in_its_trace(spawn, rec, swarm_id, tmp_path):
    out = tmp_path / "run"
    scen = scenario_file(tmp_path, ticks=20, **{"monitor.plots": False,
                                               "faults": [{"at": 5, "kind": "degrade", "target": "r1",
                                                           "params": {"max_speed": 5.0}}]})
    mon = spawn("monitor", "--scenario", str(scen), "--swarm-id", swarm_id, "--out", str(out), "--connect",
                rec.endpoint, name="monitor")
    # as `swarm up` does: the monitor is up before the world starts (the first event is not lost)
    up = threading.Event()
    rec.bus.watch_alive(lambda name, alive: up.set() if name == "monitor" and alive else None)
    assert up.wait(30), spawn.log(mon)[-2000:]
    world = spawn("world_service", *world_args(scen, swarm_id, rec, out), name="world")
    robots(spawn, swarm_id, rec, ["r0", "r1", "r2"])
    summary = finish(spawn, world, out)
    assert summary["outcome"] == "completed" and summary["faults_applied"] == 1, summary
    assert mon.wait(timeout=60) == 0, spawn.log(mon)[-3000:]
    events = [r["m"] for r in read_records(out / "trace.rec") if r.get("rec") == "event" and r["m"].get("source") == "world"]
    names = [e["name"] for e in events]
    assert names[0] == "run_started" and names[-1] == "run_ended", (names, [e.name for e in rec.events])
    degraded = [e for e in events if e["name"] == "degraded"]
    assert len(degraded) == 1 and degraded[0]["tick"] == 5 and degraded[0]["fields"]["robot"] == "r1"
    assert degraded[0]["fields"]["body"]["max_speed"] == 5.0


def test_a_realtime_world_killed_mid_run_resumes_at_its_rate(spawn, rec, swarm_id, tmp_path):
    scen = scenario_file(tmp_path, ticks=60, mode="realtime", **{"world.realtime_hz": 20.0})
    out = tmp_path / "run"
    args = world_args(scen, swarm_id, rec, out)
    world = spawn("world_service", *args, name="world-1")
    robots(spawn, swarm_id, rec, ["r0", "r1", "r2"])
    wait_until(lambda: len(rec.truth) >= 15, 30, what="15 ticks before the kill")
    os.killpg(world.pid, signal.SIGKILL)
    world.wait(timeout=10)
    before = rec.ticks()
    assert not rec.ends and max(before) < 59
    world = spawn("world_service", *args, name="world-2")
    summary = finish(spawn, world, out)
    wait_until(lambda: rec.ends, 5, what="the end")
    (c,) = summary["resumed_from"]
    after = rec.ticks()[len(before):]
    assert max(before) <= c <= max(before) + 1 and after[0] == c
    assert sorted(set(after)) == list(range(c, 60)) and rec.ends == [60]
    assert summary["outcome"] == "completed" and summary["ticks_run"] == 60
    # the ticks after the restart keep the 20 Hz rate (not a burst to catch up the outage)
    assert summary["wall_seconds"] >= 60 / 20.0 - 0.3, summary
