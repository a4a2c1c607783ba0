"""The in-process runner: the world core and one RobotBrain per robot, no bus.

``simulate(scenario, seed)`` runs the same cores with the same message
objects and the same delivery rule as a multi-process lockstep run
(docs/architecture.md):

- a teammate's Activity broadcast of tick t is delivered to the others just
  before they handle tick t+1's sensors, in robot order, through a per-receiver
  ImpairmentEngine with the same rules (loss, latency in ticks, partitions);
- the scenario's fault schedule is applied at exactly tick ``at`` before that
  tick's sensors (the barrier): kill/stop -> body dead and brain dropped;
  restart -> a new brain (incarnation + 1), body alive; replace -> new body
  and a new brain with that body/controller; degrade/restore -> the world;
  pause/resume -> the brain skips ticks (the body holds its last command);
  loss/latency/partition/heal -> impairment rules; ``duration`` schedules the
  undoing fault.

Same (scenario, seed) -> identical SimRun.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field
from typing import Callable

from swarm_bus import Activity, Command, ImpairmentEngine, Scenario, SimClock, Truth
from swarm_bus import keys

SIM_SWARM = "sim"

UNDO = {"pause": "resume", "kill": "restart", "stop": "restart", "degrade": "restore",
        "loss": "heal", "latency": "heal", "partition": "heal"}


@dataclass
class SimRun:
    scenario: str
    seed: int
    ticks: int
    truths: list[Truth] = field(default_factory=list)
    activities: list[list[Activity]] = field(default_factory=list)  # per tick, in robot order
    faults: list[dict] = field(default_factory=list)  # as applied, with the tick
    score: dict = field(default_factory=dict)

    @property
    def observed_fraction(self) -> float:
        return float(self.score.get("observed_fraction", 0.0))


def _scorer(scenario: Scenario):
    """monitor.scoring.CmommtScorer (or BoxScorer): the same scoring as the monitor's."""
    from monitor.scoring import BoxScorer, CmommtScorer

    if scenario.world["kind"] == "boxpush":
        return BoxScorer(scenario.world["box_goal"], scenario.world["box_misalignment_limit"])
    return CmommtScorer(scenario.tick_seconds)


def fault_rules(fault: dict) -> list[dict]:
    """Impairment rules of a link fault (the in-process twin of the monitor's ImpairmentControl).

    loss/latency on targets "a,b": messages those robots send or receive; "" = all links.
    partition {groups: [[...], [...]], oneway}: the first group cannot hear the rest (and,
    unless oneway, the rest cannot hear the first)."""
    kind, params = fault["kind"], dict(fault.get("params") or {})
    rid = str(fault.get("rule_id") or f"fault-{fault.get('ident', 0)}-{kind}")
    targets = [f"robot/{t.strip()}" for t in str(fault.get("target", "")).split(",") if t.strip()]
    if kind in ("loss", "latency"):
        base = {k: params[k] for k in ("loss", "burst", "latency", "jitter", "duplicate") if k in params}
        if kind == "loss":
            base["loss"] = float(params.get("probability", params.get("loss", 0.0)))
        if not targets:
            return [{"id": rid, **base}]
        return [{"id": rid, "src": targets, **base}, {"id": rid, "dst": targets, **base}]
    if kind == "partition":
        groups = params.get("groups") or []
        if len(groups) < 2:
            return []
        first = [f"robot/{g}" for g in groups[0]]
        rest = [f"robot/{g}" for grp in groups[1:] for g in grp]
        rules = [{"id": rid, "src": rest, "dst": first, "block": True}]
        if not params.get("oneway", False):
            rules.append({"id": rid, "src": first, "dst": rest, "block": True})
        return rules
    return []


class _Robot:
    def __init__(self, brain, engine: ImpairmentEngine):
        self.brain = brain
        self.engine = engine
        self.delayed: list = []  # (due tick, order, Activity)
        self.paused = False
        self.sent = 0
        self.pending: list[Activity] = []  # due for delivery at the robot's next handled tick


def simulate(scenario: Scenario, seed: int | None = None, ticks: int | None = None,
             progress: Callable[[int, int], None] | None = None, keep_truths: bool = True) -> SimRun:
    from robot_agent import RobotBrain
    try:
        from world_service import make_world
    except ImportError:  # until world_service exports it
        from world_service._world import make_world

    seed = scenario.seed if seed is None else int(seed)
    total = scenario.ticks if ticks is None else int(ticks)
    specs = {r.id: r for r in scenario.robots}
    order = list(scenario.robot_ids)
    clock = SimClock(scenario.tick_seconds)
    world = make_world(scenario)
    truth, sensors = world.reset(seed)
    rules = list(scenario.bus["impairments"])
    seq = itertools.count()
    incarnation = {rid: 0 for rid in order}
    overrides: dict[str, dict] = {rid: {} for rid in order}  # body/controller after a replace
    robots: dict[str, _Robot] = {}

    def start(rid: str) -> None:
        ov = overrides[rid]
        brain = RobotBrain(specs[rid], scenario, clock, seed, incarnation[rid], controller=ov.get("controller"),
                           body=ov.get("body"))
        engine = ImpairmentEngine(f"robot/{rid}", seed=seed, lockstep=True, rules=list(rules))
        robots[rid] = _Robot(brain, engine)

    for rid in order:
        if rid in sensors:
            start(rid)

    schedule: list = []  # (tick, order, fault dict)
    for i, f in enumerate(scenario.faults):
        f = dict(f, ident=i + 1)
        at = int(round(f["at"]))
        heapq.heappush(schedule, (at, next(seq), f))
        if f["duration"] > 0 and f["kind"] in UNDO:
            undo = {"kind": UNDO[f["kind"]], "target": f["target"], "params": {}, "duration": 0.0, "ident": i + 1,
                    "rule_id": f"fault-{i + 1}-{f['kind']}", "undoes": f["kind"]}
            heapq.heappush(schedule, (at + int(round(f["duration"])), next(seq), undo))

    def apply(f: dict, t: int) -> None:
        kind, target = f["kind"], f.get("target", "")
        if kind in ("kill", "stop"):
            world.set_alive(target, False)
            robots.pop(target, None)
        elif kind == "restart":
            if target in robots:  # restart of a live robot: a fresh process
                robots.pop(target)
            incarnation[target] += 1
            world.set_alive(target, True)
            start(target)
        elif kind == "replace":
            p = f.get("params") or {}
            if "body" in p:
                world.replace_body(target, p["body"])
                overrides[target]["body"] = p["body"]
            if "controller" in p:
                overrides[target]["controller"] = p["controller"]
            robots.pop(target, None)
            incarnation[target] += 1
            world.set_alive(target, True)
            start(target)
        elif kind == "pause":
            if target in robots:
                robots[target].paused = True
        elif kind == "resume":
            if target in robots:
                robots[target].paused = False
        elif kind == "degrade":
            world.degrade(target, dict(f.get("params") or {}))
        elif kind == "restore":
            world.restore(target)
        elif kind in ("loss", "latency", "partition"):
            new = fault_rules(f)
            rules.extend(new)
            for r in robots.values():
                r.engine.apply("add", new)
        elif kind == "heal":
            rid = f.get("rule_id") or f.get("target", "")
            if rid:
                rules[:] = [r for r in rules if r.get("id") != rid]
                for r in robots.values():
                    r.engine.apply("remove", [{"id": rid}])
            else:
                rules.clear()
                for r in robots.values():
                    r.engine.apply("clear", [])
        # world-kill / monitor-kill have no in-process meaning: recorded, nothing to do
        run.faults.append({"tick": t, **{k: v for k, v in f.items() if k != "rule_id"}})

    run = SimRun(scenario=scenario.name, seed=seed, ticks=total)
    scorer = _scorer(scenario)
    last_commands: dict[str, Command] = {}
    outbox: list[Activity] = []  # broadcasts of the previous tick, in robot order
    for t in range(total):
        while schedule and schedule[0][0] <= t:
            apply(heapq.heappop(schedule)[2], t)
        if t > 0:
            truth, sensors = world.step({rid: c for rid, c in last_commands.items()})
        clock.on_tick(t)
        # deliver the previous tick's broadcasts (and delayed ones now due), in robot order
        for rid in order:
            r = robots.get(rid)
            if r is None:
                continue
            for msg in outbox:
                if msg.robot == rid:
                    continue
                delays = r.engine.decide(f"robot/{msg.robot}", keys.activity(SIM_SWARM, msg.robot), msg.seq, t - 1) \
                    if r.engine.active else [0.0]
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
            cmd, acts = r.brain.on_sensors(sensors[rid])
            for a in acts:
                r.sent += 1  # the envelope a bus would give it: per-sender seq from 1
                a.src, a.seq = f"robot/{rid}", r.sent
                outbox.append(a)
            last_commands[rid] = cmd
        for rid in list(last_commands):
            if rid not in robots:
                del last_commands[rid]
        scorer.update(truth)
        if keep_truths:
            run.truths.append(truth)
        run.activities.append(list(outbox))
        if progress is not None:
            progress(t + 1, total)
    run.score = scorer.result()
    return run
