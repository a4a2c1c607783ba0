"""The rules between a scenario's tables: what the Structs of swarm_bus._schema cannot say
about one table alone (a fault naming a robot, a start pose inside the arena, a controller's
params against the schema it declares, what the wire could not carry). ``check_rules`` runs
them on a converted ScenarioFile; ``check_fault`` / ``parse_fault`` on one fault, the same pass
for a scenario's [[faults]] and a fault requested at run time (monitor/_faults).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import msgspec

from . import _impairment
from . import _messages as wire
from . import _plugins
from . import _schema as S
from ._explain import ScenarioError, allowed, checked_convert, path_text, steps_of

NO_ROBOTS = "no robots at all; give at least one [[robots]] group with count >= 1 or ids"


def _robot_list(where: str, spec: Any, robot_ids: list[str], allow_all: bool = True) -> list[str]:
    items = [s.strip() for s in spec.split(",") if s.strip()] if isinstance(spec, str) else list(spec)
    if not items and not allow_all:
        raise ScenarioError(where, f"needs at least one robot id; robots are: {', '.join(robot_ids)}")
    known = set(robot_ids)
    out = []
    for it in items:
        rid = it[len("robot/"):] if it.startswith("robot/") else it
        if rid not in known:
            raise ScenarioError(where, f"unknown robot {it!r}; robots are: {', '.join(robot_ids)}")
        out.append(rid)
    return out


def _check_policy(where: str, policy: str) -> None:
    if policy and not Path(policy).is_file():
        raise ScenarioError(where, f"policy file {policy!r} does not exist (paths are relative to {Path.cwd()})")


def _check_controller(where: str, name: str) -> type:
    try:
        return _plugins.controller_params_schema(name)
    except KeyError:
        raise ScenarioError(where, f"unknown controller {name!r}; allowed values are {allowed(_plugins.controller_names())}, "
                                   f"or a 'package.module:factory'") from None
    except _plugins.PluginError as e:
        raise ScenarioError(where, str(e)) from None
    except (ImportError, AttributeError, TypeError) as e:
        raise ScenarioError(where, f"controller {name!r}: its parameter schema cannot be loaded: {e}") from None


def _convert_params(where: list, kind: str, name: str, params: dict, schema: type) -> None:
    """A plugin's parameters against its schema; the error names the field and the plugin."""
    try:
        checked_convert(params, schema, where)
    except ScenarioError as e:
        raise ScenarioError(e.field, f"{str(e).split(': ', 1)[1]} (a parameter of {kind} {name!r})") from None


def _check_params(where: list, controller: str, params: dict, policy: str = "") -> None:
    schema = _check_controller(path_text(where[:-1] + ["controller"]) if where[-1] == "controller_params" else path_text(where), controller)
    _convert_params(where, "controller", controller, params, schema)
    given = params.get("policy")
    if isinstance(given, str):
        _check_policy(path_text(where + ["policy"]), given)
    if policy and "policy" not in {f.name for f in msgspec.structs.fields(schema)}:
        raise ScenarioError(path_text(where[:-1] + ["policy"]), f"controller {controller!r} reads no policy file "
                            f"(its parameters have no 'policy'), got {policy!r}")


def _mission_of(where: str, controller: str, mission: str) -> str:
    """The mission a group runs: its own `mission`, else the one its controller names."""
    if mission:
        return mission
    try:
        return _plugins.load("controller", controller).mission
    except _plugins.PluginError:  # declared in-process only (register_controller_params)
        return _plugins.DEFAULT_MISSION


def _check_mission(where: list, controller: str, mission: str, params: dict) -> None:
    name = _mission_of(path_text(where + ["controller"]), controller, mission)
    field_name = path_text(where + ["mission"]) if mission else path_text(where + ["controller"])
    try:
        plugin = _plugins.load("mission", name)
    except _plugins.PluginError as e:
        said = "" if mission else f" (the mission controller {controller!r} runs in)"
        raise ScenarioError(field_name, f"{e}{said}") from None
    _convert_params(where + ["mission_params"], "mission", name, params, plugin.params)


def check_rules(spec: S.ScenarioFile) -> None:
    """Every rule between the tables of a converted scenario file; ScenarioError names the field."""
    bodies = set(S.DEFAULT_BODIES) | set(spec.bodies)
    for name, params in spec.controllers.items():  # before the groups, so an error names the table it is in
        _check_controller(f"controllers.{name}", name)
        _check_params(["controllers", name], name, params)
    robot_ids = _check_groups(spec, bodies)
    _check_run(spec, robot_ids)
    _check_faults(spec, robot_ids, bodies)


def _group_ids(i: int, g: Any) -> list[str]:
    """A group's robot ids, each within the wire's id length."""
    if g.ids:
        return list(g.ids)
    longest = f"{g.name}{max(g.count - 1, 0)}"
    if len(longest) > S.ID_LENGTH:
        raise ScenarioError(f"robots[{i}].name", f"robot ids {g.name}0..{longest} would be longer than the "
                            f"{S.ID_LENGTH} characters the wire allows")
    return [f"{g.name}{j}" for j in range(g.count)]


def _check_groups(spec: S.ScenarioFile, bodies: set[str]) -> list[str]:
    """robots: at least one, ids unique, each group's settings; the robot ids in order."""
    robot_ids: list[str] = []
    seen: dict[str, int] = {}
    for i, g in enumerate(spec.robots):
        ids = _group_ids(i, g)
        for rid in ids:
            if rid in seen:
                raise ScenarioError(f"robots[{i}].ids" if g.ids else f"robots[{i}].name",
                                    f"robot id {rid!r} is used twice (also in robots[{seen[rid]}])")
            seen[rid] = i
        robot_ids.extend(ids)
        _check_group(spec, i, g, len(ids), bodies)
    if not robot_ids:
        raise ScenarioError("robots", NO_ROBOTS)
    if len(robot_ids) > S.MAX_ROBOTS:
        raise ScenarioError("robots", f"{len(robot_ids)} robots; a Sensors message can list at most {S.MAX_ROBOTS}")
    return robot_ids


def _check_group(spec: S.ScenarioFile, i: int, g: Any, n: int, bodies: set[str]) -> None:
    world = spec.world
    if g.body not in bodies:
        raise ScenarioError(f"robots[{i}].body", f"unknown body {g.body!r}; allowed values are {allowed(sorted(bodies))}")
    _check_controller(f"robots[{i}].controller", g.controller)
    _check_policy(f"robots[{i}].policy", g.policy)
    merged = {**spec.controllers.get(g.controller, {}), **g.controller_params}
    _check_params([f"robots[{i}]", "controller_params"], g.controller, merged, g.policy)
    _check_mission([f"robots[{i}]"], g.controller, g.mission, g.mission_params)
    if len(g.start) > n:
        raise ScenarioError(f"robots[{i}].start", f"{len(g.start)} start poses for {n} robots")
    for j, pose in enumerate(g.start):
        if math.hypot(pose[0], pose[1]) > world.arena_radius:
            raise ScenarioError(f"robots[{i}].start[{j}]", f"[{pose[0]:g}, {pose[1]:g}] is outside the arena "
                                f"(a disc of radius {world.arena_radius:g} around the origin)")
    if g.external and (spec.mode != "realtime" or world.kind != "cmommt"):
        raise ScenarioError(f"robots[{i}].external", "an external body runs on its own time and in the CMOMMT "
                            "world: allowed with mode = \"realtime\" and world.kind = \"cmommt\" only")
    mn = g.alliance.min_delay if g.alliance.min_delay is not msgspec.UNSET else spec.alliance.min_delay
    mx = g.alliance.max_delay if g.alliance.max_delay is not msgspec.UNSET else spec.alliance.max_delay
    if mn > mx:
        raise ScenarioError(f"robots[{i}].alliance.min_delay", f"{mn:g} is above max_delay {mx:g}; allowed: 0 to max_delay")


def _check_run(spec: S.ScenarioFile, robot_ids: list[str]) -> None:
    """The run as a whole: its clock, arena, links, messages and hosts."""
    world = spec.world
    if spec.alliance.min_delay > spec.alliance.max_delay:
        raise ScenarioError("alliance.min_delay", f"{spec.alliance.min_delay:g} is above max_delay "
                            f"{spec.alliance.max_delay:g}; allowed: 0 to max_delay")
    # the run clock must stay on the wire: Sensors.time = tick x tick_seconds
    if spec.ticks * spec.tick_seconds > S.MAX_TIME:
        raise ScenarioError("ticks", f"{spec.ticks} ticks of {spec.tick_seconds:g} s reach {spec.ticks * spec.tick_seconds:g} s "
                            f"of run clock; the wire carries at most {S.MAX_TIME:g} s")
    for name, body in spec.bodies.items():
        if body.sensing_range > S.MAX_SENSING_RANGE:  # pragma: no cover (the Struct bounds it)
            raise ScenarioError(f"bodies.{name}.sensing_range", "beyond the wire's limit")
    for i, obstacle in enumerate(world.obstacles):
        if math.hypot(obstacle.x, obstacle.y) > world.arena_radius + obstacle.radius:
            raise ScenarioError(f"world.obstacles[{i}]", f"({obstacle.x:g}, {obstacle.y:g}) lies outside the arena "
                                f"(radius {world.arena_radius:g})")
    try:
        _impairment.validate_rules([msgspec.to_builtins(r) for r in spec.bus.impairments])
    except ValueError as e:  # what the Struct lets through, the engine refuses: say so here, not in a process
        raise ScenarioError("bus.impairments", str(e)) from None
    _check_payload(spec, robot_ids)
    for j, rid in enumerate(spec.monitor.record_io_robots):
        _robot_list(f"monitor.record_io_robots[{j}]", [rid], robot_ids)
    _check_hosts(spec)


def _check_faults(spec: S.ScenarioFile, robot_ids: list[str], bodies: set[str]) -> None:
    joined: dict[str, int] = {}
    for i, f in enumerate(spec.faults):
        check_fault(f"faults[{i}]", f, robot_ids, bodies, spec.ticks, spec.controllers)
        if f.__struct_config__.tag == "router" and spec.mode == "lockstep":
            # the world holds the barrier while the monitor waits for the supervisor's report
            # (up to fault_timeout + restart_after): it must not give up on it first
            wait = spec.monitor.fault_timeout + f.params.restart_after
            if wait >= spec.monitor.barrier_timeout:
                raise ScenarioError(f"faults[{i}].params.restart_after", f"{f.params.restart_after:g} s plus "
                                    f"monitor.fault_timeout {spec.monitor.fault_timeout:g} s reach "
                                    f"monitor.barrier_timeout {spec.monitor.barrier_timeout:g} s; a lockstep barrier "
                                    "holds through the outage, so allowed: restart_after < barrier_timeout - fault_timeout")
        if f.__struct_config__.tag == "join":
            rid = _robot_list(f"faults[{i}].target", f.target, robot_ids)[0]
            if rid in joined:
                raise ScenarioError(f"faults[{i}].target", f"robot {rid!r} joins twice (also in faults[{joined[rid]}])")
            joined[rid] = i


def host_placement(hosts: dict, groups: dict[str, list[str]], where: str = "hosts") -> dict[str, str]:
    """Process name -> host from the [hosts] tables (`hosts`: name -> {"run": [entries]};
    `groups`: group name -> its robot ids). Raises ScenarioError naming the entry that is
    unknown, ambiguous or places a process on a second host."""
    robot_ids = [r for ids in groups.values() for r in ids]
    known = set(robot_ids)
    out: dict[str, str] = {}
    first: dict[str, str] = {}  # process -> the entry path that placed it
    for host, table in hosts.items():
        for j, entry in enumerate(table["run"]):
            path = f"{where}.{host}.run[{j}]"
            name = entry[len("robot/"):] if entry.startswith("robot/") else entry
            if entry in ("world", "monitor"):
                procs = [entry]
            elif name in groups and name in known and not entry.startswith("robot/"):
                raise ScenarioError(path, f"{entry!r} is both a group and a robot id; write robot/{name} for the robot")
            elif name in groups and not entry.startswith("robot/"):
                procs = [f"robot/{r}" for r in groups[name]]
            elif name in known:
                procs = [f"robot/{name}"]
            else:
                raise ScenarioError(path, f"{entry!r} is not a group, a robot id, world or monitor; groups are: "
                                    f"{', '.join(groups)}; robots are: {', '.join(robot_ids)}")
            for proc in procs:
                if proc in out:
                    other = out[proc]
                    also = "twice on this host" if other == host else f"on two hosts, {other} and {host}"
                    raise ScenarioError(path, f"{proc} is placed {also} (also by {first[proc]})")
                out[proc] = host
                first[proc] = path
    return out


def _check_hosts(spec: S.ScenarioFile) -> None:
    groups: dict[str, list[str]] = {}
    for g in spec.robots:
        ids = list(g.ids) or [f"{g.name}{j}" for j in range(g.count)]
        groups.setdefault(g.name, []).extend(ids)
    host_placement(msgspec.to_builtins(spec.hosts), groups)


def _check_payload(spec: S.ScenarioFile, robot_ids: list[str]) -> None:
    """The largest Truth and Sensors the run can make (every target, every robot, every one
    in view) must fit under the receivers' payload cap, or each would be dropped unread."""
    n, m = spec.world.targets, len(robot_ids)
    far = float(S.MAX_ARENA_RADIUS)
    truth = wire.Truth(tick=spec.ticks, time=spec.ticks * spec.tick_seconds, robot_ids=robot_ids,
                       poses=[[far, far, 3.0]] * m, alive=[True] * m, targets=[[far, far]] * n,
                       observing=[[] for _ in range(m)])
    longest = max(robot_ids, key=len)
    sensors = wire.Sensors(robot=longest, tick=spec.ticks, time=spec.ticks * spec.tick_seconds, pose=[far, far, 3.0],
                           sensing_range=spec.world.sensing_range, targets=[[far, far]] * n,
                           robots=[[far, far]] * (m - 1), activity_seqs={r: 2**40 for r in robot_ids})
    for what, msg in (("Truth", truth), ("Sensors", sensors)):
        size = len(wire.encode(msg, src="world", seq=2**40))
        if size > S.MAX_PAYLOAD:
            raise ScenarioError("world.targets" if n * 19 > S.MAX_PAYLOAD / 2 else "robots",
                                f"{n} targets and {m} robots make a {what} message of {size} bytes; the wire's "
                                f"payload cap is {S.MAX_PAYLOAD} bytes")


def check_fault(where: str, f: Any, robot_ids: list[str], bodies: set[str], ticks: int | None = None,
                controllers: dict | None = None) -> None:
    """The rules one typed fault (S.AnyFault) cannot state alone: the robots it names exist, it
    falls inside the run (when `ticks` is known), what its params name is known. The same pass
    for a scenario's [[faults]] and for a fault requested at run time (monitor/_faults)."""
    kind = f.__struct_config__.tag
    spec_row = S.FAULT_KINDS_SPEC[kind]
    if ticks is not None and f.at >= ticks:
        raise ScenarioError(f"{where}.at", f"{f.at:g} is not before the end of the run; allowed: 0 <= at < ticks ({ticks})")
    p = f.params
    unset = msgspec.UNSET
    if kind == "join" and f.target not in robot_ids:
        raise ScenarioError(f"{where}.target", f"join needs a robot id declared in [[robots]], got {f.target!r}; "
                            f"robots are: {', '.join(robot_ids)}")
    if spec_row.target == "robot":
        ids = _robot_list(f"{where}.target", f.target, robot_ids, allow_all=False)
        if len(ids) != 1:
            raise ScenarioError(f"{where}.target", f"{kind} takes exactly one robot id, got {len(ids)}")
    elif spec_row.target == "robots":
        _robot_list(f"{where}.target", f.target, robot_ids)
        if p.dst is not unset:
            _robot_list(f"{where}.params.dst", p.dst, robot_ids)
    elif spec_row.target != "none":  # a service: world, monitor, router
        if f.target not in ("", spec_row.target):
            raise ScenarioError(f"{where}.target", f"{f.target!r} is not allowed; allowed values are '', {spec_row.target!r}")
    elif f.target:
        raise ScenarioError(f"{where}.target", f"{kind} takes no target (its params say what it applies to)")
    if kind == "replace":
        if p.body is unset and p.controller is unset:
            raise ScenarioError(f"{where}.params", "replace needs a body and/or a controller")
        if p.body is not unset and p.body not in bodies:
            raise ScenarioError(f"{where}.params.body", f"unknown body {p.body!r}; allowed values are {allowed(sorted(bodies))}")
        if p.controller is not unset:
            _check_controller(f"{where}.params.controller", p.controller)
            _check_params([where, "params"], p.controller, dict((controllers or {}).get(p.controller, {})))
        if p.policy is not unset:
            _check_policy(f"{where}.params.policy", p.policy)
    elif kind == "loss" and p.probability is unset and p.burst is unset:
        raise ScenarioError(f"{where}.params", "loss needs probability (0 to 1) and/or burst")
    elif kind == "latency":
        jitter = 0.0 if p.jitter is unset else p.jitter
        if p.latency + jitter > S.MAX_DELAY:
            raise ScenarioError(f"{where}.params.latency", f"latency + jitter = {p.latency + jitter:g} is beyond the "
                                f"wire limit {S.MAX_DELAY:g} (ticks in lockstep, seconds in realtime)")
    elif kind == "partition":
        members: dict[str, int] = {}
        for gi, group in enumerate(p.groups):
            for rid in _robot_list(f"{where}.params.groups[{gi}]", group, robot_ids, allow_all=False):
                if rid in members:
                    raise ScenarioError(f"{where}.params.groups[{gi}]", f"robot {rid!r} is in two groups "
                                        f"(also in groups[{members[rid]}])")
                members[rid] = gi
        if len(p.groups) == 1 and len(members) == len(robot_ids):
            raise ScenarioError(f"{where}.params.groups", "a single group holding every robot partitions nothing")
    elif kind == "degrade" and not msgspec.to_builtins(p):
        names = ", ".join(x.name for x in msgspec.structs.fields(p))
        raise ScenarioError(f"{where}.params", f"degrade needs at least one of: {names}")


def parse_fault(raw: Any, robot_ids: list[str], where: str = "fault", bodies: set[str] | None = None,
                ticks: int | None = None, controllers: dict | None = None) -> Any:
    """One fault table (a scenario entry or a run-time request's fields) as its typed Struct,
    checked by the schema and then by check_fault; ScenarioError names the field."""
    prefix = steps_of("." + where) if where else []
    f = checked_convert(raw, S.AnyFault, prefix)
    check_fault(where, f, robot_ids, set(S.DEFAULT_BODIES) if bodies is None else set(bodies), ticks, controllers)
    return f


