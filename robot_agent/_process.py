"""The robot process: a thin shell around RobotBrain (docs/architecture.md).

Almost no Python runs on Zenoh's thread: the main thread does the work. The sensors sample
goes raw into the inbox (the subscription's callback is the queue's own C put) and is
decoded by the main thread waiting there; teammates' broadcasts and the world's clocks wait in Zenoh's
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
import dataclasses
import logging
import queue
import signal
import sys
import threading
import time

import swarm_bus
from swarm_bus import Activity, ClockMessage, Command, ScenarioError, Sensors, SimClock, TeammateActivity, WallClock, keys
from swarm_bus.runtime import calm_gc, install_stop_signals, stacks_on_signal

from ._brain import RobotBrain
from ._shell import Shell, ShellWiring

log = logging.getLogger("robot_agent")
WORLD_TIMEOUT = 120.0  # default --world-timeout: longer than a swarm's start-up and a world-kill's restart_after
WORLD_GONE_EXIT = 3  # exit code of a robot that gave up on an absent world (0 is the end of the run)
END_LINGER = 0.2  # wall seconds between the last publication and closing the session (it must leave first)
# Zenoh's runtime for a robot's session (a ZENOH_RUNTIME of the user's own is kept): a robot has
# one link, so one receive worker with the application and network tasks on it wakes one thread
# per message, not up to four (bench/results/robot_cpu.json); tx keeps its own thread so that a
# command never waits behind a callback that waits for the GIL.
ROBOT_ZENOH_RUNTIME = "(rx: (worker_threads: 1), app: (handover: rx), net: (handover: rx))"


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

    def on_signal(signum) -> None:
        stopping.set()
        inbox.put(("stop", None))

    stacks_on_signal()  # kill -USR1: where a hung process is
    install_stop_signals(on_signal)
    name = keys.process_name("robot", args.id)
    options = dataclasses.replace(options, runtime=ROBOT_ZENOH_RUNTIME)
    # Incarnation k's seqs start above k << 32: above anything an earlier incarnation sent, so
    # teammates' highest-seen and the world's activity_seqs keep rising across a restart.
    with swarm_bus.open_bus(options, args.swarm_id, name, lockstep=lockstep, seed=scenario.seed, rules=rules,
                            seq_base=args.incarnation << 32) as bus:
        wiring = subscribe(bus, args, scenario, clock, inbox)
        bus.declare_alive("robot", args.id)  # after the subscribers: whoever sees the token can talk to us
        log.info("%s ready (controller %s, incarnation %d, %s)", name, brain.controller, args.incarnation, scenario.mode)
        shell = Shell(bus, brain, clock, args, scenario, inbox, stopping, lockstep, wiring)
        calm_gc()  # the brain, the session and the modules live as long as the process
        try:
            why = shell.run()
        except Exception:
            # the supervisor reads the crash's tick from this line (deploy/_child.CRASH_TICK)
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


def subscribe(bus, args, scenario, clock, inbox) -> ShellWiring:
    """This robot's subscriptions and publishers on `bus`, as the Shell's wiring.

    No Python on Zenoh's thread: the raw sensors sample goes into the inbox and is decoded on
    the main thread; broadcasts and clocks wait in Zenoh's queues until the main thread polls
    them (before each tick, when the loop wakes idle, and while it waits for listed broadcasts)."""
    lockstep = scenario.mode == "lockstep"
    window = swarm_bus.tick_window(scenario.mode, scenario.world.get("realtime_hz", 10.0))
    # the clocks a lockstep robot hears (keys.clock) come up to a barrier stride apart
    clock_window = window + (swarm_bus.BARRIER_STRIDE if lockstep else 0)
    checks = ReceiverChecks(args.id, scenario.robot_ids, window, per_source=not lockstep, clock_window=clock_window)
    bus.tick_reference = checks.reference  # the window of ImpairmentControl.tick
    watch = WorldWatch(args.world_timeout)
    wiring = ShellWiring(checks=checks, world=watch)
    decoded, arrived, world_heard = wiring.decoded, wiring.arrived, wiring.world_heard
    on_sensors = lambda m, k: (watch.heard(), decoded.append(m))  # noqa: E731
    # lockstep: every sensors message as it arrives; the shell's sensors link impairs it
    wiring.receive_sensors = bus.subscribe_handoff(keys.sensors(args.swarm_id, args.id), inbox.put, on_sensors,
                                                   expect=Sensors, check=checks.sensors, impair=not lockstep)
    receipt = None if lockstep else clock.now  # lockstep: heard at the tick that hands it over
    # (Activity, receipt time on the run clock: realtime only) appended on Zenoh's thread
    on_arrival = lambda m, k: arrived.append((m, receipt() if receipt is not None else None))  # noqa: E731
    # TeammateActivity: teammates' robots_present stays undecoded (no robot acts on it)
    wiring.poll_activity = bus.subscribe_polled(keys.all_activity(args.swarm_id), on_arrival, expect=TeammateActivity,
                                                check=checks.activity)
    # what only this robot publishes: a message there under its name that it did not send is forged
    for key in (keys.command(args.swarm_id, args.id), keys.activity(args.swarm_id, args.id)):
        bus.watch_forgeries(key, (key,))
    bus.declare_publishers([(keys.command(args.swarm_id, args.id), Command.KIND),
                            (keys.activity(args.swarm_id, args.id), Activity.KIND)])

    def on_clock(m, k) -> None:
        watch.heard()
        if lockstep:
            world_heard[0] = time.monotonic()
        if m.phase == "end":
            inbox.put(("end", None))  # the final counts go out while the monitor still listens

    # Polled before each sensors and at each idle wake. Lockstep: keys.clock only (its sensors carry the tick).
    clock_key = keys.clock(args.swarm_id) if lockstep else keys.all_clocks(args.swarm_id)
    wiring.poll_clock = bus.subscribe_polled(clock_key, on_clock, expect=ClockMessage, check=checks.clock)
    bus.watch_alive(lambda n, alive: watch.alive(alive) if n == "world" else None, role="world")
    return wiring


class ReceiverChecks:
    """The robot's checks of what it receives (each subscription's in its own arrival order,
    on the thread that handles it; the subscriptions are not ordered with each other): its
    sensors' ticks within the window of the last ones (a far-future tick from a buggy driver
    or an outsider would freeze its clock), teammates' broadcasts by ActivityGuard against
    the same tick."""

    def __init__(self, robot_id: str, robot_ids, window: int, per_source: bool = False, clock_window: int | None = None):
        self.id = robot_id
        self.ticks = swarm_bus.TickWindow(window)
        # The world's clock has a window of its own: a forged far-future clock and forged
        # sensors of the same tick must not confirm each other's jump.
        self.clock_ticks = swarm_bus.TickWindow(window if clock_window is None else clock_window, repeat_confirms=True)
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
        if not self.back_from_stop:
            # from the sensors' confirmed reference: a lockstep robot hears no Clock(tick) (keys.tick_clock),
            # so the barrier clocks it hears are a stride apart, often beyond the window of the last
            self.clock_ticks.follow(self.ticks.ref)
        return self.clock_ticks.check(msg.tick)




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
