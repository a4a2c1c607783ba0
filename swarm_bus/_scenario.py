"""Scenario files: one TOML file describes a whole swarm, like a compose file.

Every process reads the same file (``--scenario FILE``), so the schema lives in
the shared wire package (swarm_bus._schema: msgspec Structs). ``load_scenario``
checks the whole file in one pass before anything starts, the same pass in the
launcher, ``swarm sim`` and every process:

1. the Structs: types, ranges, choices, unknown keys, per fault kind its params;
2. the rules between tables (swarm_bus._rules.check_rules): faults name known robots and fall
   inside the run, ids are unique, start poses lie in the arena, controller
   params match the schema their controller declares, policy files exist,
   min_delay <= max_delay, and what the wire format could not carry.

A mistake raises :class:`ScenarioError`, whose ``field`` is the path
(``faults[2].params.probability``) and whose message says what is allowed.
The resolved :class:`Scenario` keeps plain dicts (``scenario.world["targets"]``),
with every default filled in; defaults are the fixed CMOMMT parameters of docs/parameters.md.
"""

from __future__ import annotations

import copy
import json
import tomllib
from dataclasses import dataclass, field
from importlib import metadata, resources
from pathlib import Path
from typing import Any

import msgspec

from . import _plugins
from . import _schema as S
from ._explain import ScenarioError, checked_convert
from ._overrides import parse_set, set_path
from ._rules import NO_ROBOTS, check_rules, host_placement

# Shipped scenarios, found by name ("cmommt-paper"): package data of the package that ships them,
# named by an entry point of SCENARIO_GROUP as "package:folder" (ours: deploy's scenarios) and read
# with importlib.resources, so that this package names none above it. SCENARIO_DIRS: added in-process.
SCENARIO_GROUP = "alliance_swarm.scenarios"
SCENARIO_DIRS: list = []
_entry_point_dirs: dict[bool, list] = {}
CONTROLLERS = tuple(_plugins.SHIPPED["controller"])  # the shipped ones; _plugins.controller_names() lists every installed plugin
DEFAULT_BODIES = S.DEFAULT_BODIES
SECTIONS = ("world", "bodies", "robots", "alliance", "controllers", "bus", "monitor", "faults", "hosts")


# --- the resolved scenario ---------------------------------------------------------------------------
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
    mission: str = ""  # the group's; "" = the one the controller names (robot_agent.make_mission)
    mission_params: dict = field(default_factory=dict)
    external: bool = False  # its body is outside the world: its driver reports its pose (docs/porting.md)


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
    spec: Any = field(default=None, repr=False)  # the typed swarm_bus._schema.ScenarioFile
    hosts: dict = field(default_factory=dict)  # [hosts.NAME]: {"run": [...]} per host

    @property
    def placement(self) -> dict[str, str]:
        """Process name ('robot/r3', 'world', 'monitor') -> the host [hosts] puts it on; a
        process missing here runs where `swarm up` runs."""
        return host_placement(self.hosts, {g["name"]: group_ids(g) for g in self.groups})

    def processes_on(self, host: str) -> list[str]:
        """The processes [hosts] places on `host`, in the scenario's order (world, monitor, robots)."""
        where = self.placement
        names = ["world", "monitor"] + [f"robot/{r}" for r in self.robot_ids]
        return [n for n in names if where.get(n) == host]

    @property
    def robots(self) -> list[RobotSpec]:
        out = []
        for g in self.groups:
            for i, rid in enumerate(group_ids(g)):
                body = self.bodies[g["body"]]
                ctrl = dict(self.controllers.get(g["controller"], {}))
                ctrl.update(g["controller_params"])
                alli = dict(self.alliance)
                alli.update(g["alliance"])
                start = g["start"][i] if i < len(g["start"]) else None
                out.append(RobotSpec(rid, g["name"], g["body"], body, g["controller"], ctrl, alli, g["policy"], start, g["box_end"],
                                     g["mission"], dict(g["mission_params"]), bool(g.get("external", False))))
        return out

    @property
    def external_ids(self) -> list[str]:
        """Robots whose body is outside the world (robots[].external): the world places them."""
        return [rid for g in self.groups if g.get("external") for rid in group_ids(g)]

    @property
    def robot_ids(self) -> list[str]:
        """PettingZoo's possible_agents: every robot that may ever run (fixed)."""
        return [rid for g in self.groups for rid in group_ids(g)]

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
        """A copy with fields changed ('world.targets', 'ticks', 'robots[0].count'; '__' for '.' in a
        keyword: robots__0__count), re-validated."""
        raw = copy.deepcopy(self.raw)
        for dotted, value in changes.items():
            set_path(raw, dotted.replace("__", "."), value)
        return parse_scenario(raw, self.source)

    def scaled(self, group: str, count: int) -> "Scenario":
        raw = copy.deepcopy(self.raw)
        for g in raw.get("robots", []):
            if isinstance(g, dict) and g.get("name", "robot") == group:
                g["count"] = count
                g.pop("ids", None)
                return parse_scenario(raw, self.source)
        names = ", ".join(str(g.get("name", "robot")) for g in raw.get("robots", []) if isinstance(g, dict))
        raise ScenarioError("robots", f"no group named {group!r} to scale; groups: {names}")


def group_ids(group: dict) -> list[str]:
    return list(group["ids"]) or [f"{group['name']}{i}" for i in range(group["count"])]


# --- overrides: --set K=V (one path syntax, swarm_bus._overrides) ---------------------------------
def apply_sets(scenario: Scenario, items: list[str]) -> Scenario:
    """The scenario with every FIELD=VALUE of `items` applied, validated once at the end."""
    raw = copy.deepcopy(scenario.raw)
    for item in items:
        key, value = parse_set(item)
        set_path(raw, key, value)
    return parse_scenario(raw, scenario.source)


# --- parsing --------------------------------------------------------------------------------------
def validate(raw: Any) -> S.ScenarioFile:
    """The whole check (Structs, then the rules between tables); the typed file, or ScenarioError."""
    if not isinstance(raw, dict):
        raise ScenarioError("(top)", f"expected a table, got {type(raw).__name__}")
    raw = dict(raw)
    bodies = raw.get("bodies")
    if isinstance(bodies, dict):
        # built-in body types are merged under the file's; name the body in any error
        merged = {}
        for name, params in bodies.items():
            checked_convert(name, S.Chunk, ["bodies", name])
            if not isinstance(params, dict):
                raise ScenarioError(f"bodies.{name}", f"expected a table, got {type(params).__name__}")
            merged[name] = {**DEFAULT_BODIES.get(name, {}), **params}
            checked_convert(merged[name], S.Body, ["bodies", name])
        raw["bodies"] = merged
    hosts = raw.get("hosts")
    if isinstance(hosts, dict):  # a host name is a key chunk (its node's principal and keys): name the host
        for name, table in hosts.items():
            checked_convert(name, S.Chunk, ["hosts", name])
            checked_convert(table, S.Host, ["hosts", name])  # msgspec would say hosts[...] of an error inside
    controllers = raw.get("controllers")
    if isinstance(controllers, dict):
        for name, params in controllers.items():
            if not isinstance(params, dict):
                raise ScenarioError(f"controllers.{name}", f"expected a table of parameters, got {type(params).__name__}")
    try:
        spec = checked_convert(raw, S.ScenarioFile)
    except ScenarioError as e:
        if e.field == "robots" and e.message.startswith("expected a list of at least"):
            raise ScenarioError("robots", NO_ROBOTS) from None
        raise
    check_rules(spec)
    return spec


def parse_scenario(raw: dict, source: str = "") -> Scenario:
    raw = copy.deepcopy(raw)
    spec = validate(raw)
    plain = msgspec.to_builtins(spec)
    bodies = {name: msgspec.to_builtins(msgspec.convert(dict(params), S.Body)) for name, params in DEFAULT_BODIES.items()}
    bodies.update(plain["bodies"])
    for b in bodies.values():
        if b["sensing_range"] < 0:
            b["sensing_range"] = plain["world"]["sensing_range"]
    groups = []
    for g in plain["robots"]:
        if g["ids"]:
            g["count"] = len(g["ids"])
        groups.append(g)
    faults = []
    for f in plain["faults"]:
        faults.append({"at": f["at"], "kind": f["kind"], "target": f["target"], "duration": f.get("duration", 0.0),
                       "params": f["params"]})
    return Scenario(raw=raw, name=spec.name, mode=spec.mode, ticks=spec.ticks, seed=spec.seed,
                    tick_seconds=spec.tick_seconds, world=plain["world"], bodies=bodies, groups=groups,
                    alliance=plain["alliance"], controllers={k: dict(v) for k, v in plain["controllers"].items()},
                    bus=plain["bus"], monitor=plain["monitor"], faults=faults, source=source, spec=spec,
                    hosts=plain["hosts"])


def add_scenario_dir(folder: Any) -> None:
    """Shipped scenarios by name from `folder` too (a Path or an importlib.resources Traversable)."""
    if all(str(d) != str(folder) for d in SCENARIO_DIRS):
        SCENARIO_DIRS.append(folder)


def _named_dirs(everyone: bool) -> list:
    """The folders SCENARIO_GROUP names: our distribution's (one metadata file to read), or every
    installed distribution's (a scan of all metadata, done only when ours do not have the name)."""
    if everyone not in _entry_point_dirs:
        try:
            eps = list(metadata.entry_points(group=SCENARIO_GROUP)) if everyone else \
                [ep for ep in metadata.distribution(_plugins.OWN_DISTRIBUTION).entry_points if ep.group == SCENARIO_GROUP]
        except metadata.PackageNotFoundError:  # a checkout never installed: what SCENARIO_DIRS holds
            eps = []
        dirs = []
        for ep in eps:
            try:
                dirs.append(resources.files(ep.module) / ep.attr)
            except (ImportError, TypeError):  # a package gone, or a value without ":folder": ships nothing
                continue
        _entry_point_dirs[everyone] = dirs
    return _entry_point_dirs[everyone]


def scenario_dirs(everyone: bool = True) -> list:
    """Where shipped scenarios are looked for by name: SCENARIO_DIRS, then the entry points' folders."""
    out = list(SCENARIO_DIRS)
    for d in _named_dirs(everyone):
        if all(str(d) != str(o) for o in out):
            out.append(d)
    return out


def shipped_scenarios() -> list[str]:
    return sorted({p.name.removesuffix(".toml") for d in scenario_dirs() if d.is_dir()
                   for p in d.iterdir() if p.name.endswith(".toml")})


def find_scenario(name_or_path: str | Path) -> Path:
    """A file path, or the name of a shipped scenario ('cmommt-paper')."""
    p = Path(name_or_path)
    if p.exists():
        return p
    name = str(name_or_path)
    if "/" not in name and not name.startswith("."):
        for everyone in (False, True):
            for d in scenario_dirs(everyone):
                q = d / f"{name.removesuffix('.toml')}.toml"
                if q.is_file():
                    return q
    raise ScenarioError("(file)", f"no scenario file {name!r}; shipped scenarios: {', '.join(shipped_scenarios())}")


def load_scenario(path: str | Path) -> Scenario:
    """A scenario file (.toml, or the .json a run folder holds), or a shipped scenario's name."""
    path = find_scenario(path)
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


def scenario_digest(scenario: Scenario) -> str:
    """Identifies a run's scenario (seed, ticks and every table): the world's checkpoint and the
    monitor's trace carry it, and neither resumes a file of another."""
    import hashlib

    return hashlib.sha256(json.dumps(scenario.raw, sort_keys=True, default=str).encode()).hexdigest()


def dump_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write the scenario's raw tables as JSON (what every child process of a run reads)."""
    Path(path).write_text(json.dumps(scenario.raw, indent=2, sort_keys=True))


def scenario_json_schema(problems: list | None = None) -> dict:
    """The JSON Schema of scenario files; installed plugins that cannot be loaded are left
    out (the validator refuses them too), their errors appended to `problems`."""
    from ._json_schema import scenario_json_schema as build

    return build(problems)
