"""CMOMMT controllers behind one interface (Observation -> Action).

``make_controller(name, params, policy)`` builds one by its scenario name:
``a-cmommt``, ``local`` (Figure 3), ``local-blind`` (Figure 5), ``random``, ``fixed``; ``lazyq`` and ``vqql`` live in
``robot_agent.learning``, which is imported the first time one of them is
asked for and registers itself with ``register_controller``.
"""

from __future__ import annotations

from typing import Callable

from ._base import Action, Controller, Observation
from ._blind import LOCAL_BLIND_PARAMS, LocalBlindController, centre_of_gravity
from ._cmommt import (FIXED_PARAMS, FORCE_PARAMS, RANDOM_PARAMS, FixedController, ForceController, Param,
                      RandomController, resolve_params, steer)
from ._forces import WEIGHT_RULES, robot_repulsion, target_attraction, target_weights

ControllerFactory = Callable[[dict, str], Controller]

_FACTORIES: dict[str, ControllerFactory] = {
    "a-cmommt": lambda params, policy: ForceController("a-cmommt", params, cooperative=True),
    "local": lambda params, policy: ForceController("local", params, cooperative=False),
    "local-blind": lambda params, policy: LocalBlindController(params),
    "random": lambda params, policy: RandomController(params),
    "fixed": lambda params, policy: FixedController(params),
}
_LEARNED = ("lazyq", "vqql")  # registered by robot_agent.learning on import


def register_controller(name: str, factory: ControllerFactory) -> None:
    """Add (or replace) a controller: factory(params, policy_file) -> Controller."""
    _FACTORIES[name] = factory


def controller_names() -> list[str]:
    return sorted(set(_FACTORIES) | set(_LEARNED))


def make_controller(name: str, params: dict | None = None, policy: str = "") -> Controller:
    """A controller by its scenario name; ValueError naming the name or parameter when wrong."""
    if name not in _FACTORIES and name in _LEARNED:
        import robot_agent.learning  # noqa: F401  (registers lazyq and vqql)
    factory = _FACTORIES.get(name)
    if factory is None:
        raise ValueError(f"unknown controller {name!r}; allowed: {', '.join(controller_names())}")
    return factory(dict(params or {}), policy)


__all__ = [
    "Action", "Controller", "Observation", "make_controller", "register_controller", "controller_names",
    "ForceController", "RandomController", "FixedController", "FORCE_PARAMS", "RANDOM_PARAMS", "FIXED_PARAMS",
    "LocalBlindController", "LOCAL_BLIND_PARAMS", "centre_of_gravity", "Param", "resolve_params", "steer", "target_attraction", "robot_repulsion", "target_weights", "WEIGHT_RULES",
]
