"""Our controllers as plugins: the objects our pyproject.toml's entry points
(group ``alliance_swarm.controllers``) name, found the same way as anyone's.

A controller plugin is a factory ``factory(params) -> Controller`` whose ``Params``
(a msgspec Struct type) is the schema of ``params``. Ours keep their documented
Param tables (``FORCE_PARAMS``...) and their dict-taking constructors: each
``Shipped`` turns the typed params back into the dict of the fields the scenario set.
"""

from __future__ import annotations

from typing import Any, Callable

import msgspec

from swarm_bus import plugins as _registry
from swarm_bus import schema as _schema

from ._base import Controller
from ._blind import LOCAL_BLIND_PARAMS, LocalBlindController
from ._cmommt import FIXED_PARAMS, FORCE_PARAMS, RANDOM_PARAMS, FixedController, ForceController, RandomController
from ._learned import LEARNED_FORCES_PARAMS, make_learned_forces


def given(params: msgspec.Struct) -> dict:
    """The fields a scenario set (unset ones left to the controller's own defaults)."""
    return {f.name: getattr(params, f.name) for f in msgspec.structs.fields(params)
            if getattr(params, f.name) is not msgspec.UNSET}


class Shipped:
    def __init__(self, build: Callable[[dict], Controller], params: type, mission: str = ""):
        self._build = build
        self.Params = params
        if mission:
            self.mission = mission

    def __call__(self, params: Any) -> Controller:
        return self._build(given(params))


def _lazyq(p: dict) -> Controller:
    from robot_agent.learning import make_lazyq

    return make_lazyq(p)


def _vqql(p: dict) -> Controller:
    from robot_agent.learning import make_vqql

    return make_vqql(p)


# a-cmommt and local read the same parameters: one Struct (named after the first)
_FORCE = _registry.struct_from_specs("a-cmommt", FORCE_PARAMS)

a_cmommt = Shipped(lambda p: ForceController("a-cmommt", p, cooperative=True), _FORCE)
local = Shipped(lambda p: ForceController("local", p, cooperative=False), _FORCE)
local_blind = Shipped(LocalBlindController, _registry.struct_from_specs("local-blind", LOCAL_BLIND_PARAMS))
random = Shipped(RandomController, _registry.struct_from_specs("random", RANDOM_PARAMS))
fixed = Shipped(FixedController, _registry.struct_from_specs("fixed", FIXED_PARAMS))
learned_forces = Shipped(make_learned_forces, _registry.struct_from_specs("learned-forces", LEARNED_FORCES_PARAMS))
lazyq = Shipped(_lazyq, _schema.LazyqParams)
vqql = Shipped(_vqql, _schema.VqqlParams)
# Box pushing has no controller: its mission drives the body (robot_agent/boxpush.py). The
# name stays a controller so that a group says `controller = "boxpush"`, and it names its mission.
boxpush = Shipped(FixedController, _schema.BoxpushParams, mission="boxpush")
