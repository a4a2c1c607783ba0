"""The world process: the Zenoh shell that runs a World over the bus.

Follows docs/architecture.md, "Lockstep, tick by tick" and "Realtime". Zenoh
callbacks only record what arrived (world_service._inbox: under one condition
variable) and wake the main loop; every change to the world happens in the main
thread at a tick boundary, so a lockstep run depends only on what arrived, not on
when. The parts pure of Zenoh: the inbox and its waits (_inbox), the command round
and its accounts (_collect), what each fault kind means to the world (_faults),
external bodies (_external), activity seqs (_activity), checkpoints (_resume).
The command line is world_service._main's.

With ``--out DIR`` the world checkpoints itself (``DIR/world.ckpt.0`` and
``.1``; the policy and the accounts kept are _resume's, the file format
_checkpoint's) at the start of every ``checkpoint_every``-th tick, before anything
of that tick happens. A world process started on a folder whose checkpoint belongs
to the same scenario and swarm and whose run has not completed resumes from that
tick instead of starting at 0: a restart (the supervisor's ``restart_after``
of a ``world-kill``) needs no extra flag. ``--no-resume`` starts afresh.

Events (``keys.event(sid, "world")``, source "world"): run_started,
run_resumed, robot_joined, robot_left, deadline_missed (at most one per robot
per second, with the count since the previous one), degraded, restored,
replaced, run_ended (with every count).
"""
from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import msgspec

import swarm_bus
from swarm_bus import BARRIER_STRIDE, BarrierAck, ClockMessage, Command, Event, Sensors, Truth, WorldControl, keys
from swarm_bus import scenario_digest  # a checkpoint of another scenario is not resumed
from swarm_bus import counters as _counters
from swarm_bus.disk import describe_space

from ._activity import ActivitySeqs, shared_activity_seqs
from ._collect import CommandRound
from ._events import MissReporter
from ._external import ExternalBodies
from ._faults import WORLD_FAULTS
from ._inbox import Inbox
from ._resume import FORMAT as RESUME_FORMAT
from ._resume import CheckpointKeeper, ResumeRefused, ServiceState, state_from_checkpoint  # noqa: F401  (ResumeRefused: re-exported)
from ._world import World

log = logging.getLogger("world_service")
HOLD_HEARTBEAT = 0.5  # wall seconds between Clock(paused) messages while a barrier holds
END_EVENT_GRACE = 0.1  # wall seconds between the run_ended event and the end clock
END_CLOCK_LINGER = 0.2  # wall seconds the world stays on the bus after its end clock
WAIT_PROGRESS_SECONDS = 5.0  # wall seconds between "waiting for ..." lines before tick 0


class WorldService:
    def __init__(self, bus, scenario: swarm_bus.Scenario, world: World, *, wall=time.monotonic,
                 out: str | Path | None = None, resume: bool = True, checkpoint_every: int = 1,
                 checkpoint_sync: float = 1.0, miss_event_interval: float = 1.0, monitor_timeout: float | None = None):
        self.bus = bus
        self.scenario = scenario
        self.world = world
        self.wall = wall
        self.lockstep = scenario.mode == "lockstep"
        self.sid = bus.swarm_id
        self.stop = threading.Event()
        self.robot_ids = set(world.possible_agents)
        self.sensor_keys = {rid: keys.sensors(self.sid, rid) for rid in world.possible_agents}
        self.command_key_robot = {keys.command(self.sid, rid): rid for rid in world.possible_agents}
        self.window = swarm_bus.tick_window(scenario.mode, scenario.world.get("realtime_hz", 10.0))
        self.activity_guard = swarm_bus.ActivityGuard(world.possible_agents, lambda: self.tick_now, ahead=self.window,
                                                      per_source=scenario.mode == "realtime")
        self.last_refusal_event = 0.0
        # main-loop state
        self.paused_robots: set[str] = set()
        self.run_paused = False
        self.foreign_commands = 0
        self.barrier_timeouts = 0
        self.faults_applied = 0
        self.control_errors = 0
        self.ticks_run = 0
        self.outcome = "not started"
        self.wall_seconds = 0.0
        self.wall_before = 0.0  # wall seconds run by the incarnations before a resume
        self.tick_now = 0
        self.misses = MissReporter(miss_event_interval)
        self.prof = getattr(bus, "prof", None)  # None unless SWARM_PROFILE (swarm_bus/_profile.py)
        # what the Zenoh callbacks hand the main loop (commands, acks, controls, liveliness)
        self.inbox = Inbox(world.possible_agents, wall, self.prof)
        self.cond = self.inbox.cond
        self.poll_activity = lambda: 0  # the polled broadcasts, once subscribe() has run
        self.clock_key, self.tick_clock_key = keys.clock(self.sid), keys.tick_clock(self.sid)
        # the per-tick command round (answers awaited, deadlines, resends) and its accounts
        self.command_round = CommandRound(self.inbox, wall, self.stop, self.misses, scenario.world, prof=self.prof,
                                  send_sensors=lambda rid, s: bus.publish(self.sensor_keys[rid], s),
                                  new_link=lambda rid: swarm_bus.TickLink(
                                      bus.impairment, keys.process_name("robot", rid), keys.command(self.sid, rid),
                                      "command", tally=bus))
        self.events_published = 0
        self.out = Path(out) if out is not None else None
        self.checkpoints = CheckpointKeeper(self.out, swarm_id=self.sid, digest=scenario_digest(scenario),
                                            every=checkpoint_every, sync_interval=checkpoint_sync, resume_allowed=resume,
                                            wall=wall)
        self.resumed_from: list[int] = []
        self.activity = ActivitySeqs(world.possible_agents)
        # robots[].external: placed where their drivers say; without a fresh pose, sent no sensors
        self.external = ExternalBodies(scenario.external_ids, scenario.world["external_pose_timeout"])
        self.body_pose_keys = {keys.body_pose(self.sid, r): r for r in self.external.ids}
        # wall seconds to wait for the monitor before tick 0 (it records from the first tick):
        # the scenario's world.start_timeout unless given; 0 = a run without a monitor
        self.monitor_timeout = float(scenario.world["start_timeout"] if monitor_timeout is None else monitor_timeout)
        self.telemetry = _counters.Telemetry(lambda: self.bus.stats(), lambda: len(self.resumed_from), log)
        self._incarnation_start: float | None = None  # wall time this process started ticking
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)

    # --- receiver checks (Zenoh threads; a reason refuses, the bus counts it) ----
    def _check_command(self, msg, key: str) -> str | None:
        rid = self.command_key_robot.get(key)  # the key of a robot of the scenario, else None
        if rid not in self.robot_ids or msg.robot != rid or msg.src != f"robot/{rid}":
            self.foreign_commands += 1
            return "not the robot's own"
        # A robot answers the tick it was sent: never one the world has not reached. A command
        # far ahead would hold the robot's slot against its real ones ("latest wins").
        if msg.tick > self.tick_now + 1:
            return "tick ahead of the world"
        if msg.activity_seq and msg.activity_seq >> 32 != msg.seq >> 32:
            return "activity_seq of another incarnation"  # it would make every teammate wait for it
        return None

    def _check_pose(self, msg, key: str) -> str | None:
        rid = self.body_pose_keys.get(key)  # the key of an external robot of the scenario, else None
        if rid is None or msg.robot != rid or msg.src != f"driver/{rid}":
            return "not the pose of an external body by its driver"
        return None

    def _check_control(self, msg, key: str) -> str | None:
        if self.lockstep:
            # in lockstep the monitor's capability faults come in its BarrierAck; a WorldControl
            # could only change the world between barriers, where no replay would see it
            return "lockstep takes world changes from barrier acks only"
        if msg.src != "monitor":
            return "not from the monitor"
        if msg.tick > self.tick_now + self.window:
            return "tick ahead of the world"
        return None

    def _on_activity(self, msg, key: str) -> None:
        pass  # the bus records the highest seq per sender (Bus.seen); that is all the world needs

    def request_stop(self, *_args) -> None:
        self.stop.set()
        self.inbox.wake()

    # --- set-up ------------------------------------------------------------
    def subscribe(self) -> None:
        b = self.bus
        b.tick_reference = lambda: self.tick_now
        # Broadcasts: only seqs are read (robots_present stays undecoded: swarm_bus.TeammateActivity),
        # and those before any impairment: a broadcast the world does not hear is no radio link.
        # Queued in Zenoh and read on the main thread before each use of the seqs seen
        # (current_activity_seqs) and at apply_pending: no callback takes the GIL from it.
        self.poll_activity = b.subscribe_polled(keys.all_activity(self.sid), self._on_activity,
                                                expect=swarm_bus.TeammateActivity, check=self.activity_guard,
                                                impair=False)
        if self.lockstep:
            # every command as it arrives (the last one awaited wakes the tick); its link
            # (CommandRound.deliver) impairs it
            b.subscribe(keys.all_commands(self.sid), self.inbox.on_command, expect=Command, check=self._check_command,
                        impair=False)
            self.command_round.poll = self.poll_activity
        else:
            # realtime: queued in Zenoh too and read on the main thread (CommandRound.collect_realtime,
            # apply_pending): no callback takes the GIL from it, 100 a tick at 100 robots
            poll_commands = b.subscribe_polled(keys.all_commands(self.sid), self.inbox.on_command, expect=Command,
                                               check=self._check_command)
            self.command_round.poll = lambda: poll_commands() + self.poll_activity()
        if self.external:
            b.subscribe(keys.all_body_poses(self.sid), self.inbox.on_pose, expect=swarm_bus.BodyPose,
                        check=self._check_pose)
        b.subscribe(keys.barrier_ack(self.sid), self.inbox.on_ack, expect=BarrierAck, check=self.inbox.check_ack)
        b.subscribe(keys.world_control(self.sid), self.inbox.on_control, expect=WorldControl, check=self._check_control)
        # what only the world publishes: anything else there under its name is forged
        b.watch_forgeries(keys.all_clocks(self.sid), (self.clock_key, self.tick_clock_key))
        b.watch_forgeries(keys.truth(self.sid), (keys.truth(self.sid),))
        b.watch_forgeries(keys.all_sensors(self.sid), tuple(keys.sensors(self.sid, r) for r in self.world.possible_agents))
        b.watch_alive(self.inbox.on_alive)
        # before the clock runs (they took 60 ms of the first tick at 100 robots)
        b.declare_publishers([*((k, Sensors.KIND) for k in self.sensor_keys.values()),
                              (keys.truth(self.sid), Truth.KIND), (self.clock_key, ClockMessage.KIND),
                              (self.tick_clock_key, ClockMessage.KIND)])
        b.declare_alive("world")

    def wait_for_robots(self, wanted: set[str] | None = None) -> None:
        """Before the first tick: wait (bounded by world.start_timeout) for the robots, and
        (bounded by monitor_timeout) for the monitor, so that it records from the first tick.
        Says every WAIT_PROGRESS_SECONDS what it is still waiting for."""
        wanted = set(self.scenario.robot_ids_at_start) if wanted is None else wanted
        missing, monitor = self.inbox.wait_for_start(
            wanted, self.scenario.world["start_timeout"], self.monitor_timeout, self.stop, every=WAIT_PROGRESS_SECONDS,
            note=lambda what, seconds: log.info("world: waiting for %s (%.0fs so far)", what, seconds),
            poll=self.command_round.poll)
        if missing:
            log.warning("world: starting without %s (not alive after %.1fs)", ", ".join(missing),
                        self.scenario.world["start_timeout"])
        if not monitor and self.monitor_timeout > 0 and not self.stop.is_set():
            log.warning("world: starting without the monitor (not alive after %.1fs): the ticks before it "
                        "comes are not recorded", self.monitor_timeout)

    # --- applying what arrived ---------------------------------------------
    def apply_pending(self) -> None:
        self.command_round.poll()  # also while paused, so that Zenoh's queues never fill
        events, controls = self.inbox.take_pending()
        for rid, alive, _ in events:
            if not alive and rid in self.paused_robots:
                continue  # a paused (SIGSTOPped) robot loses its lease; its body keeps the last command
            self.set_alive(rid, alive, "liveliness")
        for c in controls:
            self.apply_control(c)

    def set_alive(self, rid: str, alive: bool, cause: str) -> None:
        was = rid in self.world.agents
        self.world.set_alive(rid, alive)
        if was != alive:
            self.event("robot_joined" if alive else "robot_left", f"{rid} {'joined' if alive else 'left'} ({cause})",
                       {"robot": rid, "cause": cause, "body": self.world.body_name(rid)})

    def apply_control(self, c: WorldControl) -> None:
        try:
            if c.op in ("degrade", "restore"):
                WORLD_FAULTS[c.op](self, c.robot, c.params, "world_control")
            elif c.op in ("pause", "resume"):
                if c.robot:
                    self.world.body(c.robot)  # raises on an unknown robot
                    WORLD_FAULTS[c.op](self, c.robot, c.params, "world_control")
                else:
                    self.run_paused = c.op == "pause"
            elif c.op == "stop":
                self.request_stop()
            self.faults_applied += 1
        except (KeyError, ValueError) as e:
            self.control_errors += 1
            log.warning("world: rejected world_control %s for %r: %s", c.op, c.robot, e)

    def apply_fault(self, f: dict) -> None:
        """The world's side of a fault the monitor applied (_faults.WORLD_FAULTS); the other kinds are not its business."""
        kind, target, params = f.get("kind"), f.get("target", ""), f.get("params") or {}
        apply = WORLD_FAULTS.get(kind) if isinstance(kind, str) else None  # a hostile ack's kind may be unhashable
        if apply is None:
            return
        try:
            apply(self, target, params, f"fault {kind}")
            self.faults_applied += 1
        except (KeyError, ValueError, TypeError, AttributeError) as e:  # never raise on what a message says
            self.control_errors += 1
            log.warning("world: could not apply fault %s on %r: %s", kind, target, e)

    # --- events ------------------------------------------------------------
    def event(self, name: str, text: str, fields: dict | None = None, level: str = "info") -> None:
        ev = Event(source="world", name=name, level=level, text=text, tick=self.tick_now,
                   time=self.tick_now * self.scenario.tick_seconds, fields=fields or {})
        try:
            self.bus.publish(keys.event(self.sid, "world"), ev)
            self.events_published += 1
        except Exception:  # an event is a report, never a reason to stop the world
            log.exception("world: could not publish event %s", name)

    def body_event(self, name: str, rid: str, cause: str, params: dict | None = None) -> None:
        fields = {"robot": rid, "cause": cause, "body_name": self.world.body_name(rid), "body": self.world.body(rid)}
        if params:
            fields["params"] = dict(params)
        self.event(name, f"{name} {rid} ({cause})", fields)

    def report_misses(self) -> None:
        for r in self.misses.due(self.wall()):
            self.event("deadline_missed", f"{r['robot']} missed {r['misses']} command deadline(s), "
                       f"ticks {r['first_tick']}..{r['last_tick']} ({r['total']} in the run)", r, level="warning")

    # --- checkpoints ---------------------------------------------------------
    def service_state(self) -> ServiceState:
        return ServiceState(
            **self.command_round.accounts(), miss_totals=dict(self.misses.totals),
            foreign_commands=self.foreign_commands, barrier_timeouts=self.barrier_timeouts,
            faults_applied=self.faults_applied, control_errors=self.control_errors,
            paused_robots=sorted(self.paused_robots), run_paused=self.run_paused,
            activity_seqs=self.current_activity_seqs(), resumed_from=list(self.resumed_from))

    def load_service_state(self, st: ServiceState) -> None:
        self.command_round.load_accounts(st)
        self.misses.totals = dict(st.miss_totals)
        self.foreign_commands = st.foreign_commands
        self.barrier_timeouts = st.barrier_timeouts
        self.faults_applied = st.faults_applied
        self.control_errors = st.control_errors
        self.paused_robots = set(st.paused_robots)
        self.run_paused = st.run_paused
        self.activity.restored = dict(st.activity_seqs)
        self.resumed_from = list(st.resumed_from)

    @property
    def disk_full(self) -> bool:
        """A checkpoint failed for a full disk: the world exits DISK_FULL_EXIT at the end."""
        return self.checkpoints.disk_full

    def save_checkpoint(self, tick: int, ended: bool = False) -> None:
        if self.checkpoints.path is None:
            return  # no run folder: not even the snapshot is taken
        payload = {"format": RESUME_FORMAT, "scenario": self.scenario.name, "seed": self.scenario.seed,
                   "digest": self.checkpoints.digest, "swarm_id": self.sid, "tick": tick, "ended": ended,
                   "ticks_total": self.scenario.ticks, "wall_seconds": self.wall_before + self.elapsed(),
                   "world": self.world.snapshot(), "service": msgspec.to_builtins(self.service_state())}
        full = self.checkpoints.save(payload, ended)
        if full is not None:  # said on the bus: the log may be on that same disk; the launcher ends the run
            path = self.checkpoints.path
            self.event("disk_full", f"cannot write checkpoint {path}: {full} ({describe_space(self.out)}); a restart "
                       f"cannot resume from here on", {"path": str(path), "error": str(full), "tick": tick}, level="error")

    def current_activity_seqs(self) -> dict[str, int]:
        self.poll_activity()  # the broadcasts queued in Zenoh count as seen (Bus.seen) once read
        return self.activity.current(self.bus.seen("activity"))

    def note_sent_activity(self, commands: dict[str, Command]) -> None:
        self.activity.note_sent(commands)

    def elapsed(self) -> float:
        start = self._incarnation_start
        return 0.0 if start is None else self.wall() - start

    # --- one tick ----------------------------------------------------------
    def publish_clock(self, tick: int, phase: str) -> None:
        # Lockstep robots hear clock_key only: a stride of ticks apart at most, barriers or none
        # (a robot back from a pause checks the clocks of its backlog one against the last)
        on_tick_key = phase == "tick" and tick % BARRIER_STRIDE != 0
        self.bus.publish(self.tick_clock_key if on_tick_key else self.clock_key, ClockMessage(
            tick=tick, time=tick * self.scenario.tick_seconds, phase=phase,
            mode="lockstep" if self.lockstep else "realtime", ticks_total=self.scenario.ticks))

    def counters(self, final: bool = False) -> dict:
        return self.telemetry.now(final)

    def log_counters(self) -> None:
        """A line the launcher reads back should this process be killed (it publishes nothing then)."""
        self.telemetry.log_if_due()

    def publish_counters(self) -> None:
        """The message counters at exit (Event bus_stats), before run_ended and the end clock."""
        c = self.telemetry.final()
        self.event(_counters.STATS_EVENT, _counters.final_text(c), c)

    def report_refusals(self) -> None:
        self.log_counters()
        rep = self.bus.refusal_report(self.wall())
        if rep is not None:
            self.event("messages_refused", f"world refused {rep['refused_total']} message(s), saw {rep['forged_total']} "
                       f"forged under its name", rep, level="warning")

    def barrier(self, tick: int) -> None:
        live_before = self.inbox.open_barrier(tick)
        self.publish_clock(tick, "barrier")
        # A fault that restarts a process can hold the barrier for seconds: the heartbeat tells the
        # robots the world is alive and holding, so their safety timers do not fire (a stop they
        # sent would be a broadcast the in-process run never makes).
        ack, outage = self.inbox.hold_barrier(tick, self.scenario.monitor["barrier_timeout"], self.stop,
                                              lambda: self.publish_clock(tick, "paused"), HOLD_HEARTBEAT)
        if outage:
            ended = {f.get("target") for f in (ack.applied if ack is not None else [])
                     if isinstance(f, dict) and f.get("kind") in ("kill", "stop")}
            self.forget_outage(live_before, ended)
        if ack is None:
            if self.inbox.monitor_alive and not self.stop.is_set():
                self.barrier_timeouts += 1
                log.warning("world: no barrier ack from the monitor for tick %d", tick)
            return
        self.inbox.accept_promise(tick, ack.next_barrier, BARRIER_STRIDE)
        self.apply_pending()  # liveliness changes the monitor's faults caused, before its verdict
        for f in ack.applied:
            if isinstance(f, dict):
                self.apply_fault(f)
        self.await_resumed([f.get("target") for f in ack.applied if isinstance(f, dict) and f.get("kind") == "resume"])

    def forget_outage(self, live_before: set[str], ended: set[str] = frozenset()) -> None:
        """After a router outage at a barrier: wait (bounded) for every robot that was live before
        it to be live again (but those a kill or stop at this barrier `ended`, and paused ones,
        which reconnect once resumed), then forget the outage's losses and returns
        (Inbox.forget_outage_flaps)."""
        wanted = live_before - self.paused_robots - set(ended)
        lost = self.inbox.wait_live(wanted, self.wall() + self.scenario.monitor["fault_timeout"], self.stop, step=0.5)
        if lost:
            log.warning("world: %s not live again after the router outage", ", ".join(sorted(lost)))
        back = self.inbox.forget_outage_flaps(live_before)
        self.event("router_outage", f"bus down at the barrier of tick {self.inbox.barrier_tick}; {back} robot(s) "
                   f"back", {"tick": self.inbox.barrier_tick, "robots_back": back, "robots_lost": sorted(lost)})

    def await_resumed(self, robots: list) -> None:
        """A robot paused longer than its lease lost its liveliness token; it comes back once
        the process runs again. Wait (bounded) for it, or this tick would not wait for the
        resumed robot's command, and whether it did would depend on wall time."""
        wanted = {r for r in robots if r in self.world.agents}
        if wanted:
            lost = self.inbox.wait_live(wanted, self.wall() + self.scenario.world["lockstep_deadline"], self.stop)
            if lost:
                log.warning("world: resumed %s not live again within the deadline", ", ".join(sorted(lost)))

    def place_external(self) -> None:
        """Realtime: each external body where its driver's newest pose says (ExternalBodies.place)."""
        if self.external:
            with self.cond:
                poses = dict(self.inbox.poses)
            self.external.place(self.world, poses, self.wall())

    def publish_tick(self, tick: int, clock: bool = True) -> None:
        if self.prof is not None:
            self.inbox.sensors_sent_at[tick] = time.perf_counter()
            self.inbox.sensors_sent_at.pop(tick - 50, None)
        truth, sensors = self.world.observe()
        # Only a lockstep robot waits for the broadcasts listed; a realtime one never reads the
        # map, which at N robots is N entries in each of N messages per tick (at 100: 1.3 of
        # a Sensors message's 1.9 kB, and 5.7 of its 7.5 us to decode).
        seqs = shared_activity_seqs(self.current_activity_seqs()) if self.lockstep else None
        sensor_keys = self.sensor_keys
        tick_sensors = self.command_round.tick_sensors = {}
        unsensed = self.external.unsensed
        if self.external.pose_ages:
            truth.pose_age = dict(self.external.pose_ages)
        for rid, s in sensors.items():
            if rid in unsensed:
                continue  # an external body with no fresh pose: its agent hears nothing
            if self.lockstep and rid in self.paused_robots:
                # A stopped process reads nothing; after its resume it must find only the tick it
                # resumes at, as in deploy/sim.py, not a backlog it would answer first.
                continue
            if seqs is not None:
                s.activity_seqs = seqs
            self.bus.publish(sensor_keys[rid], s)
            if self.lockstep:  # what resend_sensors may send again; realtime never waits for an answer
                tick_sensors[rid] = s
        if clock:
            self.publish_clock(tick, "tick")
        self.bus.publish(keys.truth(self.sid), truth)

    def expected(self) -> set[str]:
        return {r for r in self.world.agents if r in self.inbox.live and r not in self.paused_robots
                and r not in self.external.unsensed}

    def collect_lockstep(self, tick: int) -> dict[str, Command]:
        return self.command_round.collect_lockstep(tick, self.expected)

    def wait_while_paused(self, tick: int) -> None:
        if not self.run_paused:
            return
        self.publish_clock(tick, "paused")
        while self.run_paused and not self.stop.is_set():
            with self.cond:
                if not self.inbox.controls:
                    self.cond.wait(0.5)
            self.apply_pending()

    # --- the run -----------------------------------------------------------
    def start_fresh(self) -> int:
        self.wait_for_robots()
        self._incarnation_start = self.wall()
        self.world.reset(self.scenario.seed)
        with self.cond:
            present = set(self.inbox.live)
            self.inbox.live_events.clear()  # the start state already says who is here
        for rid in self.world.possible_agents:
            if rid not in present:
                self.world.set_alive(rid, False)
        self.event("run_started", f"{self.scenario.name}: {self.scenario.mode}, {self.scenario.ticks} ticks, "
                   f"{len(present & self.robot_ids)}/{len(self.robot_ids)} robots",
                   {"mode": self.scenario.mode, "ticks_total": self.scenario.ticks, "seed": self.scenario.seed,
                    "robots": sorted(present & self.robot_ids), "missing": sorted(self.robot_ids - present)})
        return 0

    def start_resumed(self, ck: dict) -> int:
        tick = int(ck["tick"])
        self.world.load_snapshot(ck["world"])
        self.load_service_state(state_from_checkpoint(ck.get("service", {})))
        self.wall_before = float(ck.get("wall_seconds", 0.0))
        self.tick_now = tick
        # wait for the robots whose bodies were alive: the others were gone before the restart
        held = {r for r in self.world.agents if r not in self.paused_robots}
        self.wait_for_robots(held)
        self._incarnation_start = self.wall()
        with self.cond:
            present = set(self.inbox.live)
            self.inbox.live_events.clear()
        for rid in self.world.possible_agents:
            if rid not in self.paused_robots:
                self.set_alive(rid, rid in present, "liveliness during the restart")
        self.resumed_from.append(tick)
        log.info("world: resumed from tick %d (checkpoint %s.0/.1)", tick, self.checkpoints.path)
        self.event("run_resumed", f"resumed from tick {tick} after a restart", {
            "from_tick": tick, "ticks_total": self.scenario.ticks, "resumes": list(self.resumed_from),
            "robots": sorted(self.world.agents), "missing": sorted(held - present)})
        return tick

    def run(self) -> None:
        self.subscribe()
        ck = self.checkpoints.find(self.world.load_snapshot)
        if ck is None and self.checkpoints.already_ended:
            self.outcome = "already completed"
            self.ticks_run = self.scenario.ticks
            self.publish_clock(self.scenario.ticks, "end")
            return
        first = self.start_resumed(ck) if ck is not None else self.start_fresh()
        self.ticks_run = first
        period = 1.0 / self.scenario.world["realtime_hz"]
        start = (self._incarnation_start or self.wall()) - first * period  # a resumed realtime run keeps its rate from here
        self.outcome = "stopped"
        timer = swarm_bus.SectionTimer(self.prof)
        for tick in range(first, self.scenario.ticks):
            self.tick_now = tick
            if self.stop.is_set():
                break
            resumed_here = ck is not None and tick == first  # its checkpoint is the one resumed from
            if not self.run_tick(tick, timer, start + (tick + 1) * period, checkpoint=not resumed_here):
                break
            self.ticks_run = tick + 1
        else:
            self.outcome = "completed"
        self.tick_now = self.ticks_run
        self.wall_seconds = self.wall_before + self.elapsed()
        if self.outcome == "completed":
            self.save_checkpoint(self.scenario.ticks, ended=True)  # a restart now must not run it again
        self.publish_counters()
        self.event("run_ended", f"{self.outcome} after {self.ticks_run} of {self.scenario.ticks} ticks, "
                   f"{sum(self.command_round.deadline_misses.values())} deadline misses", self.end_fields(),
                   level="info" if self.outcome == "completed" else "warning")
        # Samples on different keys are not delivered in order (seen: the monitor handled the end
        # clock, stopped and then received run_ended); a moment between them lets the event land first.
        self.stop.wait(END_EVENT_GRACE)
        # the state after the last step, so that the monitor sees tick = ticks too
        self.publish_clock(self.ticks_run, "end")
        # The session closes when this returns: give the end clock a moment to leave, or the
        # launcher may see the world gone without its end (seen on a loaded machine: swarm up
        # failed a completed run with "world exited unexpectedly with code 0").
        time.sleep(END_CLOCK_LINGER)

    def run_tick(self, tick: int, timer, due: float, checkpoint: bool = True) -> bool:
        """One tick: checkpoint, what arrived, the barrier, sensors out, commands in, the step.
        False when a stop cut it short (the step not taken). `due`: realtime's end of the tick."""
        timer.start()
        if checkpoint and self.checkpoints.due(tick):
            self.save_checkpoint(tick)
        self.apply_pending()
        self.wait_while_paused(tick)
        timer.cpu("cpu:checkpoint_and_pending")
        monitor = False
        if self.lockstep:
            monitor = self.inbox.barrier_due(tick)
            if monitor:
                self.barrier(tick)
            self.apply_pending()
        timer.wait("wait:barrier_round_trip")
        if self.stop.is_set():
            return False
        self.place_external()
        # One clock per tick: the barrier's, when there was one (every process that hears the
        # clock takes it for the world alive at that tick), else the tick's.
        self.publish_tick(tick, clock=not monitor)
        timer.cpu("cpu:observe_and_publish")
        if self.lockstep:
            answers = self.collect_lockstep(tick)
            self.note_sent_activity(answers)  # what was sent, whatever its command link does
            commands = self.command_round.deliver(tick, answers)
        else:
            commands = self.command_round.collect_realtime(tick, due, self.expected)
            self.note_sent_activity(commands)
        timer.wait("wait:commands")
        if self.stop.is_set():
            return False
        self.report_misses()
        self.report_refusals()
        if self.external:  # an external body moves by its own physics, not the world's
            commands = {r: c for r, c in commands.items() if r not in self.external.ids}
        self.world.step(commands)
        timer.cpu("cpu:step_and_reports")
        return True

    def end_fields(self) -> dict:
        r = self.command_round
        return {"outcome": self.outcome, "ticks_run": self.ticks_run, "ticks_total": self.scenario.ticks,
                "deadline_misses": sum(r.deadline_misses.values()),
                "deadline_misses_per_robot": dict(r.deadline_misses), "robot_ticks": r.robot_ticks,
                "deadline_miss_ticks": list(r.miss_ticks),
                "sensors_resent": r.sensors_resent,
                "ticks_without_sensors_per_robot": dict(r.ticks_without_sensors),
                "late_commands_per_robot": dict(r.late_commands),
                "barrier_timeouts": self.barrier_timeouts, "faults_applied": self.faults_applied,
                "resumed_from": list(self.resumed_from),
                "refused": dict(self.bus.refused), "forged": dict(self.bus.forged)}

    def external_summary(self) -> dict:
        return self.external.summary(self.inbox.poses_received)

    def summary(self) -> dict:
        """world.json: the run_ended event's fields and the world's own figures."""
        return {
            **self.end_fields(),
            "mode": self.scenario.mode,
            "wall_seconds": round(self.wall_seconds, 3),
            "ticks_per_s": round(self.ticks_run / self.wall_seconds, 1) if self.wall_seconds > 0 else None,
            "commands_missing_per_robot": {r: n for r, n in self.world.commands_missing.items() if n},
            "foreign_commands": self.foreign_commands,
            "control_errors": self.control_errors,
            "resume_note": self.checkpoints.resume_note,
            "external_bodies": self.external_summary(),
            "events_published": self.events_published,
            "checkpoint": self.checkpoints.summary(self.wall_seconds),
            "bus": self.bus.stats(),
        }
