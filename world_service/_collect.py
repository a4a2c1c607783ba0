"""The per-tick command round of the world: which robots' answers are awaited and which are in,
the deadline, the sensors sent again to a robot that has not answered, each robot's command
link, and the run's accounts of all that (deadline misses, late answers, ticks a robot did not
act). docs/architecture.md "Lockstep, tick by tick" and "Realtime".

Pure of Zenoh: it waits on the Inbox, takes the time from the injected wall clock, and sends
through the callables it is given, so a test drives it with no bus at all.
"""

from __future__ import annotations

import threading
from collections import Counter
from typing import Callable, Mapping

from swarm_bus import Command, TickLink, deliver_all

MISS_TICKS_KEPT = 32  # ticks with a deadline miss that world.json names (the verdict quotes them)
SENSORS_RESEND = 0.5  # lockstep: wall seconds before a tick's sensors go again to robots that have not answered
COMMAND_POLL = 0.01  # realtime: wall seconds between the world's reads of the commands queued in Zenoh


class CommandRound:
    def __init__(self, inbox, wall: Callable[[], float], stop: threading.Event, misses, world_params: Mapping, *,
                 send_sensors: Callable[[str, object], None], new_link: Callable[[str], TickLink], prof=None):
        self.inbox = inbox
        self.wall = wall
        self.stop = stop
        self.misses = misses  # _events.MissReporter: the deadline_missed events
        self.world_params = world_params  # the scenario's [world]: lockstep_deadline, read at each tick
        self.send_sensors = send_sensors  # (robot, Sensors) -> the bus
        self.new_link = new_link  # robot -> its command link (swarm_bus.TickLink), made at its first command
        # reads what Zenoh has queued (broadcasts; in realtime commands too) and says how many; set by the service
        self.poll: Callable[[], int] = lambda: 0
        self.prof = prof  # SWARM_PROFILE: how old the command used is (realtime)
        self.deadline_misses: Counter[str] = Counter()
        self.late_commands: Counter[str] = Counter()
        self.robot_ticks = 0  # robot-ticks a command was awaited for (the denominator of the missed share)
        self.miss_ticks: list[int] = []  # the first MISS_TICKS_KEPT ticks at which a robot missed its deadline
        self.sensors_resent = 0  # lockstep: sensors sent again to a robot that had not answered (resend)
        self.ticks_without_sensors: Counter[str] = Counter()  # lockstep: answers with Command.skipped
        self.tick_sensors: dict = {}  # lockstep: robot -> the Sensors published at the current tick
        # lockstep: each robot's command link, decided when a command arrives, so the world never
        # waits for one the impairment rules lose or delay
        self.command_links: dict[str, TickLink] = {}

    def accounts(self) -> dict:
        """The round's part of the checkpointed ServiceState (_resume), as its fields."""
        return {"deadline_misses": dict(self.deadline_misses), "late_commands": dict(self.late_commands),
                "robot_ticks": self.robot_ticks, "sensors_resent": self.sensors_resent,
                "miss_ticks": list(self.miss_ticks), "ticks_without_sensors": dict(self.ticks_without_sensors)}

    def load_accounts(self, st) -> None:
        """Go on from a checkpoint's ServiceState: a resumed world reports the whole run."""
        self.deadline_misses = Counter(st.deadline_misses)
        self.late_commands = Counter(st.late_commands)
        self.robot_ticks = st.robot_ticks
        self.sensors_resent = st.sensors_resent
        self.miss_ticks = st.miss_ticks[:MISS_TICKS_KEPT]
        self.ticks_without_sensors = Counter(st.ticks_without_sensors)

    def collect_lockstep(self, tick: int, expected: Callable[[], set[str]]) -> dict[str, Command]:
        """The answers to `tick` of the robots `expected()` names (asked again at each wake, under
        the inbox's condition), waiting until all are in, the deadline, or a stop."""
        cond, inbox = self.inbox.cond, self.inbox
        deadline = self.wall() + self.world_params["lockstep_deadline"]
        resend = self.wall() + SENSORS_RESEND
        with cond:
            while not self.stop.is_set():
                waiting = [r for r in expected() if (c := inbox.commands.get(r)) is None or c.tick < tick]
                if not waiting:
                    break
                now = self.wall()
                left = deadline - now
                if left <= 0:
                    break
                if now >= resend:
                    self.resend(waiting)
                    resend = now + SENSORS_RESEND
                # on_command wakes this when the last of them has answered; a liveliness change,
                # a stop, the deadline or the next resend wake it too, and the set is worked out again
                inbox.awaiting, inbox.awaiting_tick = set(waiting), tick
                cond.wait(max(0.0, min(left, resend - now)))
            inbox.awaiting = set()
            got = {r: c for r, c in inbox.commands.items() if c.tick == tick}
            awaited = expected()
            # a stop (swarm down, SIGTERM) cut this tick short: nobody waited out a deadline
            missed = [] if self.stop.is_set() else sorted(awaited - set(got))
            self.robot_ticks += len(awaited)
        for r in missed:
            self.deadline_misses[r] += 1
            self.misses.note(r, tick)
        if missed:
            self.note_miss_tick(tick)
        return got

    def deliver(self, tick: int, answers: dict[str, Command]) -> dict[str, Command]:
        """Lockstep: what reaches the bodies for the step from `tick`. Each answer of the tick
        goes into its robot's command link at once; each link hands over what is due at `tick`
        (a delayed command of an earlier tick too). An answer with `skipped` (the robot had no
        sensors) is no command: the body applies on_missing_command, and the world says so."""
        for rid, c in answers.items():
            if c.skipped:
                self.ticks_without_sensors[rid] += 1
            else:
                link = self.command_links.get(rid)
                if link is None:
                    link = self.command_links[rid] = self.new_link(rid)
                link.arrive(c)
        return deliver_all(self.command_links, tick)

    def note_miss_tick(self, tick: int) -> None:
        if len(self.miss_ticks) < MISS_TICKS_KEPT and (not self.miss_ticks or self.miss_ticks[-1] != tick):
            self.miss_ticks.append(tick)

    def resend(self, robots) -> None:
        """Lockstep: the tick's sensors again to robots that have not answered. A robot resumed
        past its lease is live again (its liveliness token back) a moment before the router
        has its subscriptions again, so the sensors of its resume tick could be lost and the
        world would wait out its deadline (no exact replay). A robot that has answered that
        tick already sends the same command again (robot_agent/_process.py); one still at
        work handles the tick once."""
        for rid in robots:
            s = self.tick_sensors.get(rid)
            if s is not None:
                self.sensors_resent += 1
                self.send_sensors(rid, s)

    def collect_realtime(self, tick: int, due: float, expected: Callable[[], set[str]]) -> dict[str, Command]:
        """Realtime: whatever came by the tick's end `due`; a robot whose newest command is older
        than `tick` missed its deadline (and one that answered an earlier tick is late)."""
        # Read in batches on this thread, every COMMAND_POLL until `due`: Zenoh's threads only
        # queue them, so no command takes the GIL from this thread while it publishes a tick.
        cond = self.inbox.cond
        while not self.stop.is_set():
            self.poll()
            left = due - self.wall()
            if left <= 0:
                break
            with cond:
                cond.wait(min(left, COMMAND_POLL))
        with cond:
            got, self.inbox.commands = self.inbox.commands, {}
        prof = self.prof
        for r in expected():
            self.robot_ticks += 1
            c = got.get(r)
            if prof is not None:  # SWARM_PROFILE: how old the command used is (0: this tick's answer)
                prof.count("robot_ticks")
                if c is None:
                    prof.count("no_command")
                else:
                    prof.sample("command_age_ticks", tick - c.tick)
            if c is None or c.tick < tick:
                self.deadline_misses[r] += 1
                self.misses.note(r, tick)
                self.note_miss_tick(tick)
            if c is not None and c.tick < tick:
                self.late_commands[r] += 1  # it answered an earlier tick: applied now, one tick late
        return {r: c for r, c in got.items() if c.tick <= tick and not c.skipped}
