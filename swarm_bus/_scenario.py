"""Scenario files: one TOML file describes a whole swarm, like a compose file.

Every process reads the same file (``--scenario FILE``), so the schema lives in
the shared wire package. ``load_scenario`` validates the whole file before
anything starts: an unknown key, a wrong type or a value out of range raises
:class:`ScenarioError` naming the field and what is allowed.

Sections: top level (name, mode, ticks, seed, tick_seconds), [world],
[bodies.NAME], [[robots]] groups, [alliance], [controllers.NAME], [bus],
[monitor], [[faults]]. Defaults are the fixed CMOMMT parameters of DESIGN.md.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any


class ScenarioError(ValueError):
    """A bad scenario: names the field and the allowed values."""

    def __init__(self, field: str, message: str):
        super().__init__(f"scenario field {field!r}: {message}")
        self.field = field


# --- field specs -----------------------------------------------------------
@dataclass(frozen=True)
class F:
    """One field: its type, default, allowed values or range."""

    type: type | tuple
    default: Any = None
    choices: tuple | None = None
    lo: float | None = None
    hi: float | None = None
    help: str = ""

    def check(self, path: str, value: Any) -> Any:
        types = self.type if isinstance(self.type, tuple) else (self.type,)
        if float in types and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in types:
            raise ScenarioError(path, f"expected {_tname(types)}, got a boolean")
        if not isinstance(value, types):
            raise ScenarioError(path, f"expected {_tname(types)}, got {type(value).__name__} {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ScenarioError(path, f"{value} is not a finite number")
        if self.choices is not None and value not in self.choices:
            allowed = ", ".join(repr(c) for c in self.choices)
            raise ScenarioError(path, f"{value!r} is not allowed; allowed values are {allowed}")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if self.lo is not None and value < self.lo:
                raise ScenarioError(path, f"{value} is below the minimum {self.lo}{_range(self)}")
            if self.hi is not None and value > self.hi:
                raise ScenarioError(path, f"{value} is above the maximum {self.hi}{_range(self)}")
        return value


def _tname(types: tuple) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "a boolean", list: "a list", dict: "a table"}
    return " or ".join(names.get(t, t.__name__) for t in types)


def _range(f: F) -> str:
    lo = "-inf" if f.lo is None else f.lo
    hi = "inf" if f.hi is None else f.hi
    return f" (allowed: {lo} to {hi})"


NUM = (float,)
CONTROLLERS = ("a-cmommt", "local", "local-blind", "random", "fixed", "lazyq", "vqql", "boxpush")

TOP = {
    "name": F(str, "unnamed"),
    "description": F(str, ""),
    "mode": F(str, "lockstep", ("lockstep", "realtime")),
    "ticks": F(int, 1000, lo=1, hi=10_000_000),
    "seed": F(int, 0, lo=0, hi=2**63 - 1),
    "tick_seconds": F(NUM, 0.1, lo=1e-4, hi=60, help="run-clock seconds per tick (lockstep: simulated; realtime: wall period)"),
}

WORLD = {
    "kind": F(str, "cmommt", ("cmommt", "boxpush")),
    "arena_radius": F(NUM, 5000.0, lo=1.0),
    "sensing_range": F(NUM, 1000.0, lo=0.0),
    "targets": F(int, 10, lo=0, hi=100_000),
    "target_speed": F(NUM, 20.0, lo=0.0),
    "target_motion": F(str, "random", ("random", "linear", "evasive")),
    "heading_change_probability": F(NUM, 0.05, lo=0.0, hi=1.0),
    "evasion_range": F(NUM, 1000.0, lo=0.0),
    "obstacles": F(list, []),  # [{x, y, radius}]
    "sensor_noise_range": F(NUM, 0.0, lo=0.0, help="std of range noise, distance units"),
    "sensor_noise_bearing": F(NUM, 0.0, lo=0.0, help="std of bearing noise, radians"),
    "sensor_miss_probability": F(NUM, 0.0, lo=0.0, hi=1.0),
    "odometry_noise": F(NUM, 0.0, lo=0.0, help="std of the position a robot believes, distance units"),
    "lockstep_deadline": F(NUM, 2.0, lo=0.001, hi=3600, help="wall seconds the world waits for a tick's commands"),
    "on_missing_command": F(str, "hold", ("hold", "stop")),
    "realtime_hz": F(NUM, 10.0, lo=0.01, hi=1000),
    "start_timeout": F(NUM, 60.0, lo=0.0, help="wall seconds the world waits for the expected robots before tick 0"),
    # box pushing (kind = "boxpush")
    "box_length": F(NUM, 100.0, lo=0.0),
    "box_misalignment_limit": F(NUM, 20.0, lo=0.0),
    "box_goal": F(NUM, 1000.0, lo=0.0, help="progress at which the box has crossed the room"),
}

BODY = {
    "max_speed": F(NUM, 40.0, lo=0.0, help="distance per tick"),
    "max_turn_rate": F(NUM, math.pi, lo=0.0, help="radians per tick"),
    "push_strength": F(NUM, 1.0, lo=0.0, help="box displacement per second of pushing"),
    "push_duration": F(NUM, 2.0, lo=0.0, help="seconds one push lasts"),
    "can_switch_ends": F(bool, True),
    "travel_time": F(NUM, 5.0, lo=0.0, help="seconds to move from one box end to the other"),
    "sensing_range": F(NUM, -1.0, help="-1 = the world's sensing range"),
    "sensor_noise_range": F(NUM, -1.0, lo=-1.0, help="std of range noise; -1 = the world's"),
    "sensor_miss_probability": F(NUM, -1.0, lo=-1.0, hi=1.0, help="-1 = the world's"),
}

# Built-in body types; a scenario's [bodies.NAME] adds or overrides.
DEFAULT_BODIES = {
    "cmommt": {},
    "r2": {"push_strength": 1.0, "push_duration": 2.0, "can_switch_ends": True, "travel_time": 5.0},
    "genghis": {"max_speed": 10.0, "push_strength": 0.4, "push_duration": 5.0, "can_switch_ends": False, "travel_time": 0.0},
}

GROUP = {
    "name": F(str, "robot"),
    "count": F(int, 1, lo=0, hi=10_000),
    "ids": F(list, []),
    "body": F(str, "cmommt"),
    "controller": F(str, "a-cmommt", CONTROLLERS),
    "policy": F(str, "", help="file of a learned policy (lazyq, vqql)"),
    "start": F(list, [], help="start poses [[x, y, heading], ...]; default uniform in the disc from the seed"),
    "box_end": F(str, "none", ("left", "right", "none"), help="box pushing: the end the robot starts at"),
    "alliance": F(dict, {}),  # per-group overrides of [alliance]
    "controller_params": F(dict, {}),  # per-group overrides of [controllers.NAME]
}

ALLIANCE = {
    "tau": F(NUM, 3.0, lo=0.0, help="seconds of silence before a teammate is presumed dead"),
    "rho": F(NUM, 1.0, lo=1e-6, help="activity broadcasts per second"),
    "theta": F(NUM, 1.0, lo=1e-9, help="activation threshold"),
    "mu": F(int, 10, lo=1, hi=10_000, help="trials kept per robot and task"),
    "strategy": F(str, "III", ("I", "II", "III")),
    "phase": F(str, "adaptive", ("active", "adaptive", "none"), help="none = plain ALLIANCE, no learning"),
    "min_delay": F(NUM, 1.0, lo=0.0),
    "max_delay": F(NUM, 10.0, lo=0.0),
    "boredom_rate": F(NUM, 0.0, lo=0.0),
    "boredom_threshold": F(NUM, 1e9, lo=0.0),
    "lambda_factor": F(NUM, 3.0, lo=0.0, help="lambda = lambda_factor x own task_time"),
    "initial_task_time": F(NUM, 5.0, lo=0.0, help="task_time before any trial, seconds"),
    "fixed_delta_fast": F(NUM, 0.0, lo=0.0, help="plain ALLIANCE: impatience rate per second (0 = theta/min_delay)"),
    "fixed_delta_slow": F(NUM, 0.0, lo=0.0, help="plain ALLIANCE: slow impatience rate per second"),
    "random_increment_period": F(NUM, 0.0, lo=0.0, help="active learning: seconds per theta*U(0,1) increment (0 = 1/rho)"),
    "fixed_psi": F(NUM, 0.0, lo=0.0, help="plain ALLIANCE: seconds active before yielding (0 = initial_task_time)"),
    "fixed_lambda": F(NUM, 0.0, lo=0.0, help="plain ALLIANCE: seconds active before giving up (0 = lambda_factor x initial_task_time)"),
    "sensor_timeout": F(NUM, 1.0, lo=0.0, help="seconds without a sensor message before the robot stops"),
    "liveness": F(str, "tau", ("tau", "gossip"), help="presumed dead: tau = the seed's rule (not heard by this robot "
                  "within tau); gossip = not heard by anyone within tau (broadcasts carry last-heard ticks)"),
    "learn_teammates": F(bool, True, help="ablation: false = teammates' trials are not learned (each keeps initial_task_time)"),
}

BUS = {
    "lease_ms": F(int, 1000, lo=100, hi=600_000),
    "impairments": F(list, [], help="rules, see docs/protocol.md"),
    "router": F(bool, False),
}

MONITOR = {
    "fsync_interval": F(NUM, 1.0, lo=0.0, hi=60.0),
    "plots": F(bool, True),
    "barrier_timeout": F(NUM, 30.0, lo=0.0, help="wall seconds the world waits for the monitor at a barrier; "
                         "longer than fault_timeout, because a restart applied at a barrier can take seconds to "
                         "show liveliness on a loaded machine. The world waits only while the monitor is alive, "
                         "so a dead monitor costs nothing"),
    "fault_timeout": F(NUM, 10.0, lo=0.0, hi=3600, help="wall seconds the monitor waits for the supervisor's report on a process fault"),
    "status_interval": F(NUM, 0.5, lo=0.01, hi=60, help="wall seconds between MonitorStatus messages"),
}

FAULT = {
    "at": F(NUM, None, lo=0.0, help="tick (lockstep) or tick of the realtime run"),
    "kind": F(str, None, ("kill", "stop", "pause", "resume", "restart", "replace", "loss", "latency",
                          "partition", "heal", "degrade", "world-kill", "monitor-kill", "join")),
    "target": F(str, ""),
    "duration": F(NUM, 0.0, lo=0.0),
    "params": F(dict, {}),
}


def _check_table(path: str, raw: Any, spec: dict[str, F], extra_ok: bool = False) -> dict:
    if not isinstance(raw, dict):
        raise ScenarioError(path or "(top)", f"expected a table, got {type(raw).__name__}")
    out = {}
    for k, v in raw.items():
        p = f"{path}.{k}" if path else k
        if k not in spec:
            if extra_ok:
                out[k] = v
                continue
            allowed = ", ".join(sorted(spec))
            raise ScenarioError(p, f"unknown key; allowed keys here are: {allowed}")
        out[k] = spec[k].check(p, v)
    for k, f in spec.items():
        if k not in out:
            if f.default is None:
                p = f"{path}.{k}" if path else k
                raise ScenarioError(p, "is required")
            out[k] = copy.deepcopy(f.default)
    return out


@dataclass
class RobotSpec:
    """One robot as it will run: the group's settings resolved."""

    id: str
    group: str
    body: str
    body_params: dict
    controller: str
    controller_params: dict
    alliance: dict
    policy: str
    start: list | None
    box_end: str


@dataclass
class Scenario:
    raw: dict
    name: str
    mode: str
    ticks: int
    seed: int
    tick_seconds: float
    world: dict
    bodies: dict
    groups: list
    alliance: dict
    controllers: dict
    bus: dict
    monitor: dict
    faults: list
    source: str = ""

    @property
    def robots(self) -> list[RobotSpec]:
        out = []
        for g in self.groups:
            ids = g["ids"] or [f"{g['name']}{i}" for i in range(g["count"])]
            for i, rid in enumerate(ids):
                body = self.bodies[g["body"]]
                ctrl = dict(self.controllers.get(g["controller"], {}))
                ctrl.update(g["controller_params"])
                alli = dict(self.alliance)
                alli.update(g["alliance"])
                start = g["start"][i] if i < len(g["start"]) else None
                out.append(RobotSpec(rid, g["name"], g["body"], body, g["controller"], ctrl, alli, g["policy"], start, g["box_end"]))
        return out

    @property
    def robot_ids(self) -> list[str]:
        """PettingZoo's possible_agents: every robot that may ever run (fixed)."""
        return [r.id for r in self.robots]

    @property
    def joining_ids(self) -> list[str]:
        """Robots a ``join`` fault starts later: not running (not among the agents) at tick 0."""
        joins = {f["target"] for f in self.faults if f["kind"] == "join"}
        return [rid for rid in self.robot_ids if rid in joins]

    @property
    def robot_ids_at_start(self) -> list[str]:
        """PettingZoo's agents at reset: every robot but the ones a join fault starts later."""
        later = set(self.joining_ids)
        return [rid for rid in self.robot_ids if rid not in later]

    def robot(self, robot_id: str) -> RobotSpec:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise KeyError(f"robot {robot_id!r} is not in scenario {self.name!r} (robots: {', '.join(self.robot_ids)})")

    def with_overrides(self, **changes: Any) -> "Scenario":
        """A copy with top-level or dotted fields changed ('world.targets', 'ticks'), re-validated."""
        raw = copy.deepcopy(self.raw)
        for dotted, value in changes.items():
            parts = dotted.replace("__", ".").split(".")
            node = raw
            for p in parts[:-1]:
                node = node.setdefault(p, {})
            node[parts[-1]] = value
        return parse_scenario(raw, self.source)

    def scaled(self, group: str, count: int) -> "Scenario":
        raw = copy.deepcopy(self.raw)
        for g in raw.get("robots", []):
            if g.get("name", "robot") == group:
                g["count"] = count
                g.pop("ids", None)
                return parse_scenario(raw, self.source)
        names = ", ".join(g.get("name", "robot") for g in raw.get("robots", []))
        raise ScenarioError("robots", f"no group named {group!r} to scale; groups: {names}")


def parse_scenario(raw: dict, source: str = "") -> Scenario:
    raw = copy.deepcopy(raw)
    sections = {"world", "bodies", "robots", "alliance", "controllers", "bus", "monitor", "faults"}
    top = _check_table("", {k: v for k, v in raw.items() if k not in sections}, TOP)
    world = _check_table("world", raw.get("world", {}), WORLD)
    bodies = {name: _check_table(f"bodies.{name}", dict(params), BODY) for name, params in DEFAULT_BODIES.items()}
    raw_bodies = raw.get("bodies", {})
    if not isinstance(raw_bodies, dict):
        raise ScenarioError("bodies", "expected a table of body types")
    for name, params in raw_bodies.items():
        merged = dict(DEFAULT_BODIES.get(name, {}))
        if not isinstance(params, dict):
            raise ScenarioError(f"bodies.{name}", "expected a table")
        merged.update(params)
        bodies[name] = _check_table(f"bodies.{name}", merged, BODY)
    for name, b in bodies.items():
        if b["sensing_range"] < 0:
            b["sensing_range"] = world["sensing_range"]
    alliance = _check_table("alliance", raw.get("alliance", {}), ALLIANCE)
    controllers = raw.get("controllers", {})
    if not isinstance(controllers, dict):
        raise ScenarioError("controllers", "expected a table of controller parameter tables")
    for name, params in controllers.items():
        if name not in CONTROLLERS:
            raise ScenarioError(f"controllers.{name}", f"unknown controller; allowed: {', '.join(CONTROLLERS)}")
        if not isinstance(params, dict):
            raise ScenarioError(f"controllers.{name}", "expected a table")
    groups_raw = raw.get("robots", [{"name": "robot", "count": 10}] if "robots" not in raw else [])
    if not isinstance(groups_raw, list) or not groups_raw:
        raise ScenarioError("robots", "expected one or more [[robots]] groups")
    groups = []
    seen_ids: set[str] = set()
    for i, g in enumerate(groups_raw):
        g = _check_table(f"robots[{i}]", g, GROUP)
        if g["body"] not in bodies:
            raise ScenarioError(f"robots[{i}].body", f"unknown body {g['body']!r}; allowed: {', '.join(sorted(bodies))}")
        for key in ("alliance",):
            _check_table(f"robots[{i}].alliance", {k: v for k, v in g[key].items()}, {k: F(f.type, 0, f.choices, f.lo, f.hi) for k, f in ALLIANCE.items()})
        ids = g["ids"] or [f"{g['name']}{j}" for j in range(g["count"])]
        if g["ids"]:
            g["count"] = len(ids)
        for rid in ids:
            if not isinstance(rid, str) or not rid or not all(c.isalnum() or c in "_-" for c in rid):
                raise ScenarioError(f"robots[{i}].ids", f"robot id {rid!r} must match [A-Za-z0-9_-]+")
            if rid in seen_ids:
                raise ScenarioError(f"robots[{i}].ids", f"robot id {rid!r} is used twice")
            seen_ids.add(rid)
        for j, pose in enumerate(g["start"]):
            if not (isinstance(pose, list) and len(pose) in (2, 3) and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in pose)):
                raise ScenarioError(f"robots[{i}].start[{j}]", "expected [x, y] or [x, y, heading]")
        groups.append(g)
    bus = _check_table("bus", raw.get("bus", {}), BUS)
    monitor = _check_table("monitor", raw.get("monitor", {}), MONITOR)
    faults_raw = raw.get("faults", [])
    if not isinstance(faults_raw, list):
        raise ScenarioError("faults", "expected a list of [[faults]] tables")
    faults = [_check_table(f"faults[{i}]", f, FAULT) for i, f in enumerate(faults_raw)]
    joined: set[str] = set()
    for i, f in enumerate(faults):
        if f["at"] > top["ticks"]:
            raise ScenarioError(f"faults[{i}].at", f"{f['at']} is after the end of the run (ticks = {top['ticks']})")
        if f["kind"] == "join":
            if f["target"] not in seen_ids:
                raise ScenarioError(f"faults[{i}].target", f"join needs a robot id declared in [[robots]], got {f['target']!r}")
            if f["target"] in joined:
                raise ScenarioError(f"faults[{i}].target", f"robot {f['target']!r} joins twice")
            joined.add(f["target"])
    for i, o in enumerate(world["obstacles"]):
        if not (isinstance(o, dict) and set(o) == {"x", "y", "radius"}):
            raise ScenarioError(f"world.obstacles[{i}]", "expected a table with exactly x, y, radius")
    return Scenario(raw=raw, name=top["name"], mode=top["mode"], ticks=top["ticks"], seed=top["seed"],
                    tick_seconds=top["tick_seconds"], world=world, bodies=bodies, groups=groups, alliance=alliance,
                    controllers={k: dict(v) for k, v in controllers.items()}, bus=bus, monitor=monitor,
                    faults=faults, source=source)


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise ScenarioError("(file)", f"cannot read {path}: {e.strerror}") from None
    if path.suffix == ".json":
        # The launcher writes the resolved scenario (overrides applied) as JSON for its processes.
        try:
            raw = json.loads(text)
        except json.JSONDecodeError as e:
            raise ScenarioError("(file)", f"{path} is not valid JSON: {e}") from None
    else:
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise ScenarioError("(file)", f"{path} is not valid TOML: {e}") from None
    return parse_scenario(raw, str(path))


def dump_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write the scenario's raw tables as JSON (what every child process of a run reads)."""
    Path(path).write_text(json.dumps(scenario.raw, indent=2, sort_keys=True))
