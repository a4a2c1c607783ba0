"""The in-process runner: the world core and one RobotBrain per robot, no bus.

``simulate(scenario, seed)`` runs the same cores with the same message
objects and the same delivery rule as a multi-process lockstep run
(docs/architecture.md):

- a teammate's Activity broadcast of tick t is delivered to the others just
  before they handle tick t+1's sensors, in robot order, through a per-receiver
  ImpairmentEngine with the same rules (loss, latency in ticks, partitions);
- the sensors of each robot and its commands go through a TickLink each (the
  robot's engine for its sensors, one engine "world" for every command), as the
  processes do: a robot whose sensors link has nothing due at tick t does not act
  at t, and a body whose command link has nothing due applies on_missing_command;
- the scenario's fault schedule is applied at exactly tick ``at``, after the
  physics stepped to that tick and before its sensors (the barrier): kill/stop -> body dead and brain dropped;
  restart -> a new brain (incarnation + 1), body alive; join -> the first brain
  (incarnation 0) of a robot absent since tick 0, body alive; replace -> new body
  and a new brain with that body/controller; degrade/restore -> the world;
  pause/resume -> the brain skips ticks (the body holds its last command); a robot
  resumed after it missed ticks hears nothing sent from its last handled tick on (the
  process drops it too: what a SIGSTOPped process still received depends on its lease);
  kill/stop/pause/resume of a robot that is not running fail, as the supervisor's do;
  loss/latency/partition/heal -> impairment rules; ``duration`` schedules the
  undoing fault. Each kind is one function in FAULT_HANDLERS; the process's side of
  each is the supervisor's own table (deploy/_actions.CONTROLS, on the brains here) and
  the body's the world service's (world_service.WORLD_FAULTS), neither written again here.

Same (scenario, seed) -> identical SimRun.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field
from typing import Callable

from swarm_bus import (Activity, Command, ImpairmentEngine, Scenario, ScenarioError, SimClock, TickLink, Truth,
                       deliver_all, restamped)
from swarm_bus import keys

from ._actions import MootControl, carry_out

SIM_SWARM = "sim"


@dataclass
class SimRun:
    scenario: str
    seed: int
    ticks: int
    truths: list[Truth] = field(default_factory=list)
    activities: list[list[Activity]] = field(default_factory=list)  # per tick, in robot order
    faults: list[dict] = field(default_factory=list)  # as applied, with the tick
    failed: list[dict] = field(default_factory=list)  # faults that could not be applied (as the monitor's fault_failed)
    score: dict = field(default_factory=dict)
    ticks_without_sensors: dict = field(default_factory=dict)  # robot -> ticks it did not act (sensors link)

    @property
    def observed_fraction(self) -> float:
        return float(self.score.get("observed_fraction", 0.0))


def _scorer(scenario: Scenario):
    """monitor.scoring.CmommtScorer (or BoxScorer): the same scoring as the monitor's."""
    from monitor.scoring import BoxScorer, CmommtScorer

    if scenario.world["kind"] == "boxpush":
        return BoxScorer(scenario.world["box_goal"], scenario.world["box_misalignment_limit"])
    return CmommtScorer(scenario.tick_seconds)


class _Robot:
    def __init__(self, brain, engine: ImpairmentEngine, born: int = 0):
        self.brain = brain
        # A process started at the barrier of tick `born` never receives what was sent before
        # it existed (no history on the bus): the same here.
        self.born = born
        self.engine = engine
        self.sensors_link = TickLink(engine, "world", keys.sensors(SIM_SWARM, brain.id))
        self.delayed: list = []  # (due tick, order, Activity)
        self.handled = born - 1  # the latest tick its brain handled
        self.sent = 0
        self.pending: list[Activity] = []  # due for delivery at the robot's next handled tick


class _Sim:
    """One in-process run's state: the world, the robots whose brains run, the link engines and
    the monitor's own fault schedule and planner (the same undo faults, idents and link rules as
    a multi-process run). It is the supervisor (deploy/_actions.Processes) of its brains."""

    def __init__(self, scenario: Scenario, seed: int, run: SimRun):
        from monitor import FaultSchedule
        from world_service import make_world

        self.scenario, self.seed, self.run = scenario, seed, run
        self.specs = {r.id: r for r in scenario.robots}
        self.order = list(scenario.robot_ids)
        self.clock = SimClock(scenario.tick_seconds)
        self.world = make_world(scenario)
        self.truth, self.sensors = self.world.reset(seed)
        # rules in force (scenario's plus link faults so far): a restarted robot starts with them
        self.rules_in_force = ImpairmentEngine("sim", seed=seed, lockstep=True, rules=list(scenario.bus["impairments"]))
        # the world's own engine: what it receives (commands) fares by the rules whose dst is the world;
        # its links outlive a robot's process, as the world service's do (a delayed command still lands)
        self.world_engine = ImpairmentEngine("world", seed=seed, lockstep=True, rules=list(scenario.bus["impairments"]))
        self.command_links = {rid: TickLink(self.world_engine, f"robot/{rid}", keys.command(SIM_SWARM, rid))
                              for rid in self.order}
        self.seq = itertools.count()
        self.incarnation = {rid: 0 for rid in self.order}
        self.overrides: dict[str, dict] = {rid: {} for rid in self.order}  # body/controller after a replace
        self.robots: dict[str, _Robot] = {}
        self.started: set[str] = set()  # robots that have had a process
        self.paused_robots: set[str] = set()  # their brains skip ticks (world_service.WORLD_FAULTS keeps it)
        self.barrier = 0  # the tick whose barrier applies faults
        for rid in self.order:
            if rid in self.sensors:
                self.run_brain(rid)
        self.schedule = FaultSchedule(self.order, "lockstep", scenario.faults, bodies=list(scenario.bodies),
                                      rules=scenario.bus["impairments"])
        self.last_commands: dict[str, Command] = {}
        self.outbox: list[Activity] = []  # broadcasts of the previous tick, in robot order

    def run_brain(self, rid: str, born: int = 0) -> None:
        from robot_agent import RobotBrain

        self.started.add(rid)
        ov = self.overrides[rid]
        brain = RobotBrain(self.specs[rid], self.scenario, self.clock, self.seed, self.incarnation[rid],
                           controller=ov.get("controller"), body=ov.get("body"))
        engine = ImpairmentEngine(f"robot/{rid}", seed=self.seed, lockstep=True, rules=self.rules_in_force.rules)
        self.robots[rid] = _Robot(brain, engine, born)

    # deploy/_actions.Processes: a robot's process is its brain, started at the barrier's tick
    def is_running(self, name: str) -> bool:
        return _robot_id(name) in self.robots

    def start(self, name: str) -> None:
        rid = _robot_id(name)
        if rid in self.started:  # a robot that never had a process (a join not yet due) starts as
            self.incarnation[rid] += 1  # incarnation 0, the supervisor's first start
        self.run_brain(rid, self.barrier)

    def signal(self, name: str, action: str) -> None:
        """kill, stop: the brain dropped; pause: it gets no sensors (the world's paused_robots), so
        it skips ticks; resume: having missed ticks, it hears nothing sent from its last handled
        tick on (the process drops it: whether a SIGSTOPped process still gets it depends on
        whether its lease ran out, a race on wall time; robot_agent/_process.py)."""
        rid = _robot_id(name)
        if action in ("kill", "stop"):
            del self.robots[rid]
        elif action == "resume" and self.barrier > self.robots[rid].handled + 1:
            r = self.robots[rid]
            r.born = self.barrier
            r.pending.clear()
            r.delayed.clear()

    def restart(self, name: str) -> None:
        rid = _robot_id(name)
        old = self.robots.pop(rid, None)
        if old is not None and rid not in self.paused_robots:
            # the old process's token goes: the world service forgets its body's last command (a
            # paused one's loss is its lease's, and is not taken: world_service apply_pending)
            self.world.drop_command(rid)
        self.start(name)

    def replace(self, name: str, overrides: dict) -> None:
        self.overrides[_robot_id(name)].update(overrides)
        self.restart(name)

    # what world_service.WORLD_FAULTS acts on, as the world service's own
    def set_alive(self, rid: str, alive: bool, cause: str) -> None:
        self.world.set_alive(rid, alive)

    def body_event(self, name: str, rid: str, cause: str, params: dict | None = None) -> None:
        pass  # no events in-process

    def impair(self, ctl) -> None:
        """An ImpairmentControl to every engine, as the monitor's goes to every process."""
        self.rules_in_force.apply(ctl.op, ctl.rules, ctl.tick)
        self.world_engine.apply(ctl.op, ctl.rules, ctl.tick)
        for r in self.robots.values():
            r.engine.apply(ctl.op, ctl.rules, ctl.tick)

    def apply(self, f: dict, t: int) -> None:
        """One fault at the barrier of tick t, by its kind's entry in FAULT_HANDLERS. A fault that
        fails is not applied and not reported as applied (its undo, if any, is scheduled all the same)."""
        plan = self.schedule.plan(f, t)
        self.barrier = t
        failed = FAULT_HANDLERS[f["kind"]](self, plan, t)
        if failed:
            self.run.failed.append(dict(plan.fault, result="failed", detail=failed, moot=True))
        else:
            self.run.faults.append(plan.fault)

    def tick(self, t: int) -> Truth:
        """As the world service: the physics reaches t, then the barrier of t applies the faults
        due (a robot killed at t completed the push it ended in the step to t), then sensors out,
        the brains' answers, and what reaches the bodies for the step from t."""
        if t > 0:
            self.truth, self.sensors = self.world.step(dict(self.last_commands))
        due = self.schedule.due(t)
        for f in due:
            self.apply(f, t)
        if due:
            self.truth, self.sensors = self.world.observe()
        self.clock.on_tick(t)
        self.deliver_broadcasts(t)
        self.outbox = self.robots_act(t)
        self.last_commands = self.commands_due(t)
        return self.truth

    def deliver_broadcasts(self, t: int) -> None:
        """The previous tick's broadcasts (and delayed ones now due), in robot order."""
        for rid in self.order:
            r = self.robots.get(rid)
            if r is None:
                continue
            for msg in self.outbox:
                if msg.robot == rid or msg.tick < r.born:
                    continue
                # the message's own tick picks the rules in force for it, as the bus does: a rule
                # added at tick t does not touch a broadcast of t-1 delivered at t
                delays = r.engine.decide(f"robot/{msg.robot}", keys.activity(SIM_SWARM, msg.robot), msg.seq, t - 1,
                                         tick=msg.tick) if r.engine.active else [0.0]
                for d in delays:
                    if d <= 0:
                        r.pending.append(msg)
                    else:
                        heapq.heappush(r.delayed, ((t - 1) + max(1, round(d)), next(self.seq), msg))
            while r.delayed and r.delayed[0][0] <= t:
                r.pending.append(heapq.heappop(r.delayed)[2])

    def robots_act(self, t: int) -> list[Activity]:
        """Each running robot's brain on its sensors of tick t (if its sensors link delivers
        them); its command into its command link. The broadcasts sent, in robot order."""
        outbox = []
        for rid in self.order:
            r = self.robots.get(rid)
            if r is None or rid in self.paused_robots or rid not in self.sensors:
                continue
            for msg in r.pending:
                r.brain.on_activity(msg)
            r.pending.clear()
            r.handled = t
            r.sensors_link.arrive(self.sensors[rid])
            got = r.sensors_link.deliver(t)
            if got is None:  # nothing delivered this tick: the robot does not act (Command.skipped)
                self.run.ticks_without_sensors[rid] = self.run.ticks_without_sensors.get(rid, 0) + 1
                continue
            cmd, acts = r.brain.on_sensors(restamped(got, self.sensors[rid]))
            for a in acts:
                r.sent += 1  # the envelope a bus would give it: per-sender seq from 1
                a.src, a.seq = f"robot/{rid}", r.sent
                outbox.append(a)
            self.command_links[rid].arrive(cmd)
        return outbox

    def commands_due(self, t: int) -> dict[str, Command]:
        """What reaches the world for the step from t: each command link's delivery of tick t."""
        return deliver_all(self.command_links, t)


# --- what each fault kind means in-process: (sim, plan, tick) -> why it failed, or None -----------
# The body's side of a fault is the world service's own (world_service.WORLD_FAULTS, via _world),
# the process's side the supervisor's (deploy/_actions.CONTROLS on _Sim's brains); what is here
# is which of them each kind takes, and the impairment controls every process gets.
def _world(sim: _Sim, plan) -> None:
    """The fault's meaning to the world, as the world service applies it from the BarrierAck."""
    from world_service import WORLD_FAULTS

    f = plan.fault
    WORLD_FAULTS[f["kind"]](sim, f["target"], dict(f.get("params") or {}), f"fault {f['kind']}")


def _process(sim: _Sim, plan, t: int) -> str | None:
    """kill, stop, pause, resume, restart, replace, join: the supervisor's control carried out by
    its table (deploy/_actions.CONTROLS) on the brains, then the world's side; a resume's resync
    of the rules in force after it, as the monitor sends it. A moot control fails, changing nothing."""
    control = plan.process
    try:
        carry_out(sim, control.action, control.target, control.params)
    except MootControl as e:
        return f"{plan.fault['kind']}: {e}"
    _world(sim, plan)
    if plan.impairment is not None:
        sim.impair(plan.impairment)
    return None


def _body(sim: _Sim, plan, t: int) -> str | None:
    """degrade, restore: the world's alone."""
    _world(sim, plan)
    return None


def _link(sim: _Sim, plan, t: int) -> str | None:
    """loss, latency, partition, heal: the monitor's impairment control to every engine."""
    sim.impair(plan.impairment)
    return None


def _recorded_only(sim: _Sim, plan, t: int) -> str | None:
    """world-kill / monitor-kill have no in-process meaning, and a router fault takes no run
    time (a lockstep barrier holds through the outage, docs/architecture.md)."""
    return None


# every kind the scenario allows (swarm_bus.FAULT_KINDS), and restore (a degrade's undo)
FAULT_HANDLERS: dict[str, Callable[[_Sim, object, int], str | None]] = {
    "kill": _process, "stop": _process, "pause": _process, "resume": _process,
    "restart": _process, "replace": _process, "join": _process,
    "degrade": _body, "restore": _body,
    "loss": _link, "latency": _link, "partition": _link, "heal": _link,
    "world-kill": _recorded_only, "monitor-kill": _recorded_only, "router": _recorded_only,
}


def _robot_id(process: str) -> str:
    return process.removeprefix("robot/")


def simulate(scenario: Scenario, seed: int | None = None, ticks: int | None = None,
             progress: Callable[[int, int], None] | None = None, keep_truths: bool = True) -> SimRun:
    if scenario.external_ids:  # its body moves in the room or in another simulator, not here
        raise ScenarioError("robots[].external", f"{', '.join(scenario.external_ids)} have an external body: "
                            "a run with one is realtime with its driver (swarm up), never in-process")
    seed = scenario.seed if seed is None else int(seed)
    total = scenario.ticks if ticks is None else int(ticks)
    run = SimRun(scenario=scenario.name, seed=seed, ticks=total)
    sim = _Sim(scenario, seed, run)
    scorer = _scorer(scenario)
    for t in range(total):
        truth = sim.tick(t)
        scorer.update(truth)
        if keep_truths:
            run.truths.append(truth)
        run.activities.append(list(sim.outbox))
        if progress is not None:
            progress(t + 1, total)
    run.score = scorer.result()
    return run
