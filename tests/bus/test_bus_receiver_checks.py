"""Receiver checks of the bus layer: tick windows and incarnation steps (pure), the payload cap,
the bounded log throttle, refusals before wait_seen sees a message, and the forgery watch."""

from __future__ import annotations

import logging

import msgpack
import pytest

import swarm_bus
import swarm_bus.counters
from swarm_bus import Activity, ActivityGuard, Sensors, TickWindow, encode, keys
from swarm_bus._guards import INCARNATION_JUMP, TICK_AHEAD
from tests.helpers import wait_until


def test_tick_window_refuses_far_ahead_and_believes_a_jump_only_when_it_continues():
    w = TickWindow(5)
    assert w.check(10) is None and w.ref == 10  # the first tick heard is the reference
    assert w.check(15) is None and w.check(3) is None and w.ref == 15  # ahead within 5; behind is a repeat
    assert w.check(10_000) == TICK_AHEAD and w.ref == 15  # a glitch: refused, the reference stays
    assert w.check(16) is None  # the real stream goes on; the glitch is forgotten
    assert w.check(10_001) == TICK_AHEAD
    assert w.check(17) is None and w.check(10_002) == TICK_AHEAD  # never confirmed by a real message in between
    # a real jump (a process that was away): refused once, believed when the next one continues it
    assert w.check(500) == TICK_AHEAD and w.check(501) is None and w.ref == 501
    assert w.check(900) == TICK_AHEAD and w.check(900) == TICK_AHEAD  # the same tick again: no continuation
    # the world's clock repeats one tick while a barrier holds: there, the repeat confirms the jump
    c = TickWindow(5, repeat_confirms=True)
    assert c.check(10) is None and c.check(900) == TICK_AHEAD and c.check(900) is None and c.ref == 900
    w.follow(c.ref)
    assert w.ref == 900 and w.check(903) is None  # sensors follow the clock's confirmed reference
    w.forget()
    assert w.ref is None and w.check(5) is None and w.ref == 5  # stopped: the next tick is the reference


def _act(rid="r1", inc=0, n=1, tick=0):
    return Activity(robot=rid, tick=tick, time=0.0, incarnation=inc, src=f"robot/{rid}", seq=(inc << 32) + n)


KEY = "swarm/s/robot/r1/activity"


def test_activity_guard_checks_robot_src_key_seq_and_incarnation_steps():
    now = [10]
    g = ActivityGuard(["r0", "r1"], lambda: now[0], ahead=5)
    assert g(_act(), KEY) is None
    assert g(_act("r9"), "swarm/s/robot/r9/activity") == "robot not in the scenario"
    assert g(Activity(robot="r1", tick=0, time=0.0, src="robot/r0", seq=1), KEY) == "src or key is not the robot's own"
    assert g(_act(), "swarm/s/robot/r0/activity") == "src or key is not the robot's own"
    assert g(Activity(robot="r1", tick=0, time=0.0, incarnation=3, src="robot/r1", seq=5), KEY) == \
        "seq does not belong to the incarnation"
    assert g(_act(tick=16), KEY) == TICK_AHEAD and g(_act(tick=15), KEY) is None
    assert g(_act(inc=2), KEY) is None and g.incarnation["r1"] == 2  # restarts: small steps
    assert g(_act(inc=10**6), KEY) == INCARNATION_JUMP  # one huge incarnation silences nobody
    assert g(_act(inc=2, n=9), KEY) is None and g.incarnation["r1"] == 2
    # a real jump (restarts this receiver missed) is believed at its second broadcast
    assert g(_act(inc=7, n=1), KEY) == INCARNATION_JUMP and g(_act(inc=7, n=2), KEY) is None and g.incarnation["r1"] == 7


@pytest.fixture
def session():
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="peer", listen=["tcp/127.0.0.1:0"])) as s:
        yield s


@pytest.mark.integration
def test_oversize_payloads_and_invented_kinds_are_counted_in_bounded_buckets(session, swarm_id, caplog):
    key = keys.sensors(swarm_id, "r1")
    got = []
    with swarm_bus.Bus(session, swarm_id, "robot/r1", listen_impairment_control=False) as bus:
        bus.subscribe(key, lambda m, k: got.append(m), expect=Sensors)
        with caplog.at_level(logging.WARNING, logger="swarm_bus"):
            session.put(key, b"\x00" * (swarm_bus.MAX_PAYLOAD + 1))
            for i in range(300):  # a sender inventing kinds cannot grow the counters or the log
                session.put(key, msgpack.packb({"v": 1, "k": f"kind{i}", "src": "x", "seq": 1}))
            wait_until(lambda: sum(bus.invalid.values()) == 300, 10, what="all counted")
            wait_until(lambda: bus.stats().get("oversize") == 1, 10, what="the oversize payload counted")
        # an oversize payload has its own counter, not malformed's (bus_stats: report.json's messages)
        assert dict(bus.invalid) == {"other": 300} and not got
        assert swarm_bus.counters.counters(bus.stats())["oversize"] == 1
        assert len([r for r in caplog.records if "dropped" in r.getMessage()]) == 2


@pytest.mark.integration
def test_a_refused_message_never_reaches_the_handler_or_wait_seen(session, swarm_id):
    key = keys.activity(swarm_id, "r1")
    got = []
    with swarm_bus.Bus(session, swarm_id, "robot/r0", listen_impairment_control=False) as rx, \
            swarm_bus.Bus(session, swarm_id, "robot/r1", listen_impairment_control=False, seq_base=0) as tx:
        guard = ActivityGuard(["r0", "r1"])
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: got.append(m.seq), expect=Activity, check=guard)
        session.put(key, encode(Activity(robot="r1", tick=0, time=0.0, incarnation=10**6), src="robot/r1", seq=(10**6 << 32) + 1))
        tx.publish(key, Activity(robot="r1", tick=0, time=0.0))
        wait_until(lambda: got, 5, what="the real broadcast")
        assert got == [1] and rx.refused == {"activity:incarnation jump": 1}
        assert rx.seen("activity") == {"robot/r1": 1}  # the huge seq was never noted: nobody waits for it
        assert rx.stats()["refused"] == {"activity:incarnation jump": 1}


@pytest.mark.integration
def test_the_forgery_watch_sees_messages_under_our_name_that_we_never_sent(session, swarm_id):
    key = keys.clock(swarm_id)
    with swarm_bus.Bus(session, swarm_id, "world", listen_impairment_control=False) as world:
        world.watch_forgeries(key, (key,))
        for t in range(3):
            world.publish(key, swarm_bus.ClockMessage(tick=t, time=0.0))
        session.put(key, encode(swarm_bus.ClockMessage(tick=3, time=0.0, phase="end"), src="world", seq=99))  # never sent
        session.put(key, encode(swarm_bus.ClockMessage(tick=1, time=0.0), src="world", seq=2))  # a replay of seq 2
        session.put(key, encode(swarm_bus.ClockMessage(tick=1, time=0.0), src="robot/r1", seq=2))  # not our name: not ours to judge
        wait_until(lambda: world.forged.get("clock") == 2, 5, what="two forgeries seen")
        assert world.stats()["forged"] == {"clock": 2}
        rep = world.refusal_report(now=0.0)
        assert rep["forged_total"] == 2 and world.refusal_report(now=0.5) is None


def test_activity_guard_believes_the_receiver_is_behind_when_two_teammates_are_ahead():
    """Back from a pause, a robot's backlog of broadcasts can come before the world's clocks:
    two teammates beyond the window at about one tick mean this receiver is behind. One
    teammate alone beyond it (a glitch, or an outsider under one name) is still refused."""
    now = [60]
    g = ActivityGuard(["r0", "r1", "r2"], lambda: now[0], ahead=5)
    assert g(_act("r1", tick=70), KEY) == TICK_AHEAD  # the first of the backlog: nothing to compare with
    assert g(_act("r0", tick=70), "swarm/s/robot/r0/activity") is None  # a second robot there too
    assert g(_act("r1", n=2, tick=75), KEY) is None
    assert g(_act("r1", n=3, tick=10_000), KEY) == TICK_AHEAD  # far beyond every other robot's tick
    assert g(_act("r1", n=4, tick=10_001), KEY) == TICK_AHEAD  # one name alone never confirms itself


def _clock(tick, phase="tick"):
    return swarm_bus.ClockMessage(tick=tick, time=tick * 0.1, phase=phase, src="world")


def _sensors(tick, rid="r1"):
    return Sensors(robot=rid, tick=tick, time=tick * 0.1, pose=[0.0, 0.0, 0.0], sensing_range=1000.0, src="world")


def _robot_checks():
    from robot_agent._process import ReceiverChecks

    checks = ReceiverChecks("r1", ["r0", "r1"], swarm_bus.tick_window("lockstep"))
    for t in range(20):  # r1 answers ticks 0-19; the barrier of tick 20 SIGSTOPs it
        assert checks.clock(_clock(t), "c") is None and checks.sensors(_sensors(t), "s") is None
    assert checks.clock(_clock(20, "barrier"), "c") is None
    return checks


def test_a_robot_back_from_a_stop_past_its_lease_takes_the_resume_ticks_sensors():
    """The order a robot paused from tick 20 to 520 past its lease saw when the past-the-lease
    replay test failed (a deadline miss at tick 520): its main thread woke first and forgot
    its reference (Shell.note_frozen), then its old session handed over the clocks it still
    had queued (ticks 21-236), then the new session brought the resume tick's sensors.
    Followed, the backlog's clocks refused those sensors and every resend of them."""
    checks = _robot_checks()
    checks.forget()
    for t in range(21, 237):
        assert checks.clock(_clock(t), "c") is None
    assert checks.sensors(_sensors(520), "s") is None and checks.reference() == 520
    # the world's stream goes on: its next clock, a teammate's broadcast of the resume tick
    assert checks.clock(_clock(521), "c") is None and checks.sensors(_sensors(521), "s") is None
    assert checks.activity(_act("r0", tick=520), "swarm/s/robot/r0/activity") is None
    # the window still holds: a far-future tick is refused, and a late clock of the backlog moves nothing
    assert checks.sensors(_sensors(10_000), "s") == TICK_AHEAD
    assert checks.clock(_clock(237), "c") is None and checks.reference() == 521


def test_a_robot_back_within_its_session_still_follows_the_clocks_backlog():
    """Not stopped long enough to forget (or its backlog complete): the sensors window follows
    the world's clocks up to the resume barrier, as before, so the resume tick is in it."""
    checks = _robot_checks()
    for t in range(21, 170):
        assert checks.clock(_clock(t), "c") is None
    assert checks.clock(_clock(170, "barrier"), "c") is None
    assert checks.reference() == 170 and checks.sensors(_sensors(170), "s") is None
    stopped = _robot_checks()
    stopped.forget()
    for t in range(21, 520):
        assert stopped.clock(_clock(t), "c") is None
    assert stopped.clock(_clock(520, "barrier"), "c") is None and stopped.sensors(_sensors(520), "s") is None


def _lockstep_robot_checks(clock_window):
    from robot_agent._process import ReceiverChecks

    return ReceiverChecks("r1", ["r0", "r1"], swarm_bus.tick_window("lockstep"), clock_window=clock_window)


def test_a_lockstep_robot_back_from_a_pause_takes_its_backlog_of_clocks_a_stride_apart():
    """A lockstep robot hears only world/clock: barriers (and every BARRIER_STRIDE-th tick) a
    stride apart. Back from a pause within its lease, its backlog is such a stream; with the
    sensors' window of 5 every clock of it was refused as ahead (forged_control_refused)."""
    window = swarm_bus.tick_window("lockstep") + swarm_bus.BARRIER_STRIDE
    for clock_window, refused in ((window, 0), (swarm_bus.tick_window("lockstep"), 15)):
        checks = _lockstep_robot_checks(clock_window)
        assert checks.sensors(_sensors(20), "s") is None
        whys = [checks.clock(_clock(t, "barrier"), "c") for t in range(30, 171, 10)]  # 15 clocks
        assert sum(w is not None for w in whys) == refused, whys


def test_a_lockstep_robots_clock_window_follows_its_sensors():
    """A live robot's sensors move its reference every tick; the next barrier clock is checked
    from there, not from the barrier before it, which may be a stride and more behind."""
    checks = _lockstep_robot_checks(swarm_bus.tick_window("lockstep") + swarm_bus.BARRIER_STRIDE)
    assert checks.clock(_clock(10, "barrier"), "c") is None
    for t in range(10, 40):
        assert checks.sensors(_sensors(t), "s") is None
    assert checks.clock(_clock(40, "barrier"), "c") is None  # 30 past the last clock, 1 past the sensors
    assert checks.clock(_clock(100, "barrier"), "c") is not None  # a far-future one is still refused
