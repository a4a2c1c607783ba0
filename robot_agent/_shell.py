"""The robot process's main loop around RobotBrain (robot_agent/_process.py wires it on the
bus and runs it): the inbox, the lockstep tick window and its held broadcasts, the safety
timeout, the counters. The module docstring of _process.py says how a tick is handled."""

from __future__ import annotations

import collections
import logging
import queue
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import swarm_bus
from swarm_bus import Activity, Command, Event, Sensors, keys
from swarm_bus import counters as _counters

from ._brain import RobotBrain

log = logging.getLogger("robot_agent")
SYNC_WAIT = 2.0  # wall seconds a robot waits for the broadcasts the world says were sent before a tick
FROZEN_GAP = 1.0  # wall seconds an idle queue wait must overrun to mean this process was stopped
IDLE_WAIT = 0.05  # wall seconds of an idle wait for the inbox (lockstep; realtime: see idle_wait)
_ROBOT_NAMES: dict[str, str] = {}  # scenario robot id -> its process name (only scenario robots: bounded)


def _robot_name(rid: str) -> str:
    name = _ROBOT_NAMES.get(rid)
    if name is None:
        name = _ROBOT_NAMES[rid] = keys.process_name("robot", rid)
    return name


HELD_PER_ROBOT = 64  # lockstep: broadcasts held per teammate at most (the tick window bounds them anyway)


def idle_wait(mode: str, realtime_hz: float) -> float:
    """How long the main loop waits for the inbox before it wakes with nothing to do. In
    realtime sensors come every 1/hz and every broadcast and clock is polled before them, so
    a wake in between polls nothing the next sensors would not: 1.5 periods means no idle
    wake while the world ticks (at 100 robots, one wake a tick fewer per robot). Lockstep
    keeps 50 ms: the world may be silent while it waits, and the loop polls while idle."""
    if mode != "realtime" or not realtime_hz > 0:
        return IDLE_WAIT
    return max(IDLE_WAIT, 1.5 / float(realtime_hz))


@dataclass
class ShellWiring:
    """What main() subscribed on the bus for the shell; the lists and deque are shared with the
    subscriptions' callbacks. The defaults wire nothing (a shell over an inert session)."""

    receive_sensors: Callable | None = None  # decodes and checks a raw sensors sample taken from the inbox
    decoded: list = field(default_factory=list)  # what receive_sensors let through (the sensors handler's cell)
    arrived: collections.deque = field(default_factory=collections.deque)  # (Activity, receipt time) from the activity subscriber
    poll_activity: Callable | None = None  # the polled activity subscription (Bus.subscribe_polled)
    poll_clock: Callable | None = None  # the polled clock subscription
    world_heard: list = field(default_factory=lambda: [None])  # wall time of the world's newest clock (lockstep)
    checks: Any = None  # the ReceiverChecks behind the subscriptions (forgotten after a stop)
    world: Any = None  # the WorldWatch: the world's absence ends the process


class Shell:
    """One robot's main loop: built whole from the bus, the brain and main()'s wiring."""

    def __init__(self, bus, brain: RobotBrain, clock, args, scenario, inbox, stopping, lockstep: bool,
                 wiring: ShellWiring | None = None):
        self.bus, self.brain, self.clock, self.inbox, self.stopping = bus, brain, clock, inbox, stopping
        self.lockstep = lockstep
        self.sid, self.id = args.swarm_id, args.id
        self.args_mode = getattr(args, "mode", "peer")
        self.timeout = float(brain.spec.alliance["sensor_timeout"])
        self.idle_wait = idle_wait(scenario.mode, float(scenario.world.get("realtime_hz", 10.0) or 0.0))
        if lockstep and self.timeout > 0:
            # A lockstep world legitimately goes quiet while it waits (up to its deadline) for a
            # slow teammate's command; a stop then would replace the answer it is about to use.
            self.timeout = max(self.timeout, float(scenario.world["lockstep_deadline"]) + 0.5)
        self.held: list[Activity] = []  # lockstep: broadcasts of ticks not yet due
        self.robots = frozenset(scenario.robot_ids)
        self.held_cap = HELD_PER_ROBOT * max(1, len(self.robots))
        self.held_dropped = 0
        # teammate -> seq we stopped waiting for. Seqs rise across incarnations (k << 32 base),
        # so a restarted teammate's broadcasts are above it and are waited for again.
        self.given_up: dict[str, int] = {}
        self.settled_seqs: dict | None = None  # the newest Sensors.activity_seqs with nothing left above given_up
        self.last_sensors: float | None = None  # the safety clock starts with the first sensors: no body before
        self.key_activity = keys.activity(self.sid, self.id)
        self.key_command = keys.command(self.sid, self.id)
        self.last_command = None  # the answer to the newest tick, sent again if that tick repeats
        # lockstep: the world's sensors as the impairment rules deliver them (swarm_bus.TickLink);
        # a tick with nothing delivered is answered with Command.skipped, and the brain does not run
        self.sensors_link = swarm_bus.TickLink(bus.impairment, "world", keys.sensors(args.swarm_id, args.id), "sensors",
                                               tally=bus)
        self.last_activity_seq = 0  # of this incarnation's newest broadcast: Command.activity_seq
        self.repeated_ticks = 0
        # lockstep: broadcasts of ticks before this one are never handed to the brain (sent before
        # this process started, or while it was paused: see on_sensors)
        self.deaf_before = 0
        self.last_awake = time.monotonic()  # the main loop's latest wake-up (a SIGSTOP shows as a gap)
        self.incarnation = int(getattr(args, "incarnation", 0))
        self.telemetry = _counters.Telemetry(lambda: self.bus.stats(), lambda: self.incarnation, log)
        self.prof = getattr(bus, "prof", None)  # None unless SWARM_PROFILE (swarm_bus/_profile.py)
        wiring = wiring or ShellWiring()
        self.receive_sensors, self.decoded, self.arrived = wiring.receive_sensors, wiring.decoded, wiring.arrived
        self.poll_activity, self.poll_clock = wiring.poll_activity, wiring.poll_clock
        self.world_heard, self.checks, self.world = wiring.world_heard, wiring.checks, wiring.world

    def publish(self, command, activities) -> None:
        for a in activities:  # activity before command: the world lists it as sent before the next tick
            if self.checks is not None:  # robots_present as its mask over the scenario's robots (protocol 2)
                a = swarm_bus.wire_activity(a, self.checks.activity.index)
            self.bus.publish(self.key_activity, a)
            self.last_activity_seq = a.seq
        # The world cannot tell from arrivals: the command may overtake the activity (other key).
        command.activity_seq = self.last_activity_seq
        self.bus.publish(self.key_command, command)

    def run(self) -> str:
        """Handle what arrives until the end of the run; returns why it stopped."""
        while not self.stopping.is_set():
            self.last_awake = time.monotonic()
            self.log_counters()
            if self.world is not None and self.world.gone():  # teammates' broadcasts may still arrive
                log.warning("no world on the bus for %.0fs: exiting", self.world.timeout)
                return "world gone"
            try:
                if self.prof is None:
                    item = self.inbox.get(timeout=self.idle_wait)
                else:
                    t0 = time.perf_counter()
                    item = self.inbox.get(timeout=self.idle_wait)
                    self.prof.add("wait:inbox", time.perf_counter() - t0)
                if type(item) is not tuple:  # a raw sensors sample: decoded and handled at once
                    if self.prof is not None:
                        self.prof.count("inbox_s")
                    self.report_refusals()
                    msg = self.decode_raw(item)  # also notes a stop (note_frozen) first
                    if msg is not None:
                        self.on_sensors(self.newest_sensors(msg), clock_polled=True)
                    self.check_timeout()
                    continue
                kind, msg = item
                if self.prof is not None:
                    self.prof.count(f"inbox_{kind}")
            except queue.Empty:
                self.note_frozen()
                self.drain_arrived()
                self.report_refusals()
                self.check_timeout()
                continue
            self.note_frozen()
            if kind == "stop":
                return "signal"
            if kind == "end":
                self.report_refusals(force=True)
                return "end of the run"
            self.report_refusals()
            if kind == "a":
                self.on_activity(msg)
            elif kind == "s":
                self.on_sensors(self.newest_sensors(msg))
            self.check_timeout()
        return "signal"

    def note_frozen(self) -> None:
        """An idle wait that took over FROZEN_GAP: this process was stopped (a pause fault's
        SIGSTOP), not the world silent. The safety clock restarts now, or a resumed robot would
        stop and broadcast before it even read the sensors queued for it."""
        now = time.monotonic()
        if now - self.last_awake > FROZEN_GAP and self.last_sensors is not None:
            self.last_sensors = max(self.last_sensors, now)
            checks = self.checks
            if checks is not None:
                # Stopped past the lease, the session is gone; what comes over the new one is
                # ticks ahead: the first sensors heard are the reference again (they come after
                # this wake-up, since reconnecting takes longer; ReceiverChecks.reference).
                checks.forget()

    def decode_raw(self, sample) -> Sensors | None:
        """Decode and check a raw sensors sample from the inbox. First what its arrival says
        of this process (stopped past FROZEN_GAP: the tick reference is forgotten) and the
        clocks that came before it: a robot back from a pause hears the resume barrier's
        Clock(paused) before any sensors, and that clock must move its tick window first (else
        the first sensors are refused: a lockstep deadline miss)."""
        self.note_frozen()
        if self.poll_clock is not None:
            self.poll_clock()
        self.receive_sensors(sample)  # type: ignore[misc]
        # Handled here rather than queued again: one pass of the loop per tick, not two.
        msg = self.decoded[-1] if self.decoded else None
        self.decoded.clear()
        return msg

    def drain_arrived(self, clock_polled: bool = False) -> None:
        """Hand over the broadcasts the activity callback has appended, in arrival order.
        `clock_polled`: the clock was polled just before (decode_raw), not again."""
        if self.poll_clock is not None and not clock_polled:  # first: a clock moves the tick window the broadcasts are checked in
            self.poll_clock()
        if self.poll_activity is not None:
            self.poll_activity()  # realtime: their receipt time is now (at most a tick late)
        arrived = self.arrived
        if not arrived:
            return
        t0 = time.thread_time() if self.prof is not None else 0.0
        n = 0
        while arrived:
            msg, received = arrived.popleft()
            self.on_activity(msg, received)
            n += 1
        if self.prof is not None:
            self.prof.add("cpu:activities", time.thread_time() - t0)
            self.prof.count("activities", n)

    def on_activity(self, msg: Activity, received: float | None = None) -> None:
        if self.lockstep:
            if msg.tick < self.deaf_before:
                return  # sent while this process was paused, or before it started
            self.hold(msg)
        else:
            self.brain.on_activity(msg, received)

    def hold(self, msg: Activity) -> None:
        if len(self.held) >= self.held_cap:  # bounded whatever arrives: the oldest goes
            self.held.pop(0)
            self.held_dropped += 1
        self.held.append(msg)

    def newest_sensors(self, msg: Sensors) -> Sensors:
        """After a stall several sensor messages may be queued: act on the newest only."""
        later = []
        while True:
            try:
                item = self.inbox.get_nowait()
            except queue.Empty:
                break
            if type(item) is not tuple:  # a raw sample
                raw = self.decode_raw(item)
                if raw is not None and raw.tick >= msg.tick:
                    msg = raw
                continue
            if item[0] == "s" and item[1].tick >= msg.tick:
                msg = item[1]
            elif item[0] == "a":
                self.on_activity(item[1])
            elif item[0] in ("stop", "end"):
                later.append(item)
        for item in later:
            self.inbox.put(item)
        return msg

    def on_sensors(self, msg: Sensors, clock_polled: bool = False) -> None:
        self.last_sensors = time.monotonic()
        self.drain_arrived(clock_polled)  # what arrived before these sensors, as if each had woken the loop
        last = self.last_command
        if last is not None and msg.tick == last.tick:
            self.repeated_ticks += 1
            log.info("sensors of tick %d again (a restarted world, or a lockstep resend): the same command once more",
                     msg.tick)
            self.bus.publish(self.key_command, last)
            return
        if self.lockstep:
            self.bus.set_tick(msg.tick)
            if last is None or msg.tick > last.tick + 1:
                # This process starts at this tick (first start, or a restart at its barrier):
                # what teammates sent before never reached it - there is no history on the bus,
                # and deploy/sim.py gives a robot born at tick t nothing sent before t. Waiting
                # for those seqs would only run out the world's deadline.
                # Or it skipped ticks: a lockstep world skips none for a robot it waits for, so it
                # was paused. What was sent while it was stopped reached it or not depending on
                # whether its lease ran out (a race on wall time): it hears none of it, from
                # its last answered tick on, as deploy/sim.py models a resumed robot.
                for rid, q in msg.activity_seqs.items():
                    self.given_up[rid] = max(q, self.given_up.get(rid, 0))
                self.deaf_before = msg.tick
                self.held = [a for a in self.held if a.tick >= msg.tick]
            if self.wait_for_teammates(msg):
                # what arrived while waiting (later ticks' broadcasts are held too); with no wait,
                # every listed broadcast was polled by the drain above
                self.drain_arrived()
            while not self.inbox.empty():  # broadcasts put in the inbox (tests do) come after
                item = self.inbox.get_nowait()  # the main thread is the inbox's one reader
                if type(item) is tuple and item[0] == "a":
                    self.on_activity(item[1])
                else:
                    # a later tick's sensors (a raw sample: handed over by Zenoh's thread while this
                    # one waited for teammates), or stop: handle next
                    self.inbox.put(item)
                    break
            due = []
            if self.held:  # at 10 robots, 9 ticks in 10 hold nothing
                due = [a for a in self.held if a.tick < msg.tick]
                self.held = [a for a in self.held if a.tick >= msg.tick]
            # The clock first: a broadcast is heard at the tick that hands it over (as in
            # deploy/sim.py), not at this process's previous tick (0 for a restarted robot).
            self.clock.on_tick(msg.tick)
            for a in due:
                self.brain.on_activity(a)
            self.sensors_link.arrive(msg)
            delivered = self.sensors_link.deliver(msg.tick)
            if delivered is None:
                self.skip(msg)
                return
            msg = swarm_bus.restamped(delivered, msg)
        prof = self.prof
        if prof is None:
            command, activities = self.brain.on_sensors(msg)
            self.publish(command, activities)
        else:
            t0 = time.thread_time()
            command, activities = self.brain.on_sensors(msg)
            t1 = time.thread_time()
            self.publish(command, activities)
            prof.add("cpu:brain", t1 - t0)
            prof.add("cpu:publish", time.thread_time() - t1)
            prof.tick()
        self.last_command = command

    def wait_for_teammates(self, msg: Sensors) -> bool:
        """Lockstep: every teammate broadcast the world lists for this tick, in hand before the brain
        runs (or given up on once, after SYNC_WAIT). Whether it waited (polled) for any."""
        seqs = msg.activity_seqs
        if seqs == self.settled_seqs:  # given_up only rises: the same list leaves nothing to wait for
            return False
        want = {_robot_name(rid): q for rid, q in seqs.items()
                if rid != self.id and rid in self.robots and q > self.given_up.get(rid, 0)}
        t_wait = time.perf_counter() if self.prof is not None else 0.0
        if not want:
            self.settled_seqs = seqs
            return False
        if self.bus.wait_seen("activity", want, SYNC_WAIT, poll=self.poll_activity):
            # seen, and seen seqs only rise: not waited for again, nor even listed (at 10 robots
            # a teammate broadcasts every 10th tick and the world lists its seq at every tick)
            for n, q in want.items():
                self.given_up[n[len("robot/"):]] = q
            self.settled_seqs = seqs
        else:
            # Lost for good (e.g. published before the link to that teammate existed): wait for
            # it once, not at every tick until its next broadcast.
            seen = self.bus.seen("activity")
            missing = {n: q for n, q in want.items() if seen.get(n, 0) < q}
            for n, q in missing.items():
                self.given_up[n[len("robot/"):]] = q
            log.warning("tick %d: broadcasts listed but not received within %.1fs: %s", msg.tick, SYNC_WAIT,
                        ", ".join(f"{n} seq {q}" for n, q in sorted(missing.items())))
        if self.prof is not None:
            self.prof.add("wait:teammates", time.perf_counter() - t_wait)
        return True

    def skip(self, msg: Sensors) -> None:
        """Lockstep: the sensors link has nothing for this tick (lost, or still delayed). The
        robot does not act; its answer says so, and the world applies the body's
        on_missing_command rule instead of waiting out its deadline."""
        command = Command(robot=self.id, tick=msg.tick, skipped=True)
        command.activity_seq = self.last_activity_seq
        self.bus.publish(self.key_command, command)
        self.last_command = command

    def counters(self, final: bool = False) -> dict:
        return self.telemetry.now(final)

    def log_counters(self) -> None:
        """A line the launcher reads back should this process be killed (it publishes nothing then)."""
        self.telemetry.log_if_due()

    def publish_counters(self, final: bool = True) -> None:
        c = self.telemetry.final(final)
        try:
            self.bus.publish(keys.event(self.sid, "robot", self.id), Event(
                source=f"robot/{self.id}", name=_counters.STATS_EVENT, tick=max(0, self.brain.last_tick),
                text=_counters.final_text(c),
                fields=c))
        except Exception:
            log.exception("could not publish the message counters")

    def report_refusals(self, force: bool = False) -> None:
        rep = self.bus.refusal_report(time.monotonic(), force=force)
        if rep is not None:
            try:
                self.bus.publish(keys.event(self.sid, "robot", self.id), Event(
                    source=f"robot/{self.id}", name="messages_refused", level="warning", tick=self.brain.last_tick,
                    text=f"refused {rep['refused_total']} message(s), saw {rep['forged_total']} forged under its name",
                    fields=rep))
            except Exception:
                log.exception("could not publish the refusal report")

    def router_lost(self) -> bool:
        """A client that has lost its router (the bus is down, not the world)."""
        if self.args_mode != "client":
            return False
        try:
            return not list(self.bus.session.info.routers_zid())
        except Exception:
            return False

    def check_timeout(self) -> None:
        if self.timeout <= 0 or self.last_sensors is None:
            return
        # In lockstep a world that holds (a barrier waiting on a restart) keeps sending clock
        # messages: it is alive and nothing moves, so there is nothing to stop.
        heard = max(self.last_sensors, self.world_heard[0] or 0.0)
        if time.monotonic() - heard <= self.timeout:
            return
        if self.lockstep and self.router_lost():
            # A router fault: the world holds its barrier through the outage (nothing moves),
            # so it is not silent; a stop now would be a broadcast the in-process run never makes.
            self.world_heard[0] = time.monotonic()
            return
        first = not self.brain.timed_out
        command, activities = self.brain.on_sensor_timeout()
        if first:
            log.warning("no sensors for %.1fs: stopping until they return", self.timeout)
            self.publish(command, activities)
        elif activities:
            self.publish(command, activities)
