"""What the monitor does for a world that resumes from its checkpoint: a repeated barrier is
answered again with the same faults (applied once), a repeated truth is scored once, and the
events the world sent just before its end clock are not lost to out-of-order delivery."""

import json
import threading
import time

import pytest

from monitor import BoxScorer, read_records
from monitor._service import MonitorService
from swarm_bus import BoxTruth, ClockMessage, Event, Truth, keys, parse_scenario
from tests.monitor.test_monitor_process import scenario_file, standins, start_monitor  # noqa: F401 (fixture)


def test_box_scorer_ignores_a_repeated_tick():
    b = BoxScorer(goal=10, misalignment_limit=3)
    rows = [(0, 0, 0), (1, 4, 0), (1, 4, 0), (2, 9, 4), (2, 9, 4)]  # ticks 1 and 2 twice, both over the limit
    for tick, left, right in rows:
        box = BoxTruth(left=left, right=right, progress=(left + right) / 2, misalignment=abs(left - right),
                       pushes={"r": {"left": tick}})
        b.update(Truth(tick=tick, time=0, box=box))
    r = b.result()
    assert r["ticks"] == 3 and r["duplicate_ticks"] == 2
    assert r["ticks_over_misalignment_limit"] == 2
    assert b.series()["tick"] == [0, 1, 2]
    assert r["progress"] == 6.5 and r["pushes_per_robot"]["r"]["left"] == 2


def test_events_just_after_the_end_clock_are_still_recorded(tmp_path):
    scn = parse_scenario({"name": "drain", "seed": 1, "ticks": 3, "robots": [{"name": "r", "count": 2}],
                          "monitor": {"plots": False}})
    svc = MonitorService(scn, "s1", tmp_path)
    end = ClockMessage(tick=3, time=0.3, phase="end")
    ended = Event(source="world", name="run_ended", text="completed", tick=3, fields={"outcome": "completed"}, src="world")
    svc.queue.put(("clock", end, "clock", time.time()))
    # the event arrives after the clock, as seen over zenoh (different keys, no order between them)
    late = threading.Timer(0.12, lambda: svc.queue.put(("event", ended, keys.event("s1", "world"), time.time())))
    late.start()
    try:
        assert svc.run(threading.Event()) == "end"
    finally:
        late.cancel()
    assert svc.observer.events.get("run_ended") == 1
    svc.writer.sync()
    assert any(r["rec"] == "event" and r["m"]["name"] == "run_ended" for r in read_records(tmp_path / "trace.rec"))
    svc.writer.close()


@pytest.mark.integration
def test_a_repeated_barrier_gets_the_same_answer_and_nothing_is_applied_twice(tmp_path, spawn, standins):
    s = standins
    scn = scenario_file(tmp_path, [{"at": 2, "kind": "kill", "target": "r1"},
                                   {"at": 2, "kind": "degrade", "target": "r2", "params": {"max_speed": 5}}])
    out = tmp_path / "run"
    mon = start_monitor(spawn, scn, out, s)
    assert s.wait(lambda: "monitor" in s.alive), spawn.log(mon)
    for t in range(3):
        s.tick(t)
    first = s.acks.pop(2).applied
    assert [(f["kind"], f["target"]) for f in first] == [("kill", "r1"), ("degrade", "r2")]
    # a world resumed from its checkpoint of tick 2: barrier 2 again (and its truth, as a world
    # killed after publishing it would send it again)
    s.tick(2)
    assert s.acks[2].applied == first
    for t in range(3, 5):
        s.tick(t)
    s.end(5)
    assert mon.wait(timeout=30) == 0, spawn.log(mon)
    assert [(c.action, c.target) for c in s.controls] == [("kill", "robot/r1")]  # the kill happened once
    rep = json.loads((out / "report.json").read_text())
    assert [(f["kind"], f["tick"]) for f in rep["faults"]] == [("kill", 2), ("degrade", 2)]
    assert rep["barriers_repeated"] == 1 and rep["barriers_answered"] == 5
    assert rep["ticks"] == 5 and rep["cmommt"]["duplicate_ticks"] == 1
    barriers = [(r["tick"], r.get("repeat", False)) for r in read_records(out / "trace.rec") if r["rec"] == "barrier"]
    assert barriers == [(0, False), (1, False), (2, False), (2, True), (3, False), (4, False)]
