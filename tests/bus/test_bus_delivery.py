"""The Bus in one process (real Zenoh sessions, no child processes): delayed delivery in
both modes, run-time impairment control, counters, wait_seen, liveliness and AliveSet;
plus the clocks."""

from __future__ import annotations

import threading
import time

import pytest

import swarm_bus
from swarm_bus import Activity, AliveSet, Bus, ImpairmentControl, ImpairmentEngine, ManualClock, SimClock, WallClock, keys
from tests.helpers import free_port, wait_until


@pytest.fixture
def session():
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="peer", listen=["tcp/127.0.0.1:0"])) as s:
        yield s


def _activity(tick: int) -> Activity:
    return Activity(robot="r2", tick=tick, time=tick * 0.1)


def test_lockstep_delay_counts_ticks_from_the_message_tick(session, swarm_id):
    engine = ImpairmentEngine("robot/r1", seed=1, lockstep=True, rules=[{"id": "lat", "latency": 2}])
    got = []
    with Bus(session, swarm_id, "robot/r1", impairment=engine, lockstep=True) as rx, \
            Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as tx:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: got.append(m.tick), expect=Activity)
        rx.set_tick(5)
        tx.publish(keys.activity(swarm_id, "r2"), _activity(5))
        wait_until(lambda: rx.received["activity"] == 1, 5, what="arrival")
        assert got == [] and rx.stats()["delayed_by_impairment"] == 1
        rx.set_tick(6)
        assert got == []
        rx.set_tick(7)
        assert got == [5]
        # A message that arrives after its due tick is handed over at once.
        rx.set_tick(20)
        tx.publish(keys.activity(swarm_id, "r2"), _activity(10))
        wait_until(lambda: got == [5, 10], 5, what="late delivery")


def test_realtime_delay_uses_the_timer_thread(session, swarm_id):
    engine = ImpairmentEngine("robot/r1", seed=1, rules=[{"id": "lat", "latency": 0.3}])
    arrivals = []
    with Bus(session, swarm_id, "robot/r1", impairment=engine) as rx, \
            Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as tx:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: arrivals.append(time.monotonic()), expect=Activity)
        t0 = time.monotonic()
        tx.publish(keys.activity(swarm_id, "r2"), _activity(1))
        wait_until(lambda: arrivals, 5, what="delayed delivery")
        assert arrivals[0] - t0 >= 0.29


def test_impairment_control_at_run_time_and_exemptions(session, swarm_id):
    got = []
    with Bus(session, swarm_id, "robot/r1") as rx, \
            Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as robot, \
            Bus(session, swarm_id, "monitor", listen_impairment_control=False) as monitor:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: got.append((m.src, m.seq)), expect=Activity)
        key = keys.activity(swarm_id, "r2")
        robot.publish(key, _activity(1))
        wait_until(lambda: len(got) == 1, 5, what="first message")
        monitor.publish(keys.impairment(swarm_id), ImpairmentControl(op="set", rules=[{"id": "cut", "block": True}]))
        wait_until(lambda: rx.impairment.active, 5, what="rule applied")
        for t in range(2, 6):
            robot.publish(key, _activity(t))
        monitor.publish(keys.activity(swarm_id, "fake"), _activity(9))  # the monitor is never impaired
        wait_until(lambda: rx.dropped["activity"] == 4 and len(got) == 2, 5, what="drops")
        assert got[-1] == ("monitor", 1)
        monitor.publish(keys.impairment(swarm_id), ImpairmentControl(op="clear"))
        wait_until(lambda: not rx.impairment.active, 5, what="rule cleared")
        robot.publish(key, _activity(6))
        wait_until(lambda: ("robot/r2", 6) in got, 5, what="delivery after heal")
        # A rejected control (loss 7 is no probability: the codec refuses it) is counted, not raised.
        monitor.publish(keys.impairment(swarm_id), ImpairmentControl(op="add", rules=[{"id": "x", "loss": 7}]))
        wait_until(lambda: rx.invalid["impairment"] == 1, 5, what="rejected rule counted")
        s = rx.stats()
        assert s["dropped_by_impairment"] == 4 and rx.received["activity"] == 7 and rx.received["impairment"] == 2 and s["impairment"]["dropped_by_rule"] == {"cut": 4}


def test_duplicates_are_counted(session, swarm_id):
    engine = ImpairmentEngine("robot/r1", seed=1, rules=[{"id": "dup", "duplicate": 1.0}])
    got = []
    with Bus(session, swarm_id, "robot/r1", impairment=engine) as rx, \
            Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as tx:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: got.append(m.seq), expect=Activity)
        for t in range(3):
            tx.publish(keys.activity(swarm_id, "r2"), _activity(t))
        wait_until(lambda: len(got) == 6, 5, what="duplicates")
        assert sorted(got) == [1, 1, 2, 2, 3, 3] and rx.duplicated["activity"] == 3


def test_wait_seen_counts_dropped_messages_as_arrived(session, swarm_id):
    engine = ImpairmentEngine("robot/r1", rules=[{"id": "cut", "block": True}])
    with Bus(session, swarm_id, "robot/r1", impairment=engine) as rx, \
            Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as tx:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: None, expect=Activity)
        assert rx.wait_seen("activity", {"robot/r2": 1}, timeout=0.05) is False
        threading.Timer(0.1, lambda: [tx.publish(keys.activity(swarm_id, "r2"), _activity(t)) for t in range(2)]).start()
        assert rx.wait_seen("activity", {"robot/r2": 2, "robot/r1": 99}, timeout=5)  # its own name is ignored
        assert rx.seen("activity") == {"robot/r2": 2} and rx.dropped["activity"] == 2


def test_liveliness_with_history_and_alive_set(swarm_id):
    port = free_port()
    a_opts = swarm_bus.SessionOptions(mode="peer", listen=[f"tcp/127.0.0.1:{port}"])
    b_opts = swarm_bus.SessionOptions(mode="peer", connect=[f"tcp/127.0.0.1:{port}"])
    changes = []
    with swarm_bus.open_session(a_opts) as sa, swarm_bus.open_session(b_opts) as sb:
        watcher = Bus(sa, swarm_id, "monitor")
        r1 = Bus(sb, swarm_id, "robot/r1")
        r1.declare_alive("robot", "r1")
        world = Bus(sb, swarm_id, "world")
        world.declare_alive("world")
        time.sleep(0.2)
        alive = watcher.alive_set(on_change=lambda n, a: changes.append((n, a)))  # after the tokens: history
        robots = watcher.alive_set(role="robot")
        wait_until(lambda: alive.names() == {"robot/r1", "world"}, 5, what="tokens from history")
        wait_until(lambda: robots.robots() == {"r1"}, 5, what="robots only")
        assert "world" not in robots and alive.names("robot") == {"robot/r1"}
        r1.close()
        assert alive.wait_for("robot/r1", alive=False, timeout=5)
        assert robots.wait_for("robot/r1", alive=False, timeout=5) and "world" in alive
        world.close()
        watcher.close()
    assert ("robot/r1", True) in changes and ("robot/r1", False) in changes


def test_alive_set_semantics():
    s = AliveSet()
    s("robot/r1", True)
    s("robot/r1", True)  # a repeat is not a change
    s("world", True)
    assert s.changes == 2 and len(s) == 2 and s.robots() == {"r1"}
    s("robot/r1", False)
    assert "robot/r1" not in s and s.last_change["robot/r1"][0] is False
    assert s.wait_for("robot/r1", alive=False, timeout=0) and not s.wait_for("robot/r9", timeout=0.01)
    threading.Timer(0.05, lambda: s("robot/r5", True)).start()
    assert s.wait_count("robot", 1, timeout=5)


def test_manual_clock():
    c = ManualClock(1.0)
    assert c.now() == 1.0 and c.advance(0.5) == 1.5
    c.set(3.0)
    assert c.now() == 3.0
    with pytest.raises(ValueError):
        c.advance(-1)
    with pytest.raises(ValueError):
        c.set(2.0)
    assert isinstance(c, swarm_bus.Clock)


def test_sim_clock_is_monotone():
    c = SimClock(0.1)
    assert c.now() == 0.0 and c.on_tick(5) and c.now() == pytest.approx(0.5)
    assert not c.on_tick(3) and c.tick == 5  # a late, reordered tick is ignored
    assert not c.on_tick(5)
    with pytest.raises(ValueError):
        SimClock(0)
    assert isinstance(c, swarm_bus.Clock)


def test_wall_clock_starts_near_zero_and_never_goes_back():
    c = WallClock()
    readings = [c.now() for _ in range(1000)]
    assert 0 <= readings[0] < 1.0 and readings == sorted(readings)
    assert isinstance(c, swarm_bus.Clock)


def test_lockstep_publish_of_a_tick_advances_the_bus(session, swarm_id):
    """The world never calls set_tick: publishing Clock/Sensors for tick t releases what was due by t."""
    engine = ImpairmentEngine("world", seed=1, lockstep=True, rules=[{"id": "lat", "latency": 1, "key": "robot/*/command"}])
    got = []
    with Bus(session, swarm_id, "world", impairment=engine, lockstep=True) as world, \
            Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as robot:
        world.subscribe(keys.all_commands(swarm_id), lambda m, k: got.append(m.tick), expect=swarm_bus.Command)
        robot.publish(keys.command(swarm_id, "r2"), swarm_bus.Command(robot="r2", tick=3))
        wait_until(lambda: world.received["command"] == 1, 5, what="arrival")
        world.publish(keys.clock(swarm_id), swarm_bus.ClockMessage(tick=3, time=0.3))
        assert got == []
        world.publish(keys.clock(swarm_id), swarm_bus.ClockMessage(tick=4, time=0.4))
        assert got == [3]


def test_polled_and_handed_off_subscriptions_run_the_pipeline_on_the_callers_thread(session, swarm_id):
    """subscribe_polled: nothing is handled until poll(), which then runs decode, checks, seqs
    seen and handler on the calling thread; wait_seen with the poll sees them. subscribe_handoff:
    Zenoh only calls the given put; receive() does the rest. Refusals count as for subscribe."""
    import queue

    got, threads = [], set()
    raw: queue.SimpleQueue = queue.SimpleQueue()
    with Bus(session, swarm_id, "robot/r1") as rx, Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as tx:
        handler = lambda m, k: (got.append(m.tick), threads.add(threading.get_ident()))  # noqa: E731
        poll = rx.subscribe_polled(keys.all_activity(swarm_id), handler, expect=Activity,
                                   check=lambda m, k: "odd tick" if m.tick % 2 else None)
        receive = rx.subscribe_handoff(keys.sensors(swarm_id, "r1"), raw.put, handler)
        for t in range(4):
            tx.publish(keys.activity(swarm_id, "r2"), _activity(t))
        time.sleep(0.2)  # time to arrive (and be queued)
        assert got == [] and rx.received["activity"] == 0  # queued in Zenoh, not handled
        assert rx.wait_seen("activity", {"robot/r2": 3}, timeout=5, poll=poll)
        assert got == [0, 2] and rx.refused["activity:odd tick"] == 2 and rx.seen("activity") == {"robot/r2": 3}
        assert poll() == 0 and rx.wait_seen("activity", {"robot/r2": 9}, timeout=0.05, poll=poll) is False
        tx.publish(keys.sensors(swarm_id, "r1"), swarm_bus.Sensors(robot="r1", tick=7, time=0.7, pose=[0.0, 0.0, 0.0],
                                                                sensing_range=1.0))
        sample = raw.get(timeout=5)
        assert got == [0, 2]
        receive(sample)
        assert got == [0, 2, 7] and threads == {threading.get_ident()}
