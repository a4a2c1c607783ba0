"""CMOMMT controllers behind one interface (Observation -> Action).

``make_controller(name, params, policy)`` builds one by its scenario name, as a plugin
(swarm_bus.plugins: entry points ``alliance_swarm.controllers``, or "package.module:factory"):
ours are ``a-cmommt``, ``local`` (Figure 3), ``local-blind`` (Figure 5), ``random``, ``fixed``,
``learned-forces`` (A-CMOMMT run with a policy search's parameters, ``_learned``),
and ``lazyq`` and ``vqql`` from ``robot_agent.learning`` (robot_agent.controllers._plugins).
"""

from __future__ import annotations

from typing import Callable

import msgspec

from ._base import Action, Controller, Observation
from ._blind import LOCAL_BLIND_PARAMS, LocalBlindController, centre_of_gravity
from ._cmommt import (FIXED_PARAMS, FORCE_PARAMS, RANDOM_PARAMS, FixedController, ForceController, Param,
                      RandomController, resolve_params, steer)
from ._forces import WEIGHT_RULES, robot_repulsion, target_attraction, target_weights

ControllerFactory = Callable[[dict, str], Controller]

# In-process registrations (register_controller): tried before the plugins. Every shipped
# controller is a plugin (robot_agent.controllers._plugins, named by our entry points).
_FACTORIES: dict[str, ControllerFactory] = {}


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Add (or replace) a controller in this process: factory(params, policy_file) -> Controller.
    Another process (a robot) finds a controller only as a plugin (docs/plugins.md)."""
    _FACTORIES[name] = factory


def controller_names() -> list[str]:
    from swarm_bus import plugins as _plugins

    return sorted(set(_FACTORIES) | set(_plugins.names("controller")))


def controller_params_fields(name: str) -> set[str]:
    """The parameter names a controller declares (empty for an in-process one without a schema)."""
    from swarm_bus import plugins as _plugins

    try:
        return {f.name for f in msgspec.structs.fields(_plugins.controller_params_schema(name))}
    except (KeyError, ValueError, ImportError, AttributeError, TypeError):
        return set()


def _typed_params(name: str, schema: type, params: dict, kind: str = "controller"):
    """params converted to the plugin's Struct; ValueError naming the plugin and the field."""
    from swarm_bus import ScenarioError
    from swarm_bus import checked_convert as _convert

    try:
        return _convert(params, schema, [])
    except ScenarioError as e:
        why = str(e).split(": ", 1)[1]
        if why.startswith("unknown key;"):
            allowed = why.split("are: ", 1)[-1]
            raise ValueError(f"{kind} {name!r}: unknown parameter {e.field!r}; allowed: {allowed}") from None
        raise ValueError(f"{kind} {name!r}: parameter {e.field!r}: {why}") from None


def make_controller(name: str, params: dict | None = None, policy: str = "") -> Controller:
    """A controller by its scenario name (an installed plugin's, or 'package.module:factory');
    ValueError naming the name or the parameter when wrong. `policy` (a group's or a replace
    fault's policy file) overrides the params' own ``policy``."""
    from swarm_bus import plugins as _plugins

    params = dict(params or {})
    factory = _FACTORIES.get(name)
    if factory is not None:
        return factory(params, policy)
    plugin = _plugins.load("controller", name)  # PluginError is a ValueError
    if policy:
        if "policy" not in {f.name for f in msgspec.structs.fields(plugin.params)}:
            raise ValueError(f"controller {name!r} reads no policy file (its parameters have no 'policy'), got {policy!r}")
        params["policy"] = policy
    typed = _typed_params(name, plugin.params, params)
    try:
        return plugin.factory(typed)
    except (ValueError, OSError):
        raise
    except Exception as e:  # a plugin's own failure: name the plugin (the cause stays chained)
        raise _plugins.PluginError("controller", name, f"its factory raised {type(e).__name__}: {e}") from e


__all__ = [
    "Action", "Controller", "Observation", "make_controller", "register_controller", "controller_names", "controller_params_fields",
    "ForceController", "RandomController", "FixedController", "FORCE_PARAMS", "RANDOM_PARAMS", "FIXED_PARAMS",
    "LocalBlindController", "LOCAL_BLIND_PARAMS", "centre_of_gravity", "Param", "resolve_params", "steer", "target_attraction", "robot_repulsion", "target_weights", "WEIGHT_RULES",
]
