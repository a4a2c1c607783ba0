"""Plugins: controllers and missions from any installed package.

A scenario names a controller (a group's ``controller``) and, optionally, a mission
(``mission``) in one of two ways:

- by name, through the entry-point groups ``alliance_swarm.controllers`` and
  ``alliance_swarm.missions`` of any installed distribution (ours included: the
  shipped controllers and missions are entry points in our pyproject.toml);
- as ``"package.module:factory"``, imported as ``python -m`` would find it (installed
  packages, then the current directory).

The object found is the plugin's *factory*. Its ``Params`` attribute, a msgspec Struct
type, is the schema of its parameters (none: it takes no parameters); a table of
Param-like specs (``default``, ``help``, ``lo``, ``choices``) is accepted too. A
controller factory may name the mission it runs in (``mission = "boxpush"``); without
one it runs in the ``cmommt`` mission.

This module only finds plugins and their schemas (importlib, no Zenoh); calling the
factories is robot_agent's business. Every failure is a :class:`PluginError` that names
the plugin and says what went wrong; the validator turns it into a ScenarioError at the
field that named the plugin, so a run never starts with a plugin it cannot load.
"""

from __future__ import annotations

import importlib
import re
import sys
import os
from dataclasses import dataclass
from importlib import metadata
from typing import Annotated, Any, Literal, Union

import msgspec
from msgspec import UNSET, Meta, UnsetType

from ._fields import MAX_COORD, Table, number, string

GROUPS = {"controller": "alliance_swarm.controllers", "mission": "alliance_swarm.missions"}
OWN_DISTRIBUTION = "alliance-swarm"
DEFAULT_MISSION = "cmommt"
# A module path: dotted module, ':', dotted attribute.
PATH_PATTERN = r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*:[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$"
_PATH = re.compile(PATH_PATTERN)

# The same table as our pyproject.toml's entry points (tests/plugins keeps them equal), used
# only when our distribution is not installed (a source checkout on PYTHONPATH has no
# entry-point metadata); an installed copy is read through importlib.metadata like any other.
SHIPPED: dict[str, dict[str, str]] = {
    "controller": {
        "a-cmommt": "robot_agent.controllers._plugins:a_cmommt",
        "local": "robot_agent.controllers._plugins:local",
        "local-blind": "robot_agent.controllers._plugins:local_blind",
        "random": "robot_agent.controllers._plugins:random",
        "fixed": "robot_agent.controllers._plugins:fixed",
        "lazyq": "robot_agent.controllers._plugins:lazyq",
        "vqql": "robot_agent.controllers._plugins:vqql",
        "learned-forces": "robot_agent.controllers._plugins:learned_forces",
        "boxpush": "robot_agent.controllers._plugins:boxpush",
    },
    "mission": {
        "cmommt": "robot_agent._cmommt_mission:CmommtMission",
        "boxpush": "robot_agent.boxpush:BoxPushMission",
    },
}


class PluginError(ValueError):
    """A plugin that cannot be used: unknown, not importable, or without a usable schema."""

    def __init__(self, kind: str, name: str, message: str):
        super().__init__(f"{kind} {name!r}: {message}")
        self.kind, self.name, self.reason = kind, name, message


class NoPluginParams(Table):
    """The parameters of a plugin that declares none: any parameter is refused."""


@dataclass(frozen=True)
class Plugin:
    kind: str  # "controller" or "mission"
    name: str  # as the scenario spells it
    factory: Any
    params: type  # a msgspec Struct type
    origin: str  # "<distribution> (entry point)", "module path" or "registered in-process"
    distribution: str = ""

    @property
    def mission(self) -> str:
        """The mission a controller runs in (its factory's ``mission``, else cmommt)."""
        return str(getattr(self.factory, "mission", "") or DEFAULT_MISSION)


def is_path(name: str) -> bool:
    return bool(_PATH.match(name))


# --- where plugins come from --------------------------------------------------------------------
_registered: dict[tuple[str, str], Any] = {}  # in-process registrations (tests, notebooks)
_loaded: dict[tuple[str, str], Plugin] = {}
_scan: dict[str, dict[str, list[metadata.EntryPoint]]] = {}
_own: dict[str, dict[str, metadata.EntryPoint]] | None = None


def register(kind: str, name: str, factory: Any) -> None:
    """An in-process plugin (before any entry point of the same name)."""
    _check_kind(kind)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{kind} name {name!r}: expected a non-empty string")
    _registered[(kind, name)] = factory
    _loaded.pop((kind, name), None)


def unregister(kind: str, name: str) -> None:
    _registered.pop((kind, name), None)
    _loaded.pop((kind, name), None)


def _check_kind(kind: str) -> None:
    if kind not in GROUPS:
        raise ValueError(f"plugin kind {kind!r}: expected one of {', '.join(GROUPS)}")


def _own_entry_points() -> dict[str, dict[str, metadata.EntryPoint]]:
    """Our distribution's entry points (cheap: one metadata file), or the SHIPPED table."""
    global _own
    if _own is None:
        try:
            eps = list(metadata.distribution(OWN_DISTRIBUTION).entry_points)
        except metadata.PackageNotFoundError:
            eps = [metadata.EntryPoint(n, v, GROUPS[k]) for k, table in SHIPPED.items() for n, v in table.items()]
        _own = {k: {ep.name: ep for ep in eps if ep.group == g} for k, g in GROUPS.items()}
    return _own


def _all_entry_points(kind: str) -> dict[str, list[metadata.EntryPoint]]:
    """Every installed distribution's entry points of the group (a scan of all metadata:
    done once per process, and only when a name is not one of ours)."""
    if kind not in _scan:
        found: dict[str, list[metadata.EntryPoint]] = {}
        for ep in metadata.entry_points(group=GROUPS[kind]):
            if all(ep.value != other.value for other in found.get(ep.name, [])):  # the same one seen twice
                found.setdefault(ep.name, []).append(ep)
        for name, ep in _own_entry_points()[kind].items():
            if name not in found:
                found[name] = [ep]
        _scan[kind] = found
    return _scan[kind]


def _dist_name(ep: metadata.EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    return dist.metadata["Name"] if dist is not None else OWN_DISTRIBUTION


def names(kind: str, distribution: str | None = None) -> list[str]:
    """Every plugin name of a kind: registered in-process, then installed (sorted). With
    `distribution`, only the entry points of that distribution."""
    _check_kind(kind)
    if distribution is not None:
        if distribution == OWN_DISTRIBUTION:
            return sorted(_own_entry_points()[kind])
        return sorted(n for n, eps in _all_entry_points(kind).items() if any(_dist_name(e) == distribution for e in eps))
    registered = [n for (k, n) in _registered if k == kind]
    return registered + sorted(n for n in _all_entry_points(kind) if n not in registered)


def _import(kind: str, name: str, target: str) -> Any:
    module_name, _, attr = target.partition(":")
    if "" not in sys.path and os.getcwd() not in sys.path:
        # `python -m robot_agent` has the current directory on sys.path; the `swarm` script
        # does not. Both must find (and validate) the same "module:factory".
        sys.path.append(os.getcwd())
    try:
        obj: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name and (module_name == e.name or module_name.startswith(e.name + ".")):
            raise PluginError(kind, name, f"no module named {e.name!r} (is its package installed?)") from e
        raise PluginError(kind, name, f"importing {module_name!r} failed: {type(e).__name__}: {e}") from e
    except Exception as e:  # a plugin's own import-time error: say whose it is
        raise PluginError(kind, name, f"importing {module_name!r} failed: {type(e).__name__}: {e}") from e
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise PluginError(kind, name, f"module {module_name!r} has no attribute {attr!r}") from None
    return obj


def params_schema(kind: str, name: str, factory: Any) -> type:
    """The Struct type a factory declares as ``Params`` (NoPluginParams when it declares none)."""
    schema = getattr(factory, "Params", None)
    if schema is None:
        return NoPluginParams
    if isinstance(schema, dict):
        return struct_from_specs(name if not is_path(name) else name.rpartition(":")[2], schema)
    if isinstance(schema, type) and issubclass(schema, msgspec.Struct):
        return schema
    raise PluginError(kind, name, f"its Params is {schema!r}, not a msgspec Struct type")


def load(kind: str, name: str) -> Plugin:
    """The plugin `name` of `kind` (loaded once per process); PluginError when it cannot be."""
    _check_kind(kind)
    hit = _loaded.get((kind, name))
    if hit is not None:
        return hit
    if (kind, name) in _registered:
        factory, origin, dist = _registered[(kind, name)], "registered in-process", ""
    elif is_path(name):
        factory, origin, dist = _import(kind, name, name), "module path", ""
    else:
        ep = _own_entry_points()[kind].get(name)
        if ep is None:
            eps = _all_entry_points(kind).get(name, [])
            if not eps:
                known = ", ".join(names(kind)) or "none"
                raise PluginError(kind, name, f"unknown; installed {kind}s (entry points {GROUPS[kind]!r}): {known}; "
                                              f"or give one as 'package.module:factory'")
            if len(eps) > 1:
                raise PluginError(kind, name, "registered by several distributions: " + ", ".join(
                    f"{_dist_name(e)} ({e.value})" for e in eps))
            ep = eps[0]
        dist = _dist_name(ep)
        factory, origin = _import(kind, name, ep.value), f"{dist} (entry point {ep.value})"
    if not callable(factory):
        raise PluginError(kind, name, f"{factory!r} is not callable (a factory or a class)")
    plugin = Plugin(kind, name, factory, params_schema(kind, name, factory), origin, dist)
    _loaded[(kind, name)] = plugin
    return plugin


# --- the registry of controllers' parameters ------------------------------------------------
# In-process declarations (register_controller_params): name -> a params Struct, a table of
# Param-like specs, or "module:attribute" naming one of them. Everything else, the shipped
# controllers included, is a plugin found here (entry points).
_CONTROLLER_SCHEMAS: dict[str, Any] = {}
_resolved: dict[str, type] = {}


def register_controller_params(name: str, schema: Any) -> None:
    """Declare controller `name` and its parameters (a Struct, a table of Param-like specs
    or "module:attribute") in this process; the scenario validator then accepts it and
    checks its params. An installed plugin declares them as its factory's ``Params``."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"controller name {name!r}: expected a non-empty string")
    _CONTROLLER_SCHEMAS[name] = schema
    _resolved.pop(name, None)


def controller_names(distribution: str | None = None) -> tuple[str, ...]:
    """Declared in-process, then every installed controller plugin (or one distribution's)."""
    installed = names("controller", distribution)
    if distribution is not None:
        return tuple(installed)
    return tuple(dict.fromkeys([*_CONTROLLER_SCHEMAS, *installed]))


def mission_names(distribution: str | None = None) -> tuple[str, ...]:
    return tuple(names("mission", distribution))


def _struct_name(controller: str) -> str:
    return "".join(p.capitalize() for p in controller.replace("_", "-").split("-") if p) + "Params"


def struct_from_specs(controller: str, specs: dict) -> type:
    """A params Struct from a table of Param-like specs (default, help, lo, choices). Every
    field is optional: the controller fills in its own default (shown in the schema)."""
    fields = []
    for pname, p in specs.items():
        default, help_text = getattr(p, "default", None), getattr(p, "help", "")
        lo, choices = getattr(p, "lo", None), getattr(p, "choices", None)
        meta = Meta(description=help_text, extra_json_schema={} if default is None else {"default": default})
        if choices:
            t: Any = Annotated[Literal[tuple(choices)], meta]
        elif isinstance(default, bool):
            t = Annotated[bool, meta]
        elif isinstance(default, str):
            t = Annotated[string(4096), meta]
        else:
            t = Annotated[number(-MAX_COORD if lo is None else lo, MAX_COORD), meta]
        fields.append((pname, Union[t, UnsetType], UNSET))
    return msgspec.defstruct(_struct_name(controller), fields, bases=(Table,), module=__name__)


_from_specs: dict[int, type] = {}  # one Struct per spec table (a-cmommt and local share theirs)


def controller_params_schema(name: str) -> type:
    """The params Struct of a controller: declared in-process, else its plugin's ``Params``.
    KeyError for a name declared nowhere; swarm_bus.PluginError for a plugin that
    cannot be loaded (unknown, not importable, no usable schema)."""
    hit = _resolved.get(name)
    if hit is not None:
        return hit
    if name not in _CONTROLLER_SCHEMAS:
        try:
            return load("controller", name).params
        except PluginError as e:
            if e.reason.startswith("unknown;"):
                raise KeyError(name) from e
            raise
    schema = _CONTROLLER_SCHEMAS[name]
    if isinstance(schema, str):
        module, _, attr = schema.partition(":")
        schema = getattr(importlib.import_module(module), attr)
    if isinstance(schema, dict):
        built = _from_specs.get(id(schema))
        if built is None:
            built = _from_specs[id(schema)] = struct_from_specs(name, schema)
        schema = built
    if not (isinstance(schema, type) and issubclass(schema, msgspec.Struct)):
        raise TypeError(f"controller {name!r}: its parameter schema is not a msgspec Struct or a table of specs")
    _resolved[name] = schema
    return schema
