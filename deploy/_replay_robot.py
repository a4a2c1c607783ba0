"""`swarm replay-robot RUN --robot ID`: one robot's recorded decisions, replayed offline
through its brain, checked against what it really did.

A run recorded with ``monitor.record_io_every = 1`` holds every sensors message the
robot received and every command it sent, besides every teammate's broadcast (the
monitor hears them all, before any link impairment). The replay rebuilds the robot
as the process had it: a ``RobotBrain`` per incarnation (the incarnation is in the
high bits of its commands' seqs, the body and controller of a ``replace`` in the
fault records), on a SimClock at each tick, fed its recorded sensors for each tick it
answered, and before each tick the teammates' broadcasts that the lockstep delivery
rule hands it (robot_agent/_process.py, deploy/sim.py): those of earlier ticks, from
its own start or its last missed tick on, through an ImpairmentEngine with the rules
in force (the scenario's, then each applied link fault), latency counted in ticks.
In lockstep the brain is a pure function of those inputs, so it must give the very
same commands and broadcasts; the first difference is reported, field by field.

Not replayed: a realtime run (the agent's wall clock and arrival times are not
recorded: exit 2), sensor-timeout stops (none in a healthy lockstep run), and what
happened while the monitor was down (the replay stops at a gap in the trace).
"""

from __future__ import annotations

import heapq
import itertools
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import swarm_bus
from swarm_bus import Activity, Command, ImpairmentEngine, Scenario, Sensors, SimClock

SEQ_LOW = 0xFFFFFFFF  # a robot's seqs are (incarnation << 32) + n (robot_agent/_process.py)
COMMAND_FIELDS = ("robot", "tick", "speed", "turn_rate", "box_action")
ENVELOPE = ("v", "src", "seq", "k")


class ReplayError(ValueError):
    """The run cannot be replayed for this robot (the message says why)."""


@dataclass
class Divergence:
    tick: int
    incarnation: int
    what: str  # "command" or "broadcast"
    fields: dict[str, tuple[Any, Any]]  # field -> (recorded, replayed)

    def text(self) -> str:
        diffs = "; ".join(f"{k} recorded {_short(a)}, replayed {_short(b)}" for k, a, b in
                          ((k, *v) for k, v in self.fields.items()))
        return f"tick {self.tick} (incarnation {self.incarnation}), {self.what}: {diffs}"


@dataclass
class Replay:
    robot: str
    mode: str
    ticks: int = 0  # ticks whose sensors went through the brain
    commands_equal: int = 0
    broadcasts_recorded: int = 0
    broadcasts_equal: int = 0
    delivered: int = 0  # teammate broadcasts handed to the brain
    incarnations: list[dict] = field(default_factory=list)  # [{incarnation, first_tick, ticks}]
    divergence: Divergence | None = None
    stopped_at_gap: int | None = None  # the monitor was down after this tick

    @property
    def ok(self) -> bool:
        return self.divergence is None and self.ticks > 0

    def to_json(self) -> dict:
        out = {k: v for k, v in self.__dict__.items() if k != "divergence"}
        out["ok"] = self.ok
        out["divergence"] = None if self.divergence is None else {
            "tick": self.divergence.tick, "incarnation": self.divergence.incarnation, "what": self.divergence.what,
            "fields": {k: {"recorded": a, "replayed": b} for k, (a, b) in self.divergence.fields.items()}}
        return out


def _short(v: Any) -> str:
    text = json.dumps(v, default=str, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def _message(rec: dict):
    from monitor import message_from_record

    return message_from_record(rec)


def _differences(recorded: dict, replayed: dict, fields: Sequence[str] | None = None) -> dict[str, tuple[Any, Any]]:
    names = fields or sorted((set(recorded) | set(replayed)) - set(ENVELOPE))
    return {k: (recorded.get(k), replayed.get(k)) for k in names if recorded.get(k) != replayed.get(k)}


def replay_robot(scenario: Scenario, records: Sequence[dict], robot: str, *, impairments: bool = True) -> Replay:
    """Replay `robot` of a recorded lockstep run (`records`: its trace, in file order).
    `impairments=False` hands the brain every broadcast as sent, ignoring the link rules:
    an ablation (a run with loss or a partition then diverges)."""
    from robot_agent import RobotBrain

    _check_replayable(scenario, robot)
    io = _read_io(scenario, records, robot)
    out = Replay(robot=robot, mode=scenario.mode, stopped_at_gap=io.gap_after)
    if not io.handled:
        where = "before its gap" if io.gap_after is not None else "at all"
        raise ReplayError(f"the trace holds no command of {robot} ({where})")

    spec = scenario.robot(robot)
    clock = SimClock(scenario.tick_seconds)
    feed = _Feed(scenario, robot, io, impairments)
    brain = None
    incarnation = prev = None
    for inc, t, recorded in io.handled:
        feed.apply_faults_until(t)
        if inc != incarnation:  # a new process: a new brain, engine and clock of its own
            brain = RobotBrain(spec, scenario, clock, scenario.seed, inc, controller=feed.overrides.get("controller"),
                               body=feed.overrides.get("body"))
            feed.new_process()
            incarnation, prev = inc, None
            out.incarnations.append({"incarnation": inc, "first_tick": t, "ticks": 0})
        if prev is None or t > prev + 1:
            # its first tick, or it missed ticks (paused, or the world went on without it): it
            # hears nothing sent before this tick (robot_agent/_process.py, on_sensors)
            feed.deaf_until(t)
        msg = io.sensors.get(t)
        if msg is None:
            raise ReplayError(f"the trace holds {robot}'s command for tick {t} but not the sensors it answered")
        now = feed.heard_before(t)
        clock.on_tick(t)
        for a in now:
            if a.tick >= feed.deaf_before:
                brain.on_activity(a)
                out.delivered += 1
        command, broadcasts = brain.on_sensors(msg)
        out.ticks += 1
        out.incarnations[-1]["ticks"] += 1
        prev = t
        out.divergence = _compare(out, t, inc, recorded, command, io.own_broadcasts.get((inc, t), []), broadcasts)
        if out.divergence is not None:
            return out
    return out


def _check_replayable(scenario: Scenario, robot: str) -> None:
    """ReplayError unless the run is lockstep and recorded every tick of `robot`'s inputs and outputs."""
    if robot not in scenario.robot_ids:
        raise ReplayError(f"robot {robot!r} is not in the run's scenario (robots: {', '.join(scenario.robot_ids)})")
    if scenario.mode != "lockstep":
        raise ReplayError("an exact replay needs a lockstep run: in realtime the agent's wall clock and the "
                          "arrival times of its inputs are not recorded")
    every = int(scenario.monitor.get("record_io_every", 0))
    only = scenario.monitor.get("record_io_robots") or scenario.robot_ids
    if every != 1 or robot not in only:
        why = ("the run did not record robots' sensors and commands" if every == 0 else
               f"the run recorded every {every}th tick only" if every != 1 else
               f"the run recorded the sensors and commands of {', '.join(only)} only")
        raise ReplayError(f"{why}; a replay needs every tick of {robot}: run it with [monitor] record_io_every = 1")


@dataclass
class _RecordedIO:
    """What the trace holds of one robot's inputs and outputs, up to its first gap."""
    sensors: dict[int, Sensors] = field(default_factory=dict)
    handled: list[tuple[int, int, Command]] = field(default_factory=list)  # (incarnation, tick, command) as sent
    own_broadcasts: dict[tuple[int, int], list[Activity]] = field(default_factory=dict)
    teammates: list[tuple[int, int, Activity, str]] = field(default_factory=list)  # (tick, order, broadcast, key)
    faults: list[dict] = field(default_factory=list)
    gap_after: int | None = None


def _read_io(scenario: Scenario, records: Sequence[dict], robot: str) -> _RecordedIO:
    io = _RecordedIO()
    seen_commands: set[tuple[int, int]] = set()
    for i, rec in enumerate(records):
        kind = rec.get("rec")
        if kind == "gap":
            io.gap_after = int(rec.get("after_tick", -1))
            break  # what the robot heard while nobody recorded is unknown: stop here
        if kind == "fault":
            entry = rec.get("fault") or {}
            if entry.get("result", "ok") == "ok":
                io.faults.append(entry)
            continue
        if kind not in ("sensors", "command", "activity"):
            continue
        msg = _message(rec)
        if kind == "sensors" and isinstance(msg, Sensors) and msg.robot == robot:
            io.sensors.setdefault(msg.tick, msg)  # a world resumed from its checkpoint repeats a tick
        elif kind == "command" and isinstance(msg, Command) and msg.robot == robot:
            inc = msg.seq >> 32
            if (inc, msg.tick) not in seen_commands:  # a repeated tick is answered with the same command again
                seen_commands.add((inc, msg.tick))
                io.handled.append((inc, msg.tick, msg))
        elif kind == "activity" and isinstance(msg, Activity):
            if msg.robot == robot:
                io.own_broadcasts.setdefault((msg.incarnation, msg.tick), []).append(msg)
            elif msg.robot in scenario.robot_ids:
                io.teammates.append((msg.tick, i, msg, str(rec.get("key", ""))))
    io.teammates.sort(key=lambda x: (x[0], x[1]))
    return io


class _Feed:
    """The teammates' broadcasts the replayed robot hears before each tick, by the lockstep
    delivery rule, through the link rules in force (the scenario's, then each applied fault)."""

    def __init__(self, scenario: Scenario, robot: str, io: _RecordedIO, impairments: bool):
        from monitor import FaultSchedule

        self.robot, self.seed, self.io, self.impairments = robot, scenario.seed, io, impairments
        self.planner = FaultSchedule(scenario.robot_ids, scenario.mode, [], bodies=list(scenario.bodies),
                                     rules=scenario.bus["impairments"])
        self.in_force = ImpairmentEngine(f"robot/{robot}", seed=self.seed, lockstep=True,
                                         rules=list(scenario.bus["impairments"]))
        self.engine: ImpairmentEngine | None = None
        self.overrides: dict[str, str] = {}  # body and controller of the robot's latest restart with params
        self.order = itertools.count()
        self.deaf_before = 0
        self.delayed: list = []  # (due tick, order, broadcast)
        self.fi = self.ti = 0

    def apply_faults_until(self, t: int) -> None:
        faults = self.io.faults
        while self.fi < len(faults) and int(faults[self.fi].get("tick", -1)) <= t:
            f = faults[self.fi]
            self.fi += 1
            plan = self.planner.plan(dict(f, params=dict(f.get("params") or {})), int(f.get("tick", 0)))
            if plan.impairment is not None:
                ctl = plan.impairment
                self.in_force.apply(ctl.op, ctl.rules, ctl.tick)
                if self.engine is not None:
                    self.engine.apply(ctl.op, ctl.rules, ctl.tick)
            params = f.get("params") or {}
            if f.get("kind") in ("restart", "replace") and f.get("target") == self.robot and params:
                # the supervisor's rule: a restart with params replaces the overrides it keeps
                self.overrides = {k: str(params[k]) for k in ("body", "controller") if k in params}

    def new_process(self) -> None:
        self.engine = ImpairmentEngine(f"robot/{self.robot}", seed=self.seed, lockstep=True, rules=self.in_force.rules)
        self.delayed.clear()

    def deaf_until(self, t: int) -> None:
        self.deaf_before = t
        self.delayed.clear()

    def heard_before(self, t: int) -> list[Activity]:
        now: list[Activity] = []
        teammates = self.io.teammates
        while self.ti < len(teammates) and teammates[self.ti][0] < t:
            a_tick, _, a, key = teammates[self.ti]
            self.ti += 1
            if a_tick < self.deaf_before:
                continue  # sent before this process could hear it
            delays = (self.engine.decide(a.src, key, a.seq & SEQ_LOW, a_tick, tick=a_tick)
                      if self.impairments and self.engine.active else [0.0])
            for d in delays:
                if d <= 0:
                    now.append(a)
                else:
                    heapq.heappush(self.delayed, (a_tick + max(1, round(d)), next(self.order), a))
        while self.delayed and self.delayed[0][0] <= t:  # after the immediate ones, as the bus releases them
            now.append(heapq.heappop(self.delayed)[2])
        return now


def _compare(out: Replay, t: int, inc: int, recorded: Command, command: Command, expected: list[Activity],
             broadcasts: list[Activity]) -> Divergence | None:
    """The first difference of tick t's replayed command and broadcasts from the recorded ones (counted in out)."""
    diff = _differences(recorded.to_fields(), command.to_fields(), COMMAND_FIELDS)
    if diff:
        return Divergence(t, inc, "command", diff)
    out.commands_equal += 1
    out.broadcasts_recorded += len(expected)
    for i in range(max(len(expected), len(broadcasts))):
        rec_f = expected[i].to_fields() if i < len(expected) else {"(none)": True}
        rep_f = broadcasts[i].to_fields() if i < len(broadcasts) else {"(none)": True}
        diff = _differences(rec_f, rep_f)
        if diff:
            return Divergence(t, inc, "broadcast", diff)
        out.broadcasts_equal += 1
    return None


def summary(rep: Replay, run: str) -> str:
    incs = ", ".join(f"{i['incarnation']} from tick {i['first_tick']} ({i['ticks']} ticks)" for i in rep.incarnations)
    head = (f"replay-robot {rep.robot} of {run}: {rep.ticks} ticks through its brain, incarnation {incs}; "
            f"{rep.delivered} teammate broadcasts delivered")
    lines = [head, f"  commands equal: {rep.commands_equal}; broadcasts equal: {rep.broadcasts_equal}"
                   f"/{rep.broadcasts_recorded}"]
    if rep.stopped_at_gap is not None:
        lines.append(f"  stopped at the trace's gap after tick {rep.stopped_at_gap} (the monitor was down)")
    if rep.divergence is not None:
        lines.append(f"  first divergence: {rep.divergence.text()}")
    else:
        lines.append("  the brain reproduces every recorded command and broadcast")
    return "\n".join(lines)


def _add_replay_robot(sub) -> None:
    ap = sub.add_parser("replay-robot", description=(
        "Feed one robot's recorded sensors (and its teammates' broadcasts, by the lockstep delivery rule) through its "
        "brain offline, and check that it reproduces the recorded commands and broadcasts."))
    ap.add_argument("run", help="a run folder (scenario.json and trace.rec) recorded with [monitor] record_io_every = 1")
    ap.add_argument("--robot", required=True, help="the robot id")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.set_defaults(func=replay_main)


VERBS = {"replay-robot": _add_replay_robot}


def replay_main(args) -> int:
    from monitor import scan

    run = Path(args.run)
    if not (run / "trace.rec").is_file() or not (run / "scenario.json").is_file():
        print(f"swarm replay-robot: {run}: not a run folder (needs scenario.json and trace.rec)", file=sys.stderr)
        return 2
    try:
        scenario = swarm_bus.load_scenario(run / "scenario.json")
        res = scan(run / "trace.rec")
        rep = replay_robot(scenario, res.records, args.robot)
    except (swarm_bus.ScenarioError, ReplayError) as e:
        print(f"swarm replay-robot: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(rep.to_json(), default=str))
    else:
        print(summary(rep, str(run)))
    return 0 if rep.ok else 1
