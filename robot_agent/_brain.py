"""RobotBrain: one robot's ALLIANCE core and mission, with no bus.

The process (robot_agent.__main__) and the in-process runner (deploy/sim.py)
both drive it with the same message objects:

- ``on_activity(Activity)``: a teammate's broadcast (the core hears it, the
  team view keeps it, completions go to core and mission);
- ``on_sensors(Sensors) -> (Command, [Activity])``: one tick. The activities
  are to be published BEFORE the command: one every 1/rho of the run clock,
  and one at once when a task completes;
- ``on_sensor_timeout() -> (Command, [Activity])``: no sensors within the
  safety timeout: a stop, and (every 1/rho while it lasts) a broadcast that
  says so.

Randomness comes only from SeedSequence(scenario seed, robot id, incarnation).
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from swarm_bus import Activity, Clock, Command, RobotSpec, Scenario, Sensors, TaskCompletion
from swarm_bus import MAX_COORD as MAX_LEVEL  # the largest motivation an Activity carries

from ._mission import Mission, TeamView, make_mission


def robot_seed_sequence(seed: int, robot_id: str, incarnation: int) -> np.random.SeedSequence:
    """A stable seed for one robot's incarnation (no Python hash(): it is salted per process)."""
    rid = int.from_bytes(hashlib.sha256(robot_id.encode()).digest()[:8], "little")
    return np.random.SeedSequence([int(seed), rid, int(incarnation)])


def broadcast_phase_offset(phase: str, period: float, robot_ids: list[str], robot: str) -> float:
    """Seconds after its first tick at which `robot` first broadcasts, its cadence of
    `period` following from there: 0 for "aligned" (the seed's: from the first tick); for
    "staggered", i/N of the period for robot i of the scenario's N possible robots, so that
    N robots that start together spread their broadcasts evenly over the period instead
    of all broadcasting in one tick (N-squared deliveries at once on one bus)."""
    if phase == "aligned":
        return 0.0
    if phase != "staggered":
        raise ValueError(f"alliance.broadcast_phase must be 'aligned' or 'staggered', not {phase!r}")
    return period * robot_ids.index(robot) / len(robot_ids)  # a robot is one of the scenario's


def spec_after_replace(spec: RobotSpec, scenario: Scenario, body: str | None = None,
                       controller: str | None = None) -> RobotSpec:
    """The spec of a robot whose body and/or controller a ``replace`` fault changed.

    The mission is built from the spec, so it must see the new body's parameters
    (a GENGHIS that replaced an R-2 cannot switch ends); a new controller gets the
    scenario's [controllers.NAME] parameters, not the old group's overrides.
    """
    import dataclasses

    if body and body != spec.body:
        if body not in scenario.bodies:
            raise ValueError(f"body {body!r} is not a body type of the scenario; known: {', '.join(sorted(scenario.bodies))}")
        spec = dataclasses.replace(spec, body=body, body_params=dict(scenario.bodies[body]))
    if controller and controller != spec.controller:
        spec = dataclasses.replace(spec, controller=controller,
                                   controller_params=dict(scenario.controllers.get(controller, {})))
    return spec


EXACT_STEPS = 8  # periods added one at a time, as the cadence always did: the same sums, bit for bit


def next_broadcast_after(nb: float, now: float, period: float) -> float:
    """The first of nb, nb + period, ... after `now` (1e-9 s of slack): after a pause one
    broadcast, not a burst. Up to EXACT_STEPS periods are added one by one (every normal run's
    exact figures); a longer jump (a sensors message's clock far ahead) costs one
    multiplication, not one addition per skipped period (1e15 s at rho = 10 was 1e16 of them)."""
    limit = now + 1e-9
    for _ in range(EXACT_STEPS):
        if nb > limit:
            return nb
        nb += period
    if nb > limit:
        return nb
    if not math.isfinite(limit):
        return math.inf
    nxt = nb + (math.floor((limit - nb) / period) + 1) * period
    if nxt - period > limit:  # the division rounded up: one period too far
        nxt -= period
    if nxt <= limit:  # rounded down, or a period below the clock's resolution there
        nxt = nxt + period if nxt + period > limit else math.nextafter(limit, math.inf)
    return nxt


class RobotBrain:
    def __init__(self, spec: RobotSpec, scenario: Scenario, clock: Clock, seed: int, incarnation: int = 0,
                 controller: str | None = None, policy: str | None = None, body: str | None = None,
                 mission: Mission | None = None):
        from robot_agent.alliance import AllianceCore, AllianceParams

        spec = spec_after_replace(spec, scenario, body=body, controller=controller)
        self.spec = spec  # what this incarnation runs: the body/controller a replace fault gave it
        self.id = spec.id
        self.clock = clock
        self.incarnation = incarnation
        self.body = spec.body
        self.controller = spec.controller
        core_ss, mission_ss = robot_seed_sequence(seed, spec.id, incarnation).spawn(2)
        self.mission = mission or make_mission(spec, scenario, np.random.default_rng(mission_ss), policy=policy)
        self.core = AllianceCore(spec.id, self.mission.behaviour_sets, AllianceParams.from_scenario(spec.alliance),
                                 clock, np.random.default_rng(core_ss))
        self._set_of_task = {getattr(b, "task", b.name): b.name for b in self.mission.behaviour_sets}
        self.liveness = None  # alliance.liveness = "gossip": robot_agent/alliance/_liveness.py
        if spec.alliance.get("liveness", "tau") == "gossip":
            from robot_agent.alliance._liveness import GossipLiveness

            self.liveness = GossipLiveness(spec.id, scenario.robot_ids, scenario.tick_seconds)
            self.core.heard_elsewhere = lambda k: self.liveness.heard_time(k, self.clock.now(), self.last_tick)
        self.period = 1.0 / float(spec.alliance["rho"])
        self._phase_offset = broadcast_phase_offset(spec.alliance.get("broadcast_phase", "aligned"), self.period,
                                                    scenario.robot_ids, spec.id)
        self.team = TeamView(robot=spec.id, time=clock.now())
        self._next_broadcast: float | None = None
        self._pending_completed: list[TaskCompletion] = []
        self._last_heard: dict[str, tuple[int, int]] = {}  # teammate -> (incarnation, seq) of its latest broadcast
        self._mate_tasks: dict[str, tuple[frozenset, frozenset]] = {}  # teammate -> (task_times keys, tasks)
        self.state = None
        self.last_tick = 0
        self._last_sensors: Sensors | None = None  # the latest tick's (last_pose, last_targets)
        self.timed_out = False
        self.dropped_stale = 0

    @property
    def last_pose(self) -> list:
        """The pose of the latest tick's sensors ([0, 0, 0] before any)."""
        s = self._last_sensors
        return [0.0, 0.0, 0.0] if s is None else list(s.pose)

    @property
    def last_targets(self) -> list:
        """The targets of the latest tick's sensors, in the world frame."""
        s = self._last_sensors
        if s is None:
            return []
        px, py = s.pose[0], s.pose[1]
        return [[px + dx, py + dy] for dx, dy in s.targets]

    # --- teammates ---------------------------------------------------------
    def on_activity(self, msg: Activity, now: float | None = None) -> None:
        """`now`: when it was received, on this robot's clock (default: now)."""
        rid = msg.robot
        if rid == self.id:
            return
        if self.liveness is not None:
            # before the duplicate check: a reordered older broadcast's table may still hold news
            self.liveness.on_broadcast(rid, msg.tick, msg.heard)
        key = (msg.incarnation, msg.seq)
        prev = self._last_heard.get(rid)
        if prev is not None and key <= prev:
            self.dropped_stale += 1  # a duplicate or a reordered older broadcast: already acted on
            return
        self._last_heard[rid] = key
        if now is None:
            now = self.clock.now()
        self.team.last_activity[rid] = msg
        self.team.changed.add(rid)
        self.core.hear(rid, msg.task, now, tasks=self._tasks_named(rid, msg.task_times))
        for c in msg.completed:
            self.core.hear_completion(rid, c.task, c.started, c.finished)
            self.mission.on_teammate_completion(rid, c)

    def _tasks_named(self, rid: str, task_times: dict | None) -> frozenset[str]:
        """The tasks a teammate can do: its own "rid:task" task_times keys. The same keys as
        in its previous broadcast (nearly always) give the same frozenset object back."""
        keys = (task_times or {}).keys()
        kept = self._mate_tasks.get(rid)
        if kept is not None and kept[0] == keys:
            return kept[1]
        prefix = rid + ":"
        tasks = frozenset(k[len(prefix):] for k in keys if k.startswith(prefix))
        self._mate_tasks[rid] = (frozenset(keys), tasks)
        return tasks

    # --- one tick ----------------------------------------------------------
    def on_sensors(self, msg: Sensors) -> tuple[Command, list[Activity]]:
        self.timed_out = False
        self.last_tick = msg.tick
        self._last_sensors = msg  # what a broadcast says is derived only when one is due
        now = self.clock.now()
        self.team.time = now
        present = self.core.present_view()  # read only
        if self.team.present_version != self.core.present_version:  # a copy only when it changed
            self.team.robots_present = list(present)
            self.team.present_version = self.core.present_version
        if self.state is None:
            self.core.begin()  # the first tick: no motivation for the time before this incarnation ran
        self.state = self.core.step(self.mission.feedback(msg, self.team))
        command = self.mission.act(self.core.active, msg, self.team)
        self.team.changed.clear()
        completed = self.mission.completions()
        for c in completed:
            self.core.complete(self._set_of_task.get(c.task, c.task), started=c.started)
        self._pending_completed.extend(completed)
        out = []
        due = self._due(now)  # always evaluated: a completion broadcast does not shift the cadence
        if completed or due:
            out.append(self._activity(msg.tick, now))
        return command, out

    def on_sensor_timeout(self) -> tuple[Command, list[Activity]]:
        now = self.clock.now()
        first = not self.timed_out
        self.timed_out = True
        stop = Command(robot=self.id, tick=self.last_tick, speed=0.0, turn_rate=0.0)
        out = []
        due = self._due(now)
        if first or due:
            out.append(self._activity(self.last_tick, now))
        return stop, out

    # --- broadcasts --------------------------------------------------------
    def _due(self, now: float) -> bool:
        if self._next_broadcast is None:
            # Aligned: the first tick broadcasts. Staggered: the first broadcast too waits for
            # the robot's phase (within 1/rho of its first tick), or N robots that start
            # together would still all broadcast in their first tick: a bus-wide burst that
            # left 100 robots without commands for their first 3-7 ticks in realtime.
            self._next_broadcast = now + self._phase_offset
        if now + 1e-9 < self._next_broadcast:
            return False
        self._next_broadcast = next_broadcast_after(self._next_broadcast, now, self.period)
        return True

    def _activity(self, tick: int, now: float) -> Activity:
        s = self.state
        active = self.core.active
        completed, self._pending_completed = self._pending_completed, []
        task = ""
        if active is not None:
            for b in self.mission.behaviour_sets:
                if b.name == active:
                    task = getattr(b, "task", active)
        pose = self.last_pose
        a = Activity(robot=self.id, tick=tick, time=now, task=task, behaviour=active or "", body=self.body,
                     incarnation=self.incarnation, position=[float(pose[0]), float(pose[1])],
                     observed_targets=[[float(x), float(y)] for x, y in self.last_targets],
                     robots_present=list(self.core.robots_present()), sensor_timeout=self.timed_out,
                     completed=completed, heard=self.liveness.table() if self.liveness is not None else [])
        if s is not None:
            # an active set's level keeps rising (a CMOMMT track can last the run): sent up to the wire's bound
            a.motivation = {k: min(float(v), MAX_LEVEL) for k, v in s.motivation.items()}
            a.impatience = {k: float(v) for k, v in s.impatience.items()}
            a.acquiescence = {k: int(v) for k, v in s.acquiescence.items()}
            a.category = {k: int(v) for k, v in s.category.items()}
            a.boredom = float(s.boredom)
            a.threshold = float(s.threshold)
            a.task_times = {k: float(v) for k, v in s.task_times.items()}
        return a
