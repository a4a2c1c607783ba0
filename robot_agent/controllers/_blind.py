"""Local-blind: Figure 5's "user-defined non-cooperative policy" (seed section 2.3.3).

The seed describes it only by what it is: non-cooperative, "not aware of the
existence of the other robots", using "the distance and orientation of nearby
targets", and "center-of-gravity-oriented". So the robot heads for the centre
of gravity of the targets in view (the mean of their offsets: distance and
bearing, nothing else) and slows as it reaches it; teammates, their
broadcasts and the robot ring are never read. With no target in view it
searches as Random moves (full speed, a new uniform heading with chance 0.05
per tick; the seed is silent on this case). Near the arena wall it turns back
inwards, as every moving controller does.
"""

from __future__ import annotations

import math

import numpy as np

from ._base import Action, Observation
from ._cmommt import _WALL_PARAMS, Param, _wall_force, _Wander, resolve_params, steer

LOCAL_BLIND_PARAMS = {
    "search_turn_probability": Param(0.05, "search (no target in view): chance per tick of a new random heading",
                                     lo=0.0),
    **_WALL_PARAMS,
}


def centre_of_gravity(target_offsets: np.ndarray) -> np.ndarray | None:
    """Mean offset of the targets in view (world frame), or None when there is none."""
    t = np.asarray(target_offsets, dtype=float).reshape(-1, 2)
    return t.mean(axis=0) if len(t) else None


class LocalBlindController:
    name = "local-blind"

    def __init__(self, params: dict):
        self.params = resolve_params("local-blind", params, LOCAL_BLIND_PARAMS)
        self._wander = _Wander()

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        self._wander.reset(rng, float(obs.pose[2]))

    def act(self, obs: Observation) -> Action:
        p = self.params
        cog = centre_of_gravity(obs.targets)
        if cog is None:
            h = self._wander.step(p["search_turn_probability"])
            fx, fy, scale = math.cos(h), math.sin(h), obs.max_speed
        else:
            # goal = the centre of gravity itself: speed = min(max speed, distance to it)
            fx, fy, scale = float(cog[0]), float(cog[1]), 1.0
        wx, wy = _wall_force(obs.pose, p["arena_radius"], p["wall_margin"])
        if wx or wy:
            gain = max(math.hypot(fx, fy), 1.0)  # the wall push must outweigh a far centre of gravity
            fx, fy = fx + gain * wx, fy + gain * wy
            if cog is None:
                self._wander.heading = math.atan2(fy, fx)
        return steer(fx, fy, float(obs.pose[2]), obs.max_speed, obs.max_turn_rate, scale)
