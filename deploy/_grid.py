"""A sweep's grid file (`swarm sweep GRID.toml`): a msgspec Struct, checked whole before anything runs.

The grid file::

    scenario = "cmommt-paper"            # a shipped name or a path (relative to the grid file)
    controllers = ["a-cmommt", "local"]  # or tables {label, controller, params, policy}; default: the scenario's
    seeds = [1, 2, 3]                    # or {first = 1, count = 30}; default: the scenario's seed
    ticks = 500                          # optional: a shorter mission
    [overrides]                          # scenario field paths, each a list of values (an axis)
    world.targets = [5, 10, 20]
    "robots[0].count" = [3, 5]           # robots.0.count = [3, 5] is the same field (swarm_bus.parse_path)

The types, ranges and unknown keys are the Struct's (swarm_bus's field vocabulary and its
error explainer); what one key cannot say alone (a label used twice, a seed listed twice,
an override the scenario refuses) is checked after, by building every cell's scenario.
"""

from __future__ import annotations

import copy
import itertools
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Iterable, Union

from msgspec import UNSET, Meta, UnsetType

from swarm_bus import ScenarioError, canonical_path, checked_convert, parse_scenario, set_path
from swarm_bus import schema as S


class GridError(ValueError):
    """A bad grid file: names the field and what is allowed."""

    def __init__(self, field_name: str, message: str):
        super().__init__(f"grid field {field_name!r}: {message}")
        self.field = field_name


# Score columns per world kind: the scorer's scalar results (monitor.scoring).
SCORE_COLUMNS = {
    "cmommt": ["cmommt.A", "cmommt.observed_fraction", "cmommt.ticks", "cmommt.targets"],
    "boxpush": ["box.progress", "box.goal_tick", "box.max_misalignment", "box.ticks"],
}
SCENARIO_LABEL = "scenario"  # the controller label when the grid keeps the scenario's own controllers
RESULT_COLUMNS = ("controller", "seed", "wall_seconds")  # of the results table: not override paths


# --- the file's schema ---------------------------------------------------------------------------
class ControllerTable(S.Table):
    controller: S.string(256, min_length=1, help="the controller's scenario name")
    label: Union[S.string(256, min_length=1), UnsetType] = UNSET
    params: dict[str, Any] = {}
    policy: S.string(4096) = ""


class SeedRange(S.Table):
    count: S.integer(1, 10**6)
    first: S.integer(0, 2**63 - 1) = 1


class GridFile(S.Table):
    name: Union[S.string(S.NAME_LENGTH, min_length=1), UnsetType] = UNSET
    scenario: Union[S.string(4096, min_length=1), UnsetType] = UNSET
    controllers: Union[Annotated[list[Union[S.string(256, min_length=1), ControllerTable]], Meta(min_length=1)], UnsetType] = UNSET
    seeds: Union[Annotated[list[S.integer(0, 2**63 - 1)], Meta(min_length=1)], SeedRange, UnsetType] = UNSET
    ticks: Union[S.integer(1, S.MAX_TICKS), UnsetType] = UNSET
    overrides: dict[str, Any] = {}


# --- the grid --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControllerChoice:
    """One value of the controller axis: every robot group runs `controller` (with params and policy)."""

    label: str
    controller: str | None  # None: the scenario's own
    params: dict = field(default_factory=dict)
    policy: str = ""


@dataclass(frozen=True)
class Cell:
    """One run: the override values (in the grid's key order), a controller and a seed."""

    values: tuple
    controller: str  # the label
    seed: int
    scenario: dict  # the resolved raw scenario (picklable; a worker parses it again)

    def key(self) -> tuple[str, ...]:
        return tuple(cell_text(v) for v in self.values) + (self.controller, str(self.seed))


@dataclass
class Grid:
    name: str
    base: Any  # swarm_bus.Scenario
    keys: list[str]  # override paths (the axes) as the file spells them, in file order
    axes: list[list]  # their values
    controllers: list[ControllerChoice]
    seeds: list[int]
    ticks: int | None = None
    scenarios: dict = field(default_factory=dict)  # (values, label) -> raw scenario, validated

    @property
    def kinds(self) -> list[str]:
        return sorted({raw.get("world", {}).get("kind", "cmommt") for raw in self.scenarios.values()})

    @property
    def columns(self) -> list[str]:
        cols = list(self.keys) + ["controller", "seed"]
        for kind in self.kinds:
            cols += SCORE_COLUMNS[kind]
        return cols + ["wall_seconds"]

    @property
    def key_width(self) -> int:
        return len(self.keys) + 2

    def cells(self) -> list[Cell]:
        out = []
        for values in itertools.product(*self.axes):
            for c in self.controllers:
                raw = self.scenarios[(_hashable(values), c.label)]
                for s in self.seeds:
                    out.append(Cell(tuple(values), c.label, s, raw))
        return out


def cell_text(value: Any) -> str:
    """How a value is written in the table (and matched on resume): strings as they are, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


def _hashable(values: Iterable) -> tuple:
    return tuple(json.dumps(v, sort_keys=True) for v in values)


# --- reading it ------------------------------------------------------------------------------------
def _flatten(table: dict, prefix: str = "") -> dict[str, Any]:
    """TOML's nested tables of [overrides] back to paths; a leaf is a list (an axis) or one value."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        path = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict):
            if not v:
                raise GridError(f"overrides.{path}", "an empty table; expected a list of values")
            out.update(_flatten(v, path))
        else:
            out[path] = v
    return out


def _controllers(given: list | None) -> list[ControllerChoice]:
    if given is None:
        return [ControllerChoice(SCENARIO_LABEL, None)]
    out, labels = [], set()
    for i, item in enumerate(given):
        if isinstance(item, str):
            choice = ControllerChoice(item, item)
        else:
            label = item.controller if item.label is UNSET else item.label
            choice = ControllerChoice(label, item.controller, dict(item.params), item.policy)
        if choice.label in labels:
            raise GridError(f"controllers[{i}]", f"label {choice.label!r} is used twice; give one a `label`")
        labels.add(choice.label)
        out.append(choice)
    return out


def _seeds(given: Any, default: int) -> list[int]:
    if given is None:
        return [default]
    if isinstance(given, SeedRange):
        return list(range(given.first, given.first + given.count))
    if len(set(given)) != len(given):
        raise GridError("seeds", "a seed is listed twice")
    return list(given)


def _axes(overrides: dict) -> tuple[list[str], list[list]]:
    """The override paths (as the file spells them) and their values; ScenarioError-free paths only."""
    keys, axes, fields = [], [], {}
    for k, v in _flatten(overrides).items():
        try:
            canonical = canonical_path(k)
        except ScenarioError as e:
            raise GridError(f"overrides.{k}", e.message) from None
        if canonical in ("seed", "ticks"):
            raise GridError(f"overrides.{k}", f"set `{k}` at the grid's top level, not as an override")
        if k in RESULT_COLUMNS:
            raise GridError(f"overrides.{k}", "is a column of the results table; not an override")
        if canonical in fields:
            raise GridError(f"overrides.{k}", f"the same field as overrides.{fields[canonical]} ({canonical})")
        fields[canonical] = k
        values = v if isinstance(v, list) else [v]
        if not values:
            raise GridError(f"overrides.{k}", "an empty list; an axis needs one value or more")
        if len({json.dumps(x, sort_keys=True) for x in values}) != len(values):
            raise GridError(f"overrides.{k}", "a value is listed twice")
        keys.append(k)
        axes.append(values)
    return keys, axes


def apply_controller(raw: dict, choice: ControllerChoice) -> None:
    if choice.controller is None:
        return
    for g in raw.get("robots", []):
        g["controller"] = choice.controller
        g["policy"] = choice.policy
        g["controller_params"] = dict(choice.params)


def _base_scenario(spec: GridFile, base_dir: Path, base_scenario: Any) -> Any:
    from . import _scenarios

    if base_scenario is None:
        if spec.scenario is UNSET:
            raise GridError("scenario", "is required: a shipped scenario name (e.g. cmommt-paper) or a file")
        ref = spec.scenario
        if not Path(ref).is_absolute() and (base_dir / ref).exists():
            ref = str(base_dir / ref)
        try:
            base_scenario = _scenarios.resolve(ref)
        except ScenarioError as e:
            raise GridError("scenario", str(e)) from None
    if spec.ticks is not UNSET:
        try:
            base_scenario = _scenarios.resolve(base_scenario, ticks=spec.ticks)
        except ScenarioError as e:
            raise GridError("ticks", str(e)) from None
    return base_scenario


def _override_of(keys: list[str], error: ScenarioError) -> str:
    """The grid field a scenario's error is about: the override of that scenario field, if one is."""
    for k in keys:
        c = canonical_path(k)
        if error.field == c or error.field.startswith((c + ".", c + "[")):
            return f"overrides.{k}"
    return "overrides"


def parse_grid(data: dict, *, base_dir: Path = Path("."), base_scenario=None, name: str = "sweep") -> Grid:
    """Validate a whole grid: every (overrides, controller) scenario is built and checked before anything runs."""
    try:
        spec = checked_convert(data, GridFile)
    except ScenarioError as e:
        raise GridError(e.field, e.message) from None
    base_scenario = _base_scenario(spec, base_dir, base_scenario)
    base_raw = copy.deepcopy(base_scenario.raw)
    base_raw.setdefault("monitor", {})["plots"] = False  # a sweep keeps scores, not plots
    keys, axes = _axes(spec.overrides)
    given = None if spec.controllers is UNSET else spec.controllers
    controllers = _controllers(given)
    seeds = _seeds(None if spec.seeds is UNSET else spec.seeds, base_scenario.seed)
    grid = Grid(name if spec.name is UNSET else spec.name, base_scenario, keys, axes, controllers, seeds,
                None if spec.ticks is UNSET else spec.ticks)
    for choice_i, choice in enumerate(controllers):
        raw_c = copy.deepcopy(base_raw)
        apply_controller(raw_c, choice)
        try:
            parse_scenario(raw_c, base_scenario.source)
        except ScenarioError as e:
            raise GridError(f"controllers[{choice_i}]" if given is not None else "scenario", str(e)) from None
        for values in itertools.product(*axes):
            raw = copy.deepcopy(raw_c)
            try:
                for k, v in zip(keys, values):
                    where = f"overrides.{k}"
                    set_path(raw, k, copy.deepcopy(v))
                where = None
                parse_scenario(raw, base_scenario.source)
            except ScenarioError as e:
                raise GridError(where or _override_of(keys, e), f"{dict(zip(keys, values))}: {e}") from None
            grid.scenarios[(_hashable(values), choice.label)] = raw
    for kind in grid.kinds:
        if kind not in SCORE_COLUMNS:
            raise GridError("scenario", f"world kind {kind!r} has no score columns")
    return grid


def load_grid(path: str | Path) -> Grid:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise GridError("(file)", f"cannot read {path}: {e.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise GridError("(file)", f"{path} is not valid TOML: {e}") from None
    return parse_grid(data, base_dir=path.resolve().parent, name=path.stem)
