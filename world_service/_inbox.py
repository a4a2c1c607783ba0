"""What the world's Zenoh callbacks hand its main loop, under one condition variable.

Callbacks run on Zenoh's threads (in realtime the commands come from the main thread's polls of
Zenoh's queue instead: CommandRound.collect_realtime): they only record what arrived and wake the main loop
(docs/architecture.md); every change to the world happens on the main thread at a tick
boundary, so a lockstep run depends only on what arrived, not on when. The inbox holds
those arrivals (commands, barrier acks, world controls, liveliness of robots, monitor and
router) and the waits on them; it changes no world state itself.

Pure of Zenoh: the callbacks take decoded messages and process names.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Callable

from swarm_bus import Command

# A router fault (docs/architecture.md "Router faults"): every token vanishes when the router does,
# the robots' a moment before its own; those losses (and the returns after it) are the outage's.
OUTAGE_LEAD = 0.25  # wall seconds before the router's loss that a robot's loss still belongs to it
RECONNECT_GRACE = 5.0  # wall seconds after the router is back that a held barrier waits for the monitor
POLL_WHILE_WAITING = 1.0  # wall seconds between reads of the polled Zenoh queues while the world waits to start


class Inbox:
    def __init__(self, robot_ids, wall: Callable[[], float] = time.monotonic, prof=None):
        self.robot_ids = frozenset(robot_ids)
        self.wall = wall
        self.cond = threading.Condition()  # RLock inside: a signal handler may take it on the main thread
        self.commands: dict[str, Command] = {}  # robot -> its newest command
        # collect_lockstep: the robots whose command for awaiting_tick has not come yet
        self.awaiting: set[str] = set()
        self.awaiting_tick = 0
        self.live: set[str] = set()
        self.live_events: list[tuple[str, bool, float]] = []  # (robot, alive, wall time)
        self.monitor_alive = False
        self.monitor_lost_at = -math.inf
        # the run's router process (a client star), as its liveliness token shows it
        self.router_seen = False
        self.router_up = False
        self.router_lost_at = 0.0
        self.router_back_at = 0.0
        self.router_losses = 0
        self.losses_at_barrier = 0  # router_losses when the barrier outstanding was opened
        self.acks: dict = {}  # tick -> BarrierAck
        self.controls: list = []  # WorldControls not yet applied
        self.barrier_tick: int | None = None  # the tick whose BarrierAck is awaited (or was last)
        # BarrierAck.next_barrier of the latest answer: no barrier before it (nothing is due there);
        # 0 again whenever the monitor's liveliness changes (a new monitor has promised nothing)
        self.next_barrier = 0
        # A run-time fault request for a tick inside that stride: the monitor answers the barrier
        # again with a lower next_barrier (docs/protocol.md), which holds until the next barrier.
        self.barrier_consumed: int | None = None  # the barrier whose answer the world has taken
        self.barrier_revision: float = math.inf
        # robots[].external: robot -> (its driver's newest pose [x, y, heading], wall time it came)
        self.poses: dict[str, tuple[list, float]] = {}
        self.poses_received = 0
        self.prof = prof  # SWARM_PROFILE: command latency, from sensors_sent_at
        self.sensors_sent_at: dict[int, float] = {}  # SWARM_PROFILE only: tick -> perf_counter of its sensors

    # --- checks and callbacks (Zenoh threads: record and wake, nothing more) ----
    def check_ack(self, msg, key: str) -> str | None:
        if msg.src != "monitor":
            return "not from the monitor"
        outstanding = self.barrier_tick
        if outstanding is None or msg.tick > outstanding:
            return "no barrier outstanding for its tick"
        return None

    def on_command(self, msg, key: str) -> None:
        rid = msg.robot
        prof = self.prof
        if prof is not None:  # SWARM_PROFILE: sensors out -> command in, per robot-tick
            sent = self.sensors_sent_at.get(msg.tick)
            if sent is not None:
                prof.sample("command_latency_ms", 1000.0 * (time.perf_counter() - sent))
        with self.cond:
            old = self.commands.get(rid)
            if old is None or msg.tick >= old.tick:
                self.commands[rid] = msg
                # Wake the main loop only for the last command it waits for (collect_lockstep):
                # a wake per command cost a thread switch and an O(N) check each, N^2 per tick;
                # realtime waits for its deadline, not for commands.
                awaiting = self.awaiting
                if rid in awaiting and msg.tick >= self.awaiting_tick:
                    awaiting.discard(rid)
                    if not awaiting:
                        self.cond.notify_all()

    def on_alive(self, name: str, alive: bool) -> None:
        with self.cond:
            if name == "monitor":
                if self.monitor_alive and not alive:
                    self.monitor_lost_at = self.wall()
                self.monitor_alive = alive
                self.next_barrier = 0
            elif name == "router":
                self.router_seen = True
                if self.router_up and not alive:
                    self.router_losses += 1
                    self.router_lost_at = self.wall()
                elif alive and not self.router_up:
                    self.router_back_at = self.wall()
                self.router_up = alive
            elif name.startswith("robot/"):
                rid = name[len("robot/"):]
                if rid in self.robot_ids:
                    (self.live.add if alive else self.live.discard)(rid)
                    self.live_events.append((rid, alive, self.wall()))
            self.cond.notify_all()

    def on_ack(self, msg, key: str) -> None:
        with self.cond:
            if msg.tick < (self.barrier_tick or 0):
                return  # the answer to a barrier that timed out: too late to apply
            if msg.tick == self.barrier_consumed:
                # a revision only ever lowers the promise: more barriers, never fewer (nor a fault twice)
                self.barrier_revision = min(self.barrier_revision, max(msg.tick + 1, msg.next_barrier))
                return
            self.acks[msg.tick] = msg
            self.cond.notify_all()

    def on_pose(self, msg, key: str) -> None:
        with self.cond:  # the newest by arrival: a driver's counter is its own, judged by nobody
            self.poses[msg.robot] = (msg.pose, self.wall())
            self.poses_received += 1

    def on_control(self, msg, key: str) -> None:
        with self.cond:
            self.controls.append(msg)
            self.cond.notify_all()

    def wake(self) -> None:
        with self.cond:
            self.cond.notify_all()

    # --- what the main loop asks -----------------------------------------------
    def take_pending(self) -> tuple[list, list]:
        """(liveliness events, world controls) that came since the last call."""
        with self.cond:
            events, self.live_events = self.live_events, []
            controls, self.controls = self.controls, []
        return events, controls

    def barrier_due(self, tick: int) -> bool:
        """Lockstep: whether tick holds a barrier (a monitor is alive and nothing it promised skips it)."""
        with self.cond:
            return self.monitor_alive and tick >= min(self.next_barrier, self.barrier_revision)

    def wait_for_start(self, wanted: set[str], timeout: float, monitor_timeout: float, stop: threading.Event,
                       note: Callable[[str, float], None], every: float,
                       poll: Callable[[], int] | None = None) -> tuple[list[str], bool]:
        """Before the first tick: wait (at most `timeout`) until every robot of `wanted` is live,
        and (at most `monitor_timeout`) until the monitor is; `note(what, seconds so far)` says what
        is still awaited 1 s in, then every `every` seconds. `poll()` reads the Zenoh queues at
        least every POLL_WHILE_WAITING seconds (a full one would stall the session's receive
        path, the liveliness awaited included). (The robots missing, monitor alive.)"""
        start = self.wall()
        deadline, monitor_deadline = start + timeout, start + monitor_timeout
        next_note = start + 1.0  # the first line soon: a hand-started world says at once what it waits for
        with self.cond:
            while not stop.is_set():
                now = self.wall()
                robots_due = not wanted <= self.live and now < deadline
                monitor_due = not self.monitor_alive and now < monitor_deadline
                if not (robots_due or monitor_due):
                    break
                if now >= next_note:
                    next_note = now + every
                    note(self._waiting_for(wanted, monitor_due), now - start)
                ends = [t for t, due in ((deadline, robots_due), (monitor_deadline, monitor_due)) if due]
                if poll is not None:
                    poll()
                    ends.append(now + POLL_WHILE_WAITING)
                self.cond.wait(max(0.0, min(min(ends), next_note) - now))
            return sorted(wanted - self.live), self.monitor_alive

    def _waiting_for(self, wanted: set[str], monitor: bool) -> str:
        """'the monitor and robots r3, r7' (called holding self.cond)."""
        missing = sorted(wanted - self.live)
        parts = (["the monitor"] if monitor else []) + ([f"robot{'s' if len(missing) > 1 else ''} {', '.join(missing)}"]
                                                         if missing else [])
        return " and ".join(parts) or "nothing"

    def open_barrier(self, tick: int) -> set[str]:
        """Lockstep: the barrier of `tick` outstanding (set before its clock goes out: the answer
        may come at once). The robots live now."""
        with self.cond:
            self.barrier_tick = tick
            self.losses_at_barrier = self.router_losses
            return set(self.live)

    def hold_barrier(self, tick: int, timeout: float, stop: threading.Event, heartbeat: Callable[[], None],
                     every: float) -> tuple[object, bool]:
        """Wait (at most `timeout`) for the monitor's BarrierAck of the open barrier `tick`, while
        the monitor is alive or the bus is down, calling `heartbeat()` every `every` seconds of the
        hold. (The ack or None, whether the router was lost since open_barrier.)"""
        deadline = self.wall() + timeout
        next_heartbeat = self.wall() + every
        with self.cond:
            # A router fault is applied at this barrier: while the bus is down nothing can tick
            # (no commands, no acks), so the barrier holds through the outage, and the run goes
            # on at this tick as if no time had passed (exact replay, deploy/sim.py).
            while tick not in self.acks and (self.monitor_alive or self.bus_down()) and not stop.is_set():
                left = deadline - self.wall()
                if left <= 0:
                    break
                if self.wall() >= next_heartbeat:
                    heartbeat()
                    next_heartbeat = self.wall() + every
                self.cond.wait(min(left, max(0.0, next_heartbeat - self.wall())))
            ack = self.acks.pop(tick, None)
            if ack is not None:
                self.barrier_consumed, self.barrier_revision = tick, math.inf
            for old in [t for t in self.acks if t < tick]:
                del self.acks[old]
            return ack, self.router_losses != self.losses_at_barrier

    def accept_promise(self, tick: int, next_barrier: int, stride: int) -> None:
        """An ack's next_barrier: a promise only from the monitor that answered (a liveliness
        change since resets it) and never past the stride the protocol allows: a malformed or
        hostile ack must not let the world run unheld (faults and requests unapplied) for as
        long as it says."""
        with self.cond:
            if self.monitor_alive and next_barrier > tick + 1:
                self.next_barrier = min(next_barrier, tick + stride)

    def bus_down(self) -> bool:
        """The run's router is gone, or back so recently that the monitor's token may still be
        on its way (under self.cond). Only a client star has a router process to lose."""
        if not self.router_seen:
            return False
        if self.router_up and self.wall() - self.monitor_lost_at < OUTAGE_LEAD:
            return True  # the monitor's token went first: the router's loss may be a moment behind
        return not self.router_up or (not self.monitor_alive and self.wall() - self.router_back_at < RECONNECT_GRACE)

    def wait_live(self, wanted: set[str], deadline: float, stop: threading.Event, step: float | None = None) -> set[str]:
        """Wait until every robot of `wanted` is live (or the deadline, or a stop); the ones still
        missing. `step`: wake at least this often (a wait that must notice a stop set elsewhere)."""
        with self.cond:
            while not stop.is_set() and not wanted <= self.live:
                left = deadline - self.wall()
                if left <= 0:
                    break
                self.cond.wait(left if step is None else min(left, step))
            return set(wanted - self.live)

    def forget_outage_flaps(self, live_before: set[str]) -> int:
        """After a router outage: drop each robot's first loss in the outage and the return after
        it (the bus's, not the robot's: a body set dead and alive again would lose its last
        command); anything after that pair (a kill at the same barrier) stays. Returns how many
        robots came back so."""
        with self.cond:
            since = self.router_lost_at - OUTAGE_LEAD
            drop: set[int] = set()
            for rid in live_before:
                loss = next((i for i, (r, alive, wall) in enumerate(self.live_events)
                             if r == rid and not alive and wall >= since), None)
                if loss is None:
                    continue
                back = next((i for i, (r, alive, _) in enumerate(self.live_events) if i > loss and r == rid and alive), None)
                if back is not None:
                    drop.update((loss, back))
            self.live_events = [ev for i, ev in enumerate(self.live_events) if i not in drop]
        return len(drop) // 2
