"""The robot process: a thin shell around RobotBrain (docs/architecture.md).

Almost no Python runs on Zenoh's thread: the main thread does the work. The sensors sample
goes raw into the inbox (the subscription's callback is the queue's own C put) and is
decoded by the main thread waiting there; teammates' broadcasts (and in realtime the world's
clocks; a lockstep clock must move the tick window on arrival, see main()) wait in Zenoh's
queues (Bus.subscribe_polled) until the main thread polls them: before
each sensors message, whenever the loop wakes idle (every 50 ms in lockstep, 1.5 ticks in
realtime: idle_wait), and while it waits for the broadcasts the
world listed. At 100 robots that is 10 broadcasts a tick per robot that cost no thread
handoff and no GIL hand-over each. A realtime broadcast is heard when polled, at most a
tick after it arrived; a lockstep one at the tick that hands it over, as before.
In lockstep, on
Sensors(t): bus.set_tick(t) (releases tick-delayed messages), wait (bounded)
until the activity seqs the world listed have physically arrived, hand the
brain every teammate broadcast of a tick before t, set the SimClock to t, run
the brain, publish its Activity (if due) and then its Command. In realtime the
clock is a WallClock and broadcasts are handed over as they arrive.

Sensors for a tick already answered (a world resumed from its checkpoint repeats
the tick it was killed in): the last command is published again, unchanged; the
brain does not run twice for one tick (its timers, broadcasts and learning would).

End: the world's Clock(end) ends the process (exit 0) once its counters are out (Event
bus_stats, swarm_bus.counters); so does SIGTERM. With no world for --world-timeout
seconds (its liveliness token absent and none of its clocks or sensors heard; counted on
an injectable clock), the process exits with WORLD_GONE_EXIT: a robot started by hand
never outlives a world that went away.

Safety: no sensor message within alliance.sensor_timeout wall seconds (counted
from the first sensors; in lockstep at least world.lockstep_deadline + 0.5 s,
since a lockstep world is silent while it waits for slow teammates) -> a stop
command and a broadcast saying so; it resumes when sensors return.
"""

from __future__ import annotations

import argparse
import collections
import logging
import queue
import signal
import sys
import threading
import time

import swarm_bus
from swarm_bus import Activity, ClockMessage, Command, Event, ScenarioError, Sensors, SimClock, TeammateActivity, WallClock, keys
from swarm_bus import counters as _counters

from ._brain import RobotBrain

log = logging.getLogger("robot_agent")
SYNC_WAIT = 2.0  # wall seconds a robot waits for the broadcasts the world says were sent before a tick
FROZEN_GAP = 1.0  # wall seconds an idle queue wait must overrun to mean this process was stopped
IDLE_WAIT = 0.05  # wall seconds of an idle wait for the inbox (lockstep; realtime: see idle_wait)
WORLD_TIMEOUT = 120.0  # default --world-timeout: longer than a swarm's start-up and a world-kill's restart_after
WORLD_GONE_EXIT = 3  # exit code of a robot that gave up on an absent world (0 is the end of the run)
END_LINGER = 0.2  # wall seconds between the last publication and closing the session (it must leave first)


def idle_wait(mode: str, realtime_hz: float) -> float:
    """How long the main loop waits for the inbox before it wakes with nothing to do. In
    realtime sensors come every 1/hz and every broadcast and clock is polled before them, so
    a wake in between polls nothing the next sensors would not: 1.5 periods means no idle
    wake while the world ticks (at 100 robots, one wake a tick fewer per robot). Lockstep
    keeps 50 ms: the world may be silent while it waits, and the loop polls while idle."""
    if mode != "realtime" or not realtime_hz > 0:
        return IDLE_WAIT
    return max(IDLE_WAIT, 1.5 / float(realtime_hz))


class WorldWatch:
    """Whether the world has been absent for `timeout` seconds of `now` (an injectable clock):
    its liveliness token gone (or never seen) and none of its messages heard since. 0 = never."""

    def __init__(self, timeout: float, now=time.monotonic):
        self.timeout = float(timeout)
        self.now = now
        self.present = False
        self.last_heard = now()

    def heard(self) -> None:
        self.last_heard = self.now()

    def alive(self, alive: bool) -> None:
        self.present = alive
        self.last_heard = self.now()

    def gone(self) -> bool:
        return self.timeout > 0 and not self.present and self.now() - self.last_heard > self.timeout


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m robot_agent", description="one robot of the swarm")
    p.add_argument("--id", required=True, help="robot id (from the scenario)")
    p.add_argument("--scenario", required=True, help="scenario file (.toml or .json)")
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--controller", default=None, help="override the scenario's controller for this robot")
    p.add_argument("--policy", default=None, help="learned policy file (lazyq, vqql)")
    p.add_argument("--body", default=None, help="body type name (after a replace)")
    p.add_argument("--incarnation", type=int, default=0, help="0 at first start, +1 at every restart")
    p.add_argument("--world-timeout", type=float, default=WORLD_TIMEOUT, metavar="S",
                   help=f"exit (code {WORLD_GONE_EXIT}) after S wall seconds with no world on the bus "
                        f"(default {WORLD_TIMEOUT:g}; 0 = wait forever)")
    swarm_bus.add_session_arguments(p)
    return p


def _fail(message: str) -> int:
    print(f"robot_agent: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    args = parser().parse_args(argv)
    try:
        scenario = swarm_bus.load_scenario(args.scenario)
        spec = scenario.robot(args.id)
        rules = rules_in_force(scenario.bus["impairments"], swarm_bus.impairment_rules_from_args(args))
        options = swarm_bus.options_from_args(args)
    except (ScenarioError, KeyError, ValueError) as e:
        return _fail(str(e).strip("'\""))
    if not args.world_timeout >= 0:
        return _fail(f"--world-timeout {args.world_timeout}: must be 0 or more seconds")
    lockstep = scenario.mode == "lockstep"
    clock = SimClock(scenario.tick_seconds) if lockstep else WallClock()
    try:
        brain = RobotBrain(spec, scenario, clock, scenario.seed, args.incarnation, controller=args.controller,
                           policy=args.policy, body=args.body)
    except (ValueError, OSError) as e:
        return _fail(f"robot {args.id!r}: {e}")
    inbox: queue.SimpleQueue = queue.SimpleQueue()
    stopping = threading.Event()

    def on_signal(signum, frame) -> None:
        stopping.set()
        inbox.put(("stop", None))

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    name = keys.process_name("robot", args.id)
    # Incarnation k's seqs start above k << 32: above anything an earlier incarnation sent, so
    # teammates' highest-seen and the world's activity_seqs keep rising across a restart.
    window = swarm_bus.tick_window(scenario.mode, scenario.world.get("realtime_hz", 10.0))
    checks = ReceiverChecks(args.id, scenario.robot_ids, window, per_source=not lockstep)
    # (Activity, receipt time on the run clock: realtime only) appended on Zenoh's thread
    arrived: collections.deque = collections.deque()
    with swarm_bus.open_bus(options, args.swarm_id, name, lockstep=lockstep, seed=scenario.seed, rules=rules,
                            seq_base=args.incarnation << 32) as bus:
        bus.tick_reference = checks.reference  # the window of ImpairmentControl.tick
        # No Python on Zenoh's thread: the raw sensors sample goes into the inbox and is decoded
        # here; broadcasts and clocks wait in Zenoh's queues until the main thread polls them
        # (before each tick, when the loop wakes idle, and while it waits for listed broadcasts).
        decoded: list = []  # the sensors receive_sensors just decoded and checked (Shell.decode_raw)
        on_sensors = lambda m, k: (watch.heard(), decoded.append(m))  # noqa: E731
        # lockstep: every sensors message as it arrives; the shell's sensors link impairs it
        receive_sensors = bus.subscribe_handoff(keys.sensors(args.swarm_id, args.id), inbox.put, on_sensors,
                                                expect=Sensors, check=checks.sensors, impair=not lockstep)
        receipt = None if lockstep else clock.now  # lockstep: heard at the tick that hands it over
        on_arrival = lambda m, k: arrived.append((m, receipt() if receipt is not None else None))  # noqa: E731
        # TeammateActivity: teammates' robots_present stays undecoded (no robot acts on it)
        poll_activity = bus.subscribe_polled(keys.all_activity(args.swarm_id), on_arrival, expect=TeammateActivity,
                                             check=checks.activity)
        # what only this robot publishes: a message there under its name that it did not send is forged
        for key in (keys.command(args.swarm_id, args.id), keys.activity(args.swarm_id, args.id)):
            bus.watch_forgeries(key, (key,))
        bus.declare_publishers([(keys.command(args.swarm_id, args.id), Command.KIND),
                                (keys.activity(args.swarm_id, args.id), Activity.KIND)])
        world_heard = [None]  # wall time of the world's newest clock message (set on Zenoh's thread)
        watch = WorldWatch(args.world_timeout)

        def on_clock(m, k) -> None:
            watch.heard()
            if lockstep:
                world_heard[0] = time.monotonic()
            if m.phase == "end":
                inbox.put(("end", None))  # the final counts go out while the monitor still listens

        # (the launcher relays the world's end to a late monitor)
        poll_clock = None
        if lockstep:
            # On arrival (the subscription's own thread): the clock moves the tick reference that
            # the impairment controls are checked against; polled later, a robot back from a
            # pause refused the controls of its resume barrier. The two threads are not ordered:
            # a control checked before the clock that preceded it is held, not refused (Bus).
            bus.subscribe(keys.clock(args.swarm_id), on_clock, expect=ClockMessage, check=checks.clock)
        else:  # realtime (no tick window on controls): polled with the broadcasts, the end seen within idle_wait
            poll_clock = bus.subscribe_polled(keys.clock(args.swarm_id), on_clock, expect=ClockMessage,
                                              check=checks.clock)
        bus.watch_alive(lambda n, alive: watch.alive(alive) if n == "world" else None, role="world")
        bus.declare_alive("robot", args.id)  # after the subscribers: whoever sees the token can talk to us
        log.info("%s ready (controller %s, incarnation %d, %s)", name, brain.controller, args.incarnation, scenario.mode)
        shell = Shell(bus, brain, clock, args, scenario, inbox, stopping, lockstep)
        shell.world_heard = world_heard
        shell.arrived = arrived
        shell.poll_activity = poll_activity
        shell.poll_clock = poll_clock
        shell.receive_sensors = receive_sensors
        shell.decoded = decoded
        shell.checks = checks
        shell.world = watch
        try:
            why = shell.run()
        except Exception:
            # the supervisor reads the crash's tick from this line (deploy/supervisor.CRASH_TICK)
            log.error("%s crashed at tick %d", name, brain.last_tick)
            raise
        finally:
            if shell.prof is not None:
                shell.prof.dump()
        # on its way out: a SIGTERM now (the launcher stopping a run that just ended) must not
        # turn a clean exit into death by signal while the session closes
        for sig in (signal.SIGTERM, signal.SIGINT):
            signal.signal(sig, signal.SIG_IGN)
        shell.publish_counters(final=True)
        time.sleep(END_LINGER)
        log.info("%s: %s", name, why)
        log.info("%s stopping; bus %s", name, bus.stats())  # tests/chaos reads this line
    return WORLD_GONE_EXIT if why == "world gone" else 0


class ReceiverChecks:
    """The robot's checks of what it receives (each subscription's in its own arrival order,
    on the thread that handles it; the subscriptions are not ordered with each other): its
    sensors' ticks within the window of the last ones (a far-future tick from a buggy driver
    or an outsider would freeze its clock), teammates' broadcasts by ActivityGuard against
    the same tick."""

    def __init__(self, robot_id: str, robot_ids, window: int, per_source: bool = False):
        self.id = robot_id
        self.ticks = swarm_bus.TickWindow(window)
        # The world's clock has a window of its own: a forged far-future clock and forged
        # sensors of the same tick must not confirm each other's jump.
        self.clock_ticks = swarm_bus.TickWindow(window, repeat_confirms=True)
        # realtime: each teammate's broadcasts by its own stream (its ticks are its driver's)
        self.activity = swarm_bus.ActivityGuard(robot_ids, self.reference, ahead=window, per_source=per_source)
        # forget() until the first sensors after it: the sensors alone take the reference anew
        self.back_from_stop = False

    def reference(self) -> int | None:
        """This robot's idea of the world's tick: its sensors' or, newer, the world's clock.
        Back from a stop, the sensors' only until the first of them: stopped past its lease,
        the robot's old session can still hand over the clocks it had queued (seen: ticks
        21-236 arrived after forget(), of a pause from tick 20 to 520). Followed, they made a
        reference that refused the resume tick's sensors and every resend of them (the same
        tick confirms no jump): a deadline miss, no exact replay. A lockstep world sends no
        sensors to a paused robot, so the sensors stream has no such backlog."""
        if not self.back_from_stop:
            self.ticks.follow(self.clock_ticks.ref)
        return self.ticks.ref

    def forget(self) -> None:
        """This process was stopped (a pause fault's SIGSTOP): its reference says nothing now."""
        self.back_from_stop = True  # first: a clock arriving meanwhile must not be followed
        self.ticks.forget()
        self.clock_ticks.forget()

    def sensors(self, msg: Sensors, key: str) -> str | None:
        if msg.robot != self.id:
            return "sensors of another robot"
        self.reference()
        why = self.ticks.check(msg.tick)
        if why is None and self.back_from_stop:
            # the world's stream again: its clocks go on from here (a backlog's are behind it)
            self.back_from_stop = False
            self.clock_ticks.follow(self.ticks.ref)
        return why

    def clock(self, msg: ClockMessage, key: str) -> str | None:
        """The world's clock moves the same reference as the sensors. A robot back from a
        pause (SIGSTOP past the window) hears the world's Clock(paused) of the resume barrier
        before any sensors; a reference taken only from sensors would refuse the first
        sensors (a lockstep deadline miss: the run no longer replays) and every teammate's
        broadcast until then."""
        if msg.src == "supervisor" and msg.phase == "end":
            return None
        if msg.src != "world":
            return "not from the world"
        return self.clock_ticks.check(msg.tick)


_ROBOT_NAMES: dict[str, str] = {}  # scenario robot id -> its process name (only scenario robots: bounded)


def _robot_name(rid: str) -> str:
    name = _ROBOT_NAMES.get(rid)
    if name is None:
        name = _ROBOT_NAMES[rid] = keys.process_name("robot", rid)
    return name


HELD_PER_ROBOT = 64  # lockstep: broadcasts held per teammate at most (the tick window bounds them anyway)


def rules_in_force(scenario_rules, flag_rules) -> list[dict]:
    """The scenario's bus.impairments, then the --impair rules (the supervisor passes the
    run-time rules in force to a restarted robot); a later rule replaces an earlier one of
    the same id rather than doubling it."""
    out: list = []
    for r in [*scenario_rules, *flag_rules]:
        rid = r.get("id") if isinstance(r, dict) else None
        if rid:
            out = [o for o in out if not (isinstance(o, dict) and o.get("id") == rid)]
        out.append(r)
    return out


class Shell:
    def __init__(self, bus, brain: RobotBrain, clock, args, scenario, inbox, stopping, lockstep: bool):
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
        self.world_heard: list = [None]  # main() shares the clock subscriber's cell
        # lockstep: broadcasts of ticks before this one are never handed to the brain (sent before
        # this process started, or while it was paused: see on_sensors)
        self.deaf_before = 0
        self.last_awake = time.monotonic()  # the main loop's latest wake-up (a SIGSTOP shows as a gap)
        self.world: WorldWatch | None = None  # main() sets it: the world's absence ends the process
        self.incarnation = int(getattr(args, "incarnation", 0))
        self.next_counters_log = 0.0
        self.prof = getattr(bus, "prof", None)  # None unless SWARM_PROFILE (swarm_bus/_profile.py)
        self.arrived: collections.deque = collections.deque()  # main() shares the activity subscriber's
        self.poll_activity = None  # realtime: the polled activity subscription (Bus.subscribe_polled)
        self.poll_clock = None  # realtime: the polled clock subscription
        self.receive_sensors = None  # decodes a raw sensors sample taken from the inbox
        self.decoded: list = []  # main() shares the sensors handler's cell: what receive_sensors let through

    def publish(self, command, activities) -> None:
        checks = getattr(self, "checks", None)  # main() sets it: its guard numbers the scenario's robots
        for a in activities:  # activity before command: the world lists it as sent before the next tick
            if checks is not None:  # robots_present as its mask over the scenario's robots (protocol 2)
                a = swarm_bus.wire_activity(a, checks.activity.index)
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
            checks = getattr(self, "checks", None)
            if checks is not None:
                # Stopped past the lease, the session is gone; what comes over the new one is
                # ticks ahead: the first sensors heard are the reference again (they come after
                # this wake-up, since reconnecting takes longer; ReceiverChecks.reference).
                checks.forget()

    def decode_raw(self, sample) -> Sensors | None:
        """Decode and check a raw sensors sample from the inbox. First what its arrival says
        of this process (stopped past FROZEN_GAP: the tick reference is forgotten) and the
        clocks that came before it: a robot back from a pause hears the resume barrier's
        Clock(paused) before any sensors, and that clock must move its tick window first, as
        when it was handled on arrival (else the first sensors are refused: a deadline miss)."""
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
            want = {_robot_name(rid): q for rid, q in msg.activity_seqs.items()
                    if rid != self.id and rid in self.robots and q > self.given_up.get(rid, 0)}
            t_wait = time.perf_counter() if self.prof is not None else 0.0
            if want and self.bus.wait_seen("activity", want, SYNC_WAIT, poll=self.poll_activity):
                # seen, and seen seqs only rise: not waited for again, nor even listed (at 10 robots
                # a teammate broadcasts every 10th tick and the world lists its seq at every tick)
                for n, q in want.items():
                    self.given_up[n[len("robot/"):]] = q
            elif want:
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
            self.drain_arrived()  # what arrived while waiting (later ticks' broadcasts are held too)
            while True:  # broadcasts put in the inbox (tests do) come after
                try:
                    item = self.inbox.get_nowait()
                except queue.Empty:
                    break
                if type(item) is tuple and item[0] == "a":
                    self.on_activity(item[1])
                else:
                    # a later tick's sensors (a raw sample: handed over by Zenoh's thread while this
                    # one waited for teammates), or stop: handle next
                    self.inbox.put(item)
                    break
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

    def skip(self, msg: Sensors) -> None:
        """Lockstep: the sensors link has nothing for this tick (lost, or still delayed). The
        robot does not act; its answer says so, and the world applies the body's
        on_missing_command rule instead of waiting out its deadline."""
        command = Command(robot=self.id, tick=msg.tick, skipped=True)
        command.activity_seq = self.last_activity_seq
        self.bus.publish(self.key_command, command)
        self.last_command = command

    def counters(self, final: bool = False) -> dict:
        return _counters.counters(self.bus.stats(), self.incarnation, final=final)

    def log_counters(self) -> None:
        """A line the launcher reads back should this process be killed (it publishes nothing then)."""
        now = time.monotonic()
        if now >= self.next_counters_log:
            self.next_counters_log = now + _counters.STATS_LOG_SECONDS
            log.info("%s", _counters.log_line(self.counters()))

    def publish_counters(self, final: bool = True) -> None:
        c = self.counters(final=final)
        log.info("%s", _counters.log_line(c))
        try:
            self.bus.publish(keys.event(self.sid, "robot", self.id), Event(
                source=f"robot/{self.id}", name=_counters.STATS_EVENT, tick=max(0, self.brain.last_tick),
                text=f"received {c['received']}, dropped {c['dropped']} ({c['dropped_by_impairment']} by impairment)",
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
