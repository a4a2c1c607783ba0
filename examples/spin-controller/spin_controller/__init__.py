"""spin: circle at a fixed turn rate until a target is in view, then keep the nearest
one at `standoff` distance (an example plugin controller for alliance-swarm).

Units are the swarm's: distances in arena units, speeds per tick, angles in radians
(turn rates per tick, counter-clockwise positive). The controller sees only its own
Observation (own sensors, teammates' broadcasts), never the world's truth.
"""

from __future__ import annotations

import math
from typing import Annotated

import msgspec
from msgspec import Meta
from robot_agent.controllers import Action, Observation


class SpinParams(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    """The parameters a scenario may give (`controller_params = {...}`), checked up front
    (and published in `swarm schema`): the bounds are msgspec constraints."""

    turn_rate: Annotated[float, Meta(ge=0.0, le=math.pi, description="radians per tick while circling")] = 0.05
    standoff: Annotated[float, Meta(ge=0.0, le=1e6, description="distance kept to the nearest target in view")] = 400.0
    speed_fraction: Annotated[float, Meta(ge=0.0, le=1.0, description="of the body's max_speed while circling")] = 1.0


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class Spin:
    Params = SpinParams  # the schema swarm_bus validates the scenario's parameters against

    def __init__(self, params: SpinParams):
        self.p = params
        self.direction = 1.0

    def reset(self, rng, obs: Observation) -> None:
        self.direction = 1.0 if rng.random() < 0.5 else -1.0  # from the run's seed: replays

    def act(self, obs: Observation) -> Action:
        turn_limit, top = obs.max_turn_rate, obs.max_speed
        if len(obs.targets) == 0:
            turn = max(-turn_limit, min(turn_limit, self.direction * self.p.turn_rate))
            return Action(speed=top * self.p.speed_fraction, turn_rate=turn)
        dx, dy = min(obs.targets, key=lambda d: d[0] * d[0] + d[1] * d[1])
        off = _wrap(math.atan2(dy, dx) - obs.pose[2])
        turn = max(-turn_limit, min(turn_limit, off))
        gap = math.hypot(dx, dy) - self.p.standoff
        speed = max(0.0, min(top, gap)) if abs(off) < math.pi / 2 else 0.0
        return Action(speed=speed, turn_rate=turn)
