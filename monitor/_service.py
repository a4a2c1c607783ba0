"""The monitor process around the pure cores (its command line is monitor._main's).

Zenoh callbacks put (kind, message, key, wall time) on a queue (but for a barrier with
nothing due, answered at once on Zenoh's thread: answer_barrier_now); one main thread
records, scores, applies faults and answers barriers, each message by its class
(MonitorService._HANDLERS), so the order of what is recorded is the order of handling,
and a slow plot never stalls a callback. A restarted monitor takes up its run (_resume.py).

The monitor's own bus applies no impairments: it must see the truth and every
broadcast as sent, whatever link faults it puts on the robots.
"""

from __future__ import annotations

import itertools
import logging
import math
import queue
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import swarm_bus
from swarm_bus import (
    Activity, BarrierAck, Bus, ClockMessage, Command, Event, Fault, ImpairmentControl, MonitorStatus, ProcessControl, ProcessReport,
    Sensors, Truth, WorldControl, keys,
)

from ._checks import MonitorChecks
from ._faults import REQUEST_BASE, UNDO_BASE, FaultError, FaultSchedule, validate_fault
from ._plots import write_report_and_plots
from ._record import RecordWriter
from ._replay import credit_event, msg_record
from ._resume import ANSWERS_KEPT, TraceMismatch, check_same_run, resume
from .report import RunObserver, with_verdict

log = logging.getLogger("monitor")

# Wall seconds the monitor keeps handling what arrives after Clock(end): samples on different
# keys are not delivered in order, and the world's run_ended event was seen after its end clock.
END_DRAIN_SECONDS = 0.3
END_STATS_SECONDS = 3.0  # wall seconds, after Clock(end), to wait for the bus_stats of every process still alive
SUPERVISOR_GRACE_SECONDS = 1.0  # a fault waits this long for the supervisor's liveliness, then fails
# `swarm up` writes its topology to the run folder's run.json (deploy/_runs.py); only in this
# one (deploy/_up.py: --router, or router faults in the scenario) is the router its supervisor's child
ROUTER_PROCESS_TOPOLOGY = "router process"
# A barrier answer may tell the world to skip the barriers of up to this many ticks ahead when
# nothing is due there (BarrierAck.next_barrier); a run-time request waits at most that long.
from swarm_bus import BARRIER_STRIDE  # noqa: E402 (the world caps acks with it too)


class Liveliness(NamedTuple):
    """A process's liveliness token appeared or went (Bus.watch_alive), as a queued message."""

    name: str
    alive: bool


class MonitorService:
    def __init__(self, scenario: swarm_bus.Scenario, swarm_id: str, out_dir: str | Path, *,
                 wall=time.time) -> None:
        self.scenario = scenario
        self.swarm_id = swarm_id
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.wall = wall
        self.cfg = scenario.monitor
        self.writer = RecordWriter(self.out / "trace.rec", fsync_interval=self.cfg["fsync_interval"])
        self.observer = RunObserver(scenario)
        self.schedule = FaultSchedule(scenario.robot_ids, scenario.mode, scenario.faults, bodies=list(scenario.bodies),
                                      rules=scenario.bus["impairments"])
        self.checks = MonitorChecks(scenario)
        self.queue: queue.SimpleQueue = queue.SimpleQueue()
        self.bus: Bus | None = None
        self.stop_reason: str | None = None
        # replaced whole on every change (Zenoh's thread), never changed in place: the main
        # thread iterates it (_counters_missing), and a set changed meanwhile raises
        self.alive: frozenset[str] = frozenset()
        self._reports: dict[int, ProcessReport] = {}
        self._reports_cond = threading.Condition()
        self._requests = itertools.count(1)
        # Request ids must not repeat across monitor incarnations (a late report for an old id
        # would answer a new request): wall milliseconds at start, times 1000 for the count.
        # Ids appear in no truth record, so replays are unaffected.
        self._request_base = (time.time_ns() // 1_000_000 % 2**40) * 1000
        self.last_barrier = -1
        self.promised_barrier = 0  # next_barrier of the latest answer: the world holds no barrier before it
        self.barriers_answered = 0
        self.barriers_repeated = 0
        # tick -> the `applied` list it was answered with: a world resumed from a checkpoint asks
        # again for a tick it may never have heard the answer to (it was killed while waiting)
        self.answers: dict[int, list[dict]] = {}
        self.end_drain = END_DRAIN_SECONDS
        self.invalid_requests = 0
        self.restarted = False
        self._self_kill: tuple[int, list] | None = None  # (tick, ProcessControls) of a monitor-kill being applied
        self.digest = swarm_bus.scenario_digest(scenario)
        try:
            check_same_run(self.writer.previous, self.swarm_id, self.digest, self.out / "trace.rec")
        except TraceMismatch:
            self.writer.close()
            raise
        # A barrier with nothing due is answered on Zenoh's thread (answer_barrier_now), not after
        # everything queued before it. The schedule and the answers are then shared: the main
        # thread holds _schedule_lock while it changes them, and the fast answer only tries it.
        # _order_lock orders fault requests against fast answers: a request queued before a
        # barrier is applied at that barrier, as when every barrier waited for the main thread.
        self._schedule_lock = threading.RLock()
        self._order_lock = threading.Lock()
        self._requests_queued = 0
        resume(self, self.writer.previous)

    # --- bus wiring: callbacks only enqueue -------------------------------
    def attach(self, bus: Bus) -> None:
        self.bus = bus
        sid = self.swarm_id
        put = self.queue.put

        def on(kind: str):
            return lambda msg, key: put((kind, msg, key, self.wall()))

        def on_report(msg, key):
            with self._reports_cond:
                self._reports[msg.request] = msg
                self._reports_cond.notify_all()
            put(("process_report", msg, key, self.wall()))

        def on_clock(msg, key):
            if msg.phase == "barrier" and self.answer_barrier_now(msg, key):
                return
            put(("clock", msg, key, self.wall()))

        def on_request(msg, key):
            with self._order_lock:
                self._requests_queued += 1
                put(("fault_request", msg, key, self.wall()))

        # declared now, not by the first barrier ack on Zenoh's thread: a declaration inside a callback can deadlock zenoh
        bus.declare_publishers([(keys.barrier_ack(sid), BarrierAck.KIND), (keys.impairment(sid), ImpairmentControl.KIND),
                                (keys.world_control(sid), WorldControl.KIND), (keys.supervisor_control(sid), ProcessControl.KIND),
                                (keys.monitor_status(sid), MonitorStatus.KIND), (keys.event(sid, "monitor"), Event.KIND)])
        ck = self.checks
        bus.subscribe(keys.truth(sid), on("truth"), expect=Truth, check=ck.truth)
        bus.subscribe(keys.all_clocks(sid), on_clock, expect=ClockMessage, check=ck.clock)
        bus.subscribe(keys.all_activity(sid), on("activity"), expect=Activity, check=ck.activity)
        # own_name: an event under the monitor's name is never its own here (a sole bus), but
        # someone's on their own key: credit_event counts it against that key's owner
        bus.subscribe(keys.all_events(sid), on("event"), expect=Event, own_name=True)
        bus.subscribe(keys.fault_request(sid), on_request, expect=Fault, check=ck.fault_request)
        every = int(self.cfg.get("record_io_every", 0))
        if every > 0:
            only = frozenset(self.cfg.get("record_io_robots") or self.scenario.robot_ids)

            def sampled(kind: str):
                def enqueue(msg, key):  # the sampling here: what is not recorded costs the main thread nothing
                    if msg.robot in only and msg.tick % every == 0:
                        put((kind, msg, key, self.wall()))
                return enqueue

            bus.subscribe(keys.all_sensors(sid), sampled("sensors"), expect=Sensors, check=ck.sensors)
            bus.subscribe(keys.all_commands(sid), sampled("command"), expect=Command, check=ck.command)
        bus.subscribe(keys.supervisor_report(sid), on_report, expect=ProcessReport,
                      check=lambda m, k: None if m.src == "supervisor" else "not from the supervisor")
        bus.subscribe(keys.all_node_reports(sid), on_report, expect=ProcessReport, check=self._check_node_report)
        # what only the monitor publishes: anything else there under its name is forged (the
        # receivers take it from "monitor"; only the transport's ACL keeps it off the bus)
        for k in (keys.barrier_ack(sid), keys.impairment(sid), keys.world_control(sid), keys.supervisor_control(sid),
                  keys.monitor_status(sid)):
            bus.watch_forgeries(k, (k,))

        def on_alive(name: str, alive: bool) -> None:
            self.note_alive(name, alive)
            put(("alive", Liveliness(name, alive), "", self.wall()))

        bus.watch_alive(on_alive)
        bus.declare_alive("monitor")

    def _check_node_report(self, msg, key: str) -> str | None:
        """A `swarm node`'s report: from that host's node (its key, which the ACL gives only that
        node), on a process the scenario places on that host."""
        host = keys.parse_node_host(self.swarm_id, key)
        if host is None or msg.src != keys.process_name("node", host):
            return "not from the node of its key"
        if self.scenario.placement.get(msg.target) != host:
            return f"{msg.target} is not placed on host {host}"
        return None

    def _supervisor_of(self, target: str) -> str:
        """Who carries out process controls on `target`: its host's node, else `swarm up`'s supervisor."""
        host = self.scenario.placement.get(target)
        return keys.process_name("node", host) if host else "supervisor"

    # --- the main loop ----------------------------------------------------
    def run(self, stop: threading.Event) -> str:
        interval = self.cfg["status_interval"]
        next_status = 0.0
        while self.stop_reason is None:
            if stop.is_set():
                self.stop_reason = "signal"
                break
            try:
                item = self.queue.get(timeout=0.05)
            except queue.Empty:
                item = None
            if item is not None:
                prof = getattr(self.bus, "prof", None)  # None unless SWARM_PROFILE
                if prof is None:
                    self.handle(*item)
                else:
                    t0 = time.thread_time()
                    self.handle(*item)
                    prof.add("cpu:handle:" + item[0], time.thread_time() - t0)
                    if item[0] == "truth":
                        prof.tick()
            now = time.monotonic()
            if now >= next_status:
                self.publish_status()
                self.record_refusals()
                next_status = now + interval
            self.writer.maybe_sync()
        # whatever arrived before the end is still recorded; after Clock(end), what the world
        # sent just before it (run_ended, the last truth) may still be on its way: wait a moment,
        # and (bounded) for the message counters every process still alive sends as it exits
        ended = self.stop_reason == "end"
        start = time.monotonic()
        until = start + (self.end_drain if ended else 0.0)
        stats_until = start + (END_STATS_SECONDS if ended else 0.0)
        # once its time is up, the drain handles what is queued then: a swarm still broadcasting must not keep it going
        backlog = None
        while True:
            now = time.monotonic()
            if now >= until and now < stats_until and not self._counters_missing():
                stats_until = now
            left = max(until, stats_until) - now
            if left <= 0:
                backlog = self.queue.qsize() if backlog is None else backlog - 1
                if backlog <= 0:
                    break
            try:
                item = self.queue.get(timeout=min(left, 0.05)) if left > 0 else self.queue.get_nowait()
            except queue.Empty:
                if left > 0 and not stop.is_set():
                    continue
                break
            if item[0] != "clock":
                self.handle(*item)
        return self.stop_reason

    def note_alive(self, name: str, alive: bool) -> None:
        self.alive = self.alive | {name} if alive else self.alive - {name}

    def _counters_missing(self) -> list[str]:
        """Robots and the world still alive whose final bus_stats has not arrived."""
        done = {p for p, incs in self.observer.process_stats.items() if any(c.get("final") for c in incs.values())}
        return sorted(n for n in self.alive if (n == "world" or n.startswith("robot/")) and n not in done)

    def answer_barrier_now(self, msg, key: str) -> bool:
        """Zenoh's thread: answer Clock(barrier) at once when no fault is due at its tick and
        nothing queued could make one due (a fault request); the main thread records it later,
        in queue order ("barrier_answered"). False: the main thread answers it, as it always did.
        The answer is the one the main thread would give (nothing applied); only its wait for
        what was queued before it goes (the world's barrier round trip)."""
        if self.scenario.mode != "lockstep" or self.bus is None:
            return False
        tick = msg.tick
        with self._order_lock:
            if self._requests_queued or self._self_kill is not None or self.stop_reason is not None:
                return False
            if not self._schedule_lock.acquire(blocking=False):
                return False  # the main thread is applying faults (maybe waiting for the supervisor)
            try:
                due = self.schedule.next_at
                if tick in self.answers or tick <= self.last_barrier or (due is not None and due <= tick):
                    return False
                self.answers[tick] = []
                for old in sorted(self.answers)[:-ANSWERS_KEPT]:
                    del self.answers[old]
                self.last_barrier = tick
                self.promised_barrier = self._next_barrier(tick)
                self.bus.publish(keys.barrier_ack(self.swarm_id),
                                 BarrierAck(tick=tick, applied=[], next_barrier=self.promised_barrier))
            finally:
                self._schedule_lock.release()
            self.queue.put(("barrier_answered", msg, key, self.wall()))
        return True

    def wake(self) -> None:
        """Wake the main loop after a stop signal: CPython 3.11's SimpleQueue.get(timeout), which a
        signal interrupts past its deadline, waits for the next put, and an idle run puts none."""
        self.queue.put(("wake", None, "", 0.0))

    def handle(self, kind: str, msg: Any, key: str, wall: float) -> None:
        """One item of the queue, on the main thread: by the class of its message (_HANDLERS)."""
        if kind == "barrier_answered":  # answered on Zenoh's thread: recorded here, in queue order
            self.observer.on_clock(msg.tick, msg.phase, wall)
            self.writer.append({"rec": "barrier", "wall": wall, "tick": msg.tick})
            self.barriers_answered += 1
            return
        handler = self._HANDLERS.get(type(msg))
        if handler is not None:
            handler(self, msg, key, wall)

    def _on_truth(self, msg: Truth, key: str, wall: float) -> None:
        self.writer.append(msg_record(msg, key, wall))
        self.observer.on_truth(msg, wall)
        if self.scenario.mode == "realtime":
            self.apply_due(msg.tick, barrier=False)
        self._go_down_if_due(msg.tick)

    def _on_activity(self, msg: Activity, key: str, wall: float) -> None:
        self.writer.append(msg_record(msg, key, wall))
        self.observer.on_activity(msg, wall)
        for ep in self.observer.suspicions.new_episodes():
            self._record_suspicion(ep, wall)

    def _on_clock(self, msg: ClockMessage, key: str, wall: float) -> None:
        self.observer.on_clock(msg.tick, msg.phase, wall)
        if msg.phase == "barrier":
            self.on_barrier(msg.tick, wall)
        elif msg.phase == "end":
            self.writer.append(msg_record(msg, key, wall))
            self._go_down_if_due(msg.tick)
            self.stop_reason = "end"

    def _on_event(self, msg: Event, key: str, wall: float) -> None:
        self.writer.append(msg_record(msg, key, wall))
        credit_event(self.observer, msg, key)

    def _on_io(self, msg: Sensors | Command, key: str, wall: float) -> None:
        self.writer.append(msg_record(msg, key, wall))  # input to no score: for replay and viewers

    def _on_process_report(self, msg: ProcessReport, key: str, wall: float) -> None:
        self.writer.append(msg_record(msg, key, wall))
        self.observer.on_process_report(msg.to_fields())

    def _on_fault_request(self, msg: Fault, key: str, wall: float) -> None:
        try:
            with self._schedule_lock:
                self._schedule_request(msg, key, wall)
        finally:
            with self._order_lock:
                self._requests_queued = max(0, self._requests_queued - 1)

    def _schedule_request(self, msg: Fault, key: str, wall: float) -> None:
        self.writer.append(dict(msg_record(msg, key, wall), rec="fault_request"))  # "fault" = an applied one
        # lockstep: due at once, so applied at the first barrier the world holds (the one promised
        # in the latest answer's next_barrier, or any earlier one)
        # (or the tick after the latest truth, when the world runs inside a stride)
        lockstep = self.scenario.mode == "lockstep"
        now = max(self.last_barrier, self.observer.last_tick) + 1 if lockstep else max(self.observer.last_tick, 0)
        # `swarm fault` waits for the answer to its request: it knows it by its envelope (src, seq)
        asked = {"request": msg.to_fields(), "request_src": msg.src, "request_seq": msg.seq}
        try:
            checked = validate_fault(msg, self.schedule.robot_ids, "fault request", self.schedule.bodies)
        except FaultError as e:
            self.invalid_requests += 1
            self._event("fault_rejected", str(e), level="warning", fields=dict(asked, code="invalid"))
            return
        why = self._no_carrier(checked)
        if why:  # valid, but nobody could carry it out: not scheduled, nothing changed
            self.invalid_requests += 1
            self._event("fault_rejected", why, level="warning", fields=dict(asked, code="no_carrier"))
            return
        f = self.schedule.add(msg, now_tick=now)
        self._event("fault_accepted", f"{f['kind']} {f['target']} at {f['at']}", fields=dict(asked, fault=f))
        if lockstep:
            self._revise_promise(math.ceil(f["at"]))
        if self.scenario.mode == "realtime":
            self.apply_due(max(self.observer.last_tick, 0), barrier=False)

    def _on_alive(self, msg: Liveliness, key: str, wall: float) -> None:
        self.writer.append({"rec": "alive", "wall": wall, "process": msg.name, "alive": msg.alive, "tick": self.observer.last_tick})
        self.observer.on_liveliness(msg.name, msg.alive, wall)

    # what the main thread does with each class of message it takes from the queue
    _HANDLERS = {Truth: _on_truth, Activity: _on_activity, ClockMessage: _on_clock, Event: _on_event, Sensors: _on_io,
                 Command: _on_io, ProcessReport: _on_process_report, Fault: _on_fault_request, Liveliness: _on_alive}

    def _no_carrier(self, f: dict) -> str:
        """Why a run-time fault could not be carried out at all (a process fault whose
        supervisor, `swarm up`'s or its host's `swarm node`, is not on the bus), or ''."""
        from ._faults import PROCESS_KINDS, SERVICE_KINDS, launcher_topology, process_name

        if f["kind"] not in PROCESS_KINDS and f["kind"] not in SERVICE_KINDS:
            return ""
        if f["kind"] == "router":
            topology = launcher_topology(self.out)
            if topology and topology != ROUTER_PROCESS_TOPOLOGY:
                return (f"router: this run has no router process to kill and start again (topology: {topology}); "
                        f"router faults need `swarm up --router`, or a router fault in the scenario")
        owner = self._supervisor_of(f["target"] if f["kind"] in SERVICE_KINDS else process_name(f["kind"], f["target"]))
        if owner in self.alive:
            return ""
        if owner != "supervisor":
            return (f"{f['kind']} {f['target']}: it is placed on host {owner.split('/', 1)[1]}, whose `swarm node` is "
                    f"not alive to carry out a process fault")
        return (f"{f['kind']} {f['target']}: no supervisor is alive to carry out a process fault (process faults "
                f"need the processes started by `swarm up` or a `swarm node`)")

    def record_refusals(self, force: bool = False) -> None:
        """The monitor's own refusals and forgeries seen, into the trace (as every process's are)."""
        if self.bus is None:
            return
        rep = self.bus.refusal_report(time.monotonic(), force=force)
        if rep is not None:
            self._event("messages_refused", f"monitor refused {rep['refused_total']} message(s), saw "
                        f"{rep['forged_total']} forged under its name", level="warning", fields=rep)

    def _record_suspicion(self, ep: dict, wall: float) -> None:
        """One "presumed dead" episode as an event record of the trace (not published: the
        report sums them; the trace keeps each pair and tick)."""
        what = "true" if ep["true"] else "false"
        text = f"{ep['observer']} presumes {ep['teammate']} dead at tick {ep['tick']} ({what})"
        ev = Event(source="monitor", name="suspicion", level="info", text=text, tick=ep["tick"], fields=dict(ep))
        self.writer.append({"rec": "event", "wall": wall, "key": "", "m": dict(ev.to_fields(), k="event", src="monitor", seq=0)})

    def _event(self, name: str, text: str, level: str = "info", fields: dict | None = None) -> None:
        ev = Event(source="monitor", name=name, level=level, text=text, tick=max(self.observer.last_tick, 0), fields=fields or {})
        self.writer.append({"rec": "event", "wall": self.wall(), "key": "", "m": dict(ev.to_fields(), k="event", src="monitor", seq=0)})
        self.observer.on_event("monitor", name, ev.fields)  # as a rebuild from the trace will
        if level != "info":
            log.warning("%s", text)
        if self.bus is not None:
            try:
                self.bus.publish(keys.event(self.swarm_id, "monitor"), ev)
            except Exception:
                log.exception("could not publish event")

    # --- faults -----------------------------------------------------------
    def on_barrier(self, tick: int, wall: float | None = None) -> None:
        with self._schedule_lock:
            self._on_barrier(tick, wall)

    def _on_barrier(self, tick: int, wall: float | None = None) -> None:
        assert self.bus is not None
        repeat = tick in self.answers
        self.writer.append({"rec": "barrier", "wall": self.wall() if wall is None else wall, "tick": tick,
                            **({"repeat": True} if repeat else {})})
        if repeat:
            # a world resumed from its checkpoint repeats the tick: the faults of that tick must reach
            # the new world (the old one may have died before the answer), but happen only once
            self.barriers_repeated += 1
            self.bus.publish(keys.barrier_ack(self.swarm_id), BarrierAck(tick=tick, applied=self.answers[tick]))
            return
        applied, deferred = self.apply_due(tick, barrier=True)
        self.last_barrier = max(self.last_barrier, tick)
        self.answers[tick] = applied
        for old in sorted(self.answers)[:-ANSWERS_KEPT]:
            del self.answers[old]
        self.promised_barrier = tick + 1 if deferred else self._next_barrier(tick)
        self.bus.publish(keys.barrier_ack(self.swarm_id), BarrierAck(
            tick=tick, applied=applied, next_barrier=self.promised_barrier))
        self.barriers_answered += 1
        if deferred:  # monitor-kill: we go down after the world has its answer and we have its truth
            self._self_kill = (tick, deferred)

    def _revise_promise(self, due: int) -> None:
        """A request due inside the stride the latest answer let the world skip: answer that
        barrier again with the same faults and a next_barrier at the request's tick, so it lands
        on it (or on the world's next tick, if the world is past it). Called with _schedule_lock held."""
        tick = self.last_barrier
        if tick < 0 or due >= self.promised_barrier or tick not in self.answers:
            return
        self.promised_barrier = max(tick + 1, due)
        self.bus.publish(keys.barrier_ack(self.swarm_id), BarrierAck(  # type: ignore[union-attr]
            tick=tick, applied=self.answers[tick], next_barrier=self.promised_barrier))

    def _next_barrier(self, tick: int) -> int:
        """BarrierAck.next_barrier for the answer to `tick`: the next tick anything is due at
        (the schedule, scheduled undos included, is the only source of faults at a known tick),
        at most BARRIER_STRIDE ahead; the next tick when a request is waiting or this monitor is
        going down. Called with _schedule_lock held."""
        nxt = tick + 1
        if self._requests_queued == 0 and self._self_kill is None and self.stop_reason is None:
            due = self.schedule.next_at
            nxt = tick + BARRIER_STRIDE if due is None else max(tick + 1, min(tick + BARRIER_STRIDE, math.ceil(due)))
        return nxt

    def _go_down_if_due(self, tick: int) -> None:
        if self._self_kill is not None and tick >= self._self_kill[0]:
            _, pcs = self._self_kill
            self._self_kill = None
            self.writer.sync()  # the record is complete up to the truth of the fault's tick
            for pc in pcs:
                self.bus.publish(keys.supervisor_control(self.swarm_id), pc)  # type: ignore[union-attr]

    def apply_due(self, tick: int, barrier: bool) -> tuple[list[dict], list]:
        with self._schedule_lock:
            return self._apply_due(tick, barrier)

    def _apply_due(self, tick: int, barrier: bool) -> tuple[list[dict], list]:
        applied: list[dict] = []
        deferred = []
        for f in self.schedule.due(tick):
            plan = self.schedule.plan(f, tick)
            entry = plan.fault
            # due while no monitor was there (a restart gap). Not a run-time request: only a running
            # monitor holds one, and its first barrier may be up to BARRIER_STRIDE ticks away.
            entry["late"] = tick > math.ceil(f["at"]) and not REQUEST_BASE < f.get("ident", 0) < REQUEST_BASE + UNDO_BASE
            result, detail = "ok", ""
            assert self.bus is not None
            if plan.world is not None:
                self.bus.publish(keys.world_control(self.swarm_id), plan.world)
            if plan.process is not None:
                plan.process.request = self._request_base + next(self._requests)
                entry["request"] = plan.process.request
                if plan.self_kill:
                    deferred.append(plan.process)
                else:
                    result, detail, moot = self._process_fault(plan.process)
                    if moot:
                        entry["moot"] = True
            # After the process fault: a resume's resync must reach the resumed robot, which
            # is live again (reconnected, if it was paused past its lease) once it is done; a
            # resume that failed changed nothing, as in deploy/sim.py.
            if plan.impairment is not None and result == "ok":
                self.bus.publish(keys.impairment(self.swarm_id), plan.impairment)
            entry.update(wall_time=self.wall(), result=result, detail=detail)
            self.writer.append({"rec": "fault", "wall": entry["wall_time"], "tick": tick, "fault": entry})
            self.writer.sync()  # an applied fault is never lost, whatever happens next
            if result == "ok":
                self.observer.on_fault(entry)
                applied.append(entry)
            else:
                self._event("fault_failed", f"{entry['kind']} {entry['target']} at tick {tick}: {detail}", level="warning",
                            fields={"fault": entry})
        if plan_count := len(applied):
            log.info("tick %d: applied %d fault(s)", tick, plan_count)
        if not barrier:
            for pc in deferred:
                self.writer.sync()
                self.bus.publish(keys.supervisor_control(self.swarm_id), pc)  # type: ignore[union-attr]
        return applied, deferred

    def _process_fault(self, pc) -> tuple[str, str, bool]:
        """Send to the supervisor and wait (bounded) for its done/failed report: (result,
        detail, moot: the report says the target was not in the state the action acts on)."""
        assert self.bus is not None
        wait = self.cfg["fault_timeout"]
        if pc.target == "router":  # the report comes once the router is back and everyone reconnected
            wait += float((pc.params or {}).get("restart_after") or 0.0)
        deadline = time.monotonic() + wait
        # the supervisor's liveliness arrives soon after start; do not fail a fault at tick 0 on a race,
        # but give it only a short grace (fixed once, here: a bound re-read each loop never expires)
        grace_deadline = min(deadline, time.monotonic() + SUPERVISOR_GRACE_SECONDS)
        owner = self._supervisor_of(pc.target)
        while owner not in self.alive and time.monotonic() < grace_deadline:
            time.sleep(0.01)
        if owner not in self.alive:
            if owner != "supervisor":
                return "failed", f"{pc.target} is placed on host {owner.split('/', 1)[1]}, whose `swarm node` is not alive", False
            return "failed", "no supervisor is alive (start the run with `swarm up`)", False
        self.bus.publish(keys.supervisor_control(self.swarm_id), pc)
        with self._reports_cond:
            while True:
                rep = self._reports.get(pc.request)
                if rep is not None and rep.event in ("done", "failed"):
                    return ("ok" if rep.event == "done" else "failed"), rep.detail, rep.event == "failed" and rep.moot
                left = deadline - time.monotonic()
                if left <= 0:
                    return "failed", f"no report from the supervisor within {wait:g} s", False
                self._reports_cond.wait(left)

    # --- status and the end -----------------------------------------------
    def publish_status(self, done: bool = False) -> None:
        if self.bus is None:
            return
        obs = self.observer
        st = MonitorStatus(tick=max(obs.last_tick, 0), observed_fraction=min(1.0, max(0.0, obs.cmommt.observed_fraction)),
                           robots_alive=obs.alive_now, faults_applied=len(obs.faults), text=obs.status_line(), done=done)
        try:
            self.bus.publish(keys.monitor_status(self.swarm_id), st)
        except Exception:
            log.exception("could not publish status")

    def finish(self, reason: str) -> dict:
        if self.bus is not None:
            self.record_refusals(force=True)  # the final counts
        self.writer.append({"rec": "close", "wall": self.wall(), "reason": reason, "tick": self.observer.last_tick})
        own = self.bus.stats() if self.bus is not None else {}
        extra = {"swarm_id": self.swarm_id, "end_reason": reason, "trace": "trace.rec",
                 "record": {"records_written": self.writer.records_written, "bytes_written": self.writer.bytes_written,
                            "fsyncs": self.writer.fsyncs, "restarted": self.restarted},
                 "barriers_answered": self.barriers_answered, "barriers_repeated": self.barriers_repeated, "invalid_fault_requests": self.invalid_requests,
                 "pending_faults": self.schedule.pending(), "monitor_bus": own}
        damage = [{"code": "trace_corrupt", "message": f"trace.rec: {c['bytes']} bad bytes at offset {c['offset']} "
                   f"(found by this monitor at its start)"} for c in self.writer.previous.corrupt]
        report = with_verdict(self.observer.report(messages=self.observer.messages(own=own), extra=extra), damage)
        self.writer.sync()
        write_report_and_plots(self.out, self.observer, report, plots=self.cfg["plots"])
        self.publish_status(done=True)
        self.writer.close()
        return report
