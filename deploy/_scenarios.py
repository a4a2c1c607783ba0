"""Finding a scenario by path or by the name of a shipped one, and applying command-line overrides."""

from __future__ import annotations

import copy
import json
import re
from importlib import resources
from pathlib import Path

from swarm_bus import Scenario, ScenarioError, apply_sets, load_scenario, parse_scenario
from swarm_bus import add_scenario_dir, find_scenario, shipped_scenarios

# Our package data; every process finds it by our entry point (pyproject.toml), the launcher also
# from a checkout that was never pip-installed (no entry points there)
SCENARIO_DIR = resources.files("deploy") / "scenarios"
add_scenario_dir(SCENARIO_DIR)

# swarm demo: cmommt-paper with one robot killed at tick 300 and restarted at 600.
DEMO_BASE = "cmommt-paper"
DEMO_VICTIM = "r3"
DEMO_FAULTS = [
    {"at": 300, "kind": "kill", "target": DEMO_VICTIM},
    {"at": 600, "kind": "restart", "target": DEMO_VICTIM},
]


def shipped() -> list[str]:
    return shipped_scenarios()


def parse_scale(items: list[str]) -> list[tuple[str, int]]:
    out = []
    for item in items:
        m = re.fullmatch(r"([A-Za-z0-9_-]+)=(\d+)", item)
        if not m:
            raise ScenarioError("--scale", f"{item!r}: expected GROUP=N, e.g. r=20")
        out.append((m.group(1), int(m.group(2))))
    return out


def resolve(name_or_path: str | Scenario, *, scale: list[str] = (), seed: int | None = None, ticks: int | None = None,
            mode: str | None = None, sets: list[str] = (), dropped: list | None = None) -> Scenario:
    """Load and apply overrides (--set FIELD=VALUE first, then the named flags, which win);
    everything is validated again after each change. `dropped` gets the faults a shorter
    `ticks` leaves out (scheduled at or after its end)."""
    sc = name_or_path if isinstance(name_or_path, Scenario) else load_scenario(find_scenario(name_or_path))
    if sets:
        sc = apply_sets(sc, list(sets))
    for group, count in parse_scale(list(scale)):
        sc = sc.scaled(group, count)
    changes = {}
    if seed is not None:
        changes["seed"] = seed
    if ticks is not None:
        changes["ticks"] = ticks
    if mode is not None:
        changes["mode"] = mode
    if changes:
        if ticks is not None:
            # faults at or after the shortened end would be rejected; a shorter run simply does not reach them
            raw = copy.deepcopy(sc.raw)
            late = [f for f in raw.get("faults", [])
                    if isinstance(f, dict) and isinstance(f.get("at"), (int, float)) and f["at"] >= ticks]
            raw["faults"] = [f for f in raw.get("faults", []) if not any(f is g for g in late)]
            if dropped is not None:
                dropped.extend(late)
            # a robot whose join is dropped never joins: without its join it would run from tick 0
            sc = _without_robots(raw, sc.source, [f.get("target") for f in late if f.get("kind") == "join"])
        sc = sc.with_overrides(**changes)
    preflight(sc)
    return sc


def _without_robots(raw: dict, source, ids: list) -> Scenario:
    """The scenario with the robots `ids` taken out of their groups (an id of `ids = [...]`, or
    the last of a counted group); as it was when that leaves it invalid."""
    if not ids:
        return parse_scenario(raw, source)
    cut = copy.deepcopy(raw)
    groups = [g for g in cut.get("robots", []) if isinstance(g, dict)]
    for rid in ids:
        for g in groups:
            if isinstance(g.get("ids"), list) and g["ids"] and rid in g["ids"]:
                g["ids"] = [i for i in g["ids"] if i != rid]
                g["count"] = len(g["ids"])
                break
            if not g.get("ids") and isinstance(g.get("count"), int) and rid == f"{g.get('name', 'robot')}{g['count'] - 1}":
                g["count"] -= 1
                break
    cut["robots"] = [g for g in groups if g.get("ids") or g.get("count", 1)]
    try:
        return parse_scenario(cut, source)
    except ScenarioError:
        return parse_scenario(raw, source)


def dropped_line(ticks: int, faults: list[dict]) -> str:
    """What a shorter --ticks left out, in one line ("" when nothing)."""
    if not faults:
        return ""
    said = ", ".join(" ".join(str(x) for x in (f.get("kind"), f.get("target")) if x) + f" @{f.get('at')}" for f in faults)
    joins = [str(f.get("target")) for f in faults if f.get("kind") == "join"]
    return (f"--ticks {ticks} drops {len(faults)} fault{'s' if len(faults) > 1 else ''}: {said}"
            + (f" ({', '.join(joins)} never join{'s' if len(joins) == 1 else ''}: not in the run)" if joins else ""))


def dropped_rows(faults: list[dict]) -> list[dict]:
    """report.json's faults_dropped: each {at, kind, target} (and its params)."""
    return [{k: f[k] for k in ("at", "kind", "target", "params") if k in f} for f in faults]


def preflight(sc: Scenario) -> Scenario:
    """Build, once, what the processes will build from the scenario (the monitor's fault
    schedule, every distinct controller with its policy file), so that a mistake only
    they could find still stops the run here, before anything starts. swarm_bus's
    validator should already have refused it; a failure here is a gap in the schema."""
    from monitor import FaultError, FaultSchedule
    from robot_agent.controllers import make_controller
    from world_service import make_world

    try:
        FaultSchedule(sc.robot_ids, sc.mode, sc.faults, bodies=list(sc.bodies))
    except FaultError as e:
        raise ScenarioError(e.where, str(e).split(": ", 1)[-1]) from None
    try:
        make_world(sc).reset(sc.seed)  # places robots and targets (obstacles may leave no room)
    except ValueError as e:
        raise ScenarioError("world.obstacles" if "obstacle" in str(e) else "world", str(e)) from None
    built: set[str] = set()

    def build(where: str, controller: str, params: dict, policy: str, policy_where: str) -> None:
        if controller == "boxpush":  # a mission of its own, no controller object
            return
        from robot_agent import controller_params_for

        params = controller_params_for(controller, params, sc)  # as the mission hands them over
        key = json.dumps([controller, params, policy], sort_keys=True, default=str)
        if key in built:
            return
        built.add(key)
        from robot_agent.learning import PolicyError

        try:
            make_controller(controller, params, policy)
        except PolicyError as e:  # the file named by the scenario, not its parameters
            raise ScenarioError(policy_where if policy else f"{where}.policy", f"bad policy file: {e}") from None
        except (ValueError, KeyError, OSError) as e:
            said = str(e)
            raise ScenarioError(where, said if said.startswith(f"controller {controller!r}") else
                                f"controller {controller!r}: {said}") from None

    for gi, g in enumerate(sc.groups):
        params = {**sc.controllers.get(g["controller"], {}), **g["controller_params"]}
        build(f"robots[{gi}].controller_params", g["controller"], params, g["policy"], f"robots[{gi}].policy")
    _build_missions(sc)
    for fi, f in enumerate(sc.faults):
        if f["kind"] == "replace" and "controller" in f["params"]:
            c = f["params"]["controller"]
            build(f"faults[{fi}].params", c, sc.controllers.get(c, {}), f["params"].get("policy", ""),
                  f"faults[{fi}].params.policy")
    return sc


def _build_missions(sc: Scenario) -> None:
    """Each group's mission, built once for its first robot as the robot process will (a
    plugin's own constructor may refuse what its schema let through)."""
    import numpy as np

    from robot_agent import make_mission
    from robot_agent import mission_name
    from robot_agent.learning import PolicyError

    first = {}
    for r in sc.robots:
        first.setdefault(r.group, r)
    for gi, g in enumerate(sc.groups):
        spec = first.get(g["name"])
        if spec is None:
            continue
        try:
            make_mission(spec, sc, np.random.default_rng(0))
        except PolicyError:
            continue  # named at its field by the controller build above
        except (ValueError, KeyError, OSError) as e:
            name = mission_name(spec)
            where = f"robots[{gi}].mission" if g.get("mission") else f"robots[{gi}]"
            raise ScenarioError(where, f"mission {name!r} cannot be built for robot {spec.id!r}: {e}") from None


def demo_scenario() -> Scenario:
    base = load_scenario(find_scenario(DEMO_BASE))
    raw = copy.deepcopy(base.raw)
    raw["name"] = "demo"
    raw["description"] = f"{DEMO_BASE} with {DEMO_VICTIM} killed at tick 300 and restarted at 600"
    raw["faults"] = list(raw.get("faults", [])) + copy.deepcopy(DEMO_FAULTS)
    return preflight(parse_scenario(raw, base.source))


def default_out(scenario: Scenario, root: str | Path = "runs") -> Path:
    """runs/<scenario>-<timestamp>/, under runs/ whatever the scenario's name (deploy/_runs.py)."""
    from ._runs import default_out as under_runs

    return under_runs(scenario, root)


def _add_schema(sub) -> None:
    sch = sub.add_parser("schema")
    sch.add_argument("--markdown", action="store_true", help="a table of every field instead (docs/usage.md)")
    sch.set_defaults(func=schema_main)


def schema_main(args) -> int:
    import sys

    from swarm_bus import scenario_json_schema
    from swarm_bus import scenario_markdown_table as markdown_table

    problems: list = []  # installed plugins that cannot be loaded: left out, and said so
    sys.stdout.write(markdown_table() if args.markdown else json.dumps(scenario_json_schema(problems), indent=2) + "\n")
    for problem in problems:
        print(f"swarm schema: left out: {problem}", file=sys.stderr)
    return 0


VERBS = {"schema": _add_schema}
