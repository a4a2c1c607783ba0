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
  undoing fault.

Same (scenario, seed) -> identical SimRun.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field
from typing import Callable

from swarm_bus import Activity, Command, ImpairmentEngine, Scenario, ScenarioError, SimClock, TickLink, Truth, restamped
from swarm_bus import keys

SIM_SWARM = "sim"
SIGNAL_KINDS = ("kill", "stop", "pause", "resume")  # faults that signal a running process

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
        self.paused = False
        self.handled = born - 1  # the latest tick its brain handled
        self.sent = 0
        self.pending: list[Activity] = []  # due for delivery at the robot's next handled tick


def simulate(scenario: Scenario, seed: int | None = None, ticks: int | None = None,
             progress: Callable[[int, int], None] | None = None, keep_truths: bool = True) -> SimRun:
    from monitor import FaultSchedule
    from robot_agent import RobotBrain
    from world_service import make_world

    if scenario.external_ids:  # its body moves in the room or in another simulator, not here
        raise ScenarioError("robots[].external", f"{', '.join(scenario.external_ids)} have an external body: "
                            "a run with one is realtime with its driver (swarm up), never in-process")
    seed = scenario.seed if seed is None else int(seed)
    total = scenario.ticks if ticks is None else int(ticks)
    specs = {r.id: r for r in scenario.robots}
    order = list(scenario.robot_ids)
    clock = SimClock(scenario.tick_seconds)
    world = make_world(scenario)
    truth, sensors = world.reset(seed)
    # rules in force (scenario's plus link faults so far): a restarted robot starts with them
    rules_in_force = ImpairmentEngine("sim", seed=seed, lockstep=True, rules=list(scenario.bus["impairments"]))
    # the world's own engine: what it receives (commands) fares by the rules whose dst is the world;
    # its links outlive a robot's process, as the world service's do (a delayed command still lands)
    world_engine = ImpairmentEngine("world", seed=seed, lockstep=True, rules=list(scenario.bus["impairments"]))
    command_links = {rid: TickLink(world_engine, f"robot/{rid}", keys.command(SIM_SWARM, rid)) for rid in order}
    seq = itertools.count()
    incarnation = {rid: 0 for rid in order}
    overrides: dict[str, dict] = {rid: {} for rid in order}  # body/controller after a replace
    robots: dict[str, _Robot] = {}
    started: set[str] = set()  # robots that have had a process

    def start(rid: str, born: int = 0) -> None:
        started.add(rid)
        ov = overrides[rid]
        brain = RobotBrain(specs[rid], scenario, clock, seed, incarnation[rid], controller=ov.get("controller"),
                           body=ov.get("body"))
        engine = ImpairmentEngine(f"robot/{rid}", seed=seed, lockstep=True, rules=rules_in_force.rules)
        robots[rid] = _Robot(brain, engine, born)

    for rid in order:
        if rid in sensors:
            start(rid)

    # The monitor's own schedule and planner: the same undo faults, idents and link rules
    # as a multi-process run.
    schedule = FaultSchedule(order, "lockstep", scenario.faults, bodies=list(scenario.bodies),
                             rules=scenario.bus["impairments"])

    def apply(f: dict, t: int) -> None:
        plan = schedule.plan(f, t)
        kind, target = f["kind"], f.get("target", "")
        params = dict(f.get("params") or {})
        if kind in SIGNAL_KINDS and target not in robots:
            # the supervisor cannot signal a process that is not running: the fault fails, is not
            # applied and not reported as applied (its undo, if any, is scheduled all the same)
            run.failed.append(dict(plan.fault, result="failed", detail=f"{kind}: robot/{target} is not running", moot=True))
            return
        if kind in ("kill", "stop"):
            world.set_alive(target, False)
            robots.pop(target, None)
        elif kind == "join":  # incarnation 0, born at this barrier (the supervisor's first start)
            if target in robots:  # the supervisor does not start a process that is running
                run.failed.append(dict(plan.fault, result="failed", detail=f"join: robot/{target} is already running",
                                       moot=True))
                return
            if target in started:  # it ran and was killed: a start is its next incarnation
                incarnation[target] += 1
            world.set_alive(target, True)
            start(target, t)
        elif kind in ("restart", "replace"):
            if kind == "replace":
                if "body" in params:
                    world.replace_body(target, params["body"])
                    overrides[target]["body"] = params["body"]
                if "controller" in params:
                    overrides[target]["controller"] = params["controller"]
            old = robots.pop(target, None)  # a fresh process, whether or not the old one was running
            if old is not None and not old.paused:
                # the old process's token goes: the world service forgets its body's last command (a
                # paused one's loss is its lease's, and is not taken: world_service apply_pending)
                world.drop_command(target)
            if target in started:  # a robot that never had a process (a join not yet due) starts as
                incarnation[target] += 1  # incarnation 0, the supervisor's first start
            world.set_alive(target, True)
            start(target, t)
        elif kind in ("pause", "resume"):
            r = robots.get(target)
            if r is not None:
                r.paused = kind == "pause"
                if kind == "resume" and t > r.handled + 1:
                    # It missed ticks: it hears nothing sent from its last handled tick on (the
                    # process drops it: whether a SIGSTOPped process still gets it depends on
                    # whether its lease ran out, a race on wall time; robot_agent/_process.py).
                    r.born = t
                    r.pending.clear()
                    r.delayed.clear()
        elif kind == "degrade":
            world.degrade(target, params)
        elif kind == "restore":
            world.restore(target)
        if plan.impairment is not None:
            ctl = plan.impairment
            rules_in_force.apply(ctl.op, ctl.rules, ctl.tick)
            world_engine.apply(ctl.op, ctl.rules, ctl.tick)
            for r in robots.values():
                r.engine.apply(ctl.op, ctl.rules, ctl.tick)
        # world-kill / monitor-kill have no in-process meaning, and a router fault takes no run
        # time (a lockstep barrier holds through the outage, docs/architecture.md): recorded only
        run.faults.append(plan.fault)

    run = SimRun(scenario=scenario.name, seed=seed, ticks=total)
    scorer = _scorer(scenario)
    last_commands: dict[str, Command] = {}
    outbox: list[Activity] = []  # broadcasts of the previous tick, in robot order
    for t in range(total):
        if t > 0:
            truth, sensors = world.step({rid: c for rid, c in last_commands.items()})
        # As the world service: the physics reaches t, then the barrier of t applies the faults
        # due (a robot killed at t completed the push it ended in the step to t), then sensors.
        due = schedule.due(t)
        for f in due:
            apply(f, t)
        if due:
            truth, sensors = world.observe()
        clock.on_tick(t)
        # deliver the previous tick's broadcasts (and delayed ones now due), in robot order
        for rid in order:
            r = robots.get(rid)
            if r is None:
                continue
            for msg in outbox:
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
                        heapq.heappush(r.delayed, ((t - 1) + max(1, round(d)), next(seq), msg))
            while r.delayed and r.delayed[0][0] <= t:
                r.pending.append(heapq.heappop(r.delayed)[2])
        outbox = []
        for rid in order:
            r = robots.get(rid)
            if r is None or r.paused or rid not in sensors:
                continue
            for msg in r.pending:
                r.brain.on_activity(msg)
            r.pending.clear()
            r.handled = t
            r.sensors_link.arrive(sensors[rid])
            got = r.sensors_link.deliver(t)
            if got is None:  # nothing delivered this tick: the robot does not act (Command.skipped)
                run.ticks_without_sensors[rid] = run.ticks_without_sensors.get(rid, 0) + 1
                continue
            cmd, acts = r.brain.on_sensors(restamped(got, sensors[rid]))
            for a in acts:
                r.sent += 1  # the envelope a bus would give it: per-sender seq from 1
                a.src, a.seq = f"robot/{rid}", r.sent
                outbox.append(a)
            command_links[rid].arrive(cmd)
        # what reaches the world for the step from t: each command link's delivery of tick t
        last_commands = {}
        for rid, link in command_links.items():
            if link.in_flight:
                c = link.deliver(t)
                if c is not None:
                    last_commands[rid] = c
        scorer.update(truth)
        if keep_truths:
            run.truths.append(truth)
        run.activities.append(list(outbox))
        if progress is not None:
            progress(t + 1, total)
    run.score = scorer.result()
    return run
