"""The hand-made CMOMMT controllers: A-CMOMMT, Local, Random, Fixed.

Each maps an Observation (own sensors plus present teammates' broadcasts,
never the world's truth) to an Action. Distances are world units, speeds per
tick, angles radians. Every parameter has a documented default (see
``*_PARAMS``); a scenario's [controllers.NAME] table or a group's
controller_params override them, and an unknown name is an error naming it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._base import Action, Observation
from ._forces import (WEIGHT_RULES, attraction, check_robot_ranges, hypots, numpy_sum, repulsion,
                      weights)


@dataclass(frozen=True)
class Param:
    default: Any
    help: str
    lo: float | None = None
    choices: tuple | None = None


def resolve_params(controller: str, given: dict, spec: dict[str, Param]) -> dict:
    """Defaults overridden by `given`; unknown names and bad values raise ValueError naming them."""
    unknown = sorted(set(given) - set(spec))
    if unknown:
        raise ValueError(f"controller {controller!r}: unknown parameter {unknown[0]!r}; "
                         f"allowed: {', '.join(sorted(spec))}")
    out = {}
    for name, p in spec.items():
        v = given.get(name, p.default)
        if p.choices is not None:
            if v not in p.choices:
                raise ValueError(f"controller {controller!r}: parameter {name!r} = {v!r}; allowed: {', '.join(p.choices)}")
        elif v is not None:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"controller {controller!r}: parameter {name!r} must be a finite number, got {v!r}")
            if p.lo is not None and v < p.lo:
                raise ValueError(f"controller {controller!r}: parameter {name!r} = {v} is below {p.lo}")
            v = float(v)
        out[name] = v
    return out


# Shared by every moving controller: keep inside a known disc arena.
_WALL_PARAMS = {
    "arena_radius": Param(None, "radius of the disc arena, centred at the origin (the mission fills it in "
                                "from the scenario; None = no wall avoidance)", lo=0.0),
    "wall_margin": Param(300.0, "distance from the wall at which the robot starts turning back inwards", lo=1.0),
}

# The seed gives no value for the lowered w_lk; this one was chosen on tuning seeds
# 1000-1019 only (bench/cmommt_eval.py --tune), never on evaluation seeds 1-30.
SHARED_WEIGHT = 0.5

FORCE_PARAMS = {
    "do1": Param(None, "target distance below which the robot backs off (attraction 0 at do1); "
                       "default 0.4 x sensing range", lo=0.0),
    "do2": Param(None, "target distance of the strongest attraction; default 0.75 x sensing range", lo=0.0),
    "do3": Param(None, "target distance beyond which a target exerts no force; default the predictive "
                       "range if set, else the sensing range", lo=0.0),
    "predictive_range": Param(0.0, "0 = off. Else do3 defaults to it and targets that present teammates "
                                   "broadcast beyond the robot's own range (up to it) attract too", lo=0.0),
    "dr1": Param(None, "teammate distance of full repulsion; default 0.4 x sensing range", lo=0.0),
    "dr2": Param(None, "teammate distance beyond which repulsion stops; default 1.0 x sensing range", lo=0.0),
    "weight_rule": Param("nearby", "A-CMOMMT's w_lk: nearby (the seed: lowered for a target in the field of view "
                                   "of another robot within sensing range; default), or the named options shared "
                                   "(any present teammate), closer (only teammates nearer to the target) or count "
                                   "(shared_weight ** observers)", choices=WEIGHT_RULES),
    "shared_weight": Param(SHARED_WEIGHT, "w_lk of a target another nearby robot observes (the seed gives no "
                                          "value; chosen on tuning seeds 1000-1019, see docs/controllers.md)", lo=0.0),
    "match_radius": Param(300.0, "a teammate's broadcast target within this distance of one of ours is "
                                 "taken to be the same target (broadcasts are up to 1/rho old)", lo=0.0),
    "robot_size": Param(40.0, "scale from the resultant force to the goal point: goal = position + "
                              "robot_size x resultant; speed = min(max_speed, distance to goal)", lo=0.0),
    "search_turn_probability": Param(0.05, "search (no target in view): chance per tick of a new random heading",
                                     lo=0.0),
    "search_gain": Param(1.0, "search: magnitude of the pull along the wander heading", lo=0.0),
    "covered_search": Param(0.0, "named option, A-CMOMMT only (0 = off, the default): when every target in view "
                                 "is covered by a teammate, add this fraction of the search pull x (1 - largest "
                                 "w_lk), so a robot whose targets are covered drifts off to look for others", lo=0.0),
    **_WALL_PARAMS,
}

RANDOM_PARAMS = {
    "heading_change_probability": Param(0.05, "chance per tick of a new uniform random heading", lo=0.0),
    **_WALL_PARAMS,
}

FIXED_PARAMS: dict[str, Param] = {}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def steer(fx: float, fy: float, heading: float, max_speed: float, max_turn_rate: float, robot_size: float) -> Action:
    """Turn the resultant force into speed and turn rate towards the goal point
    position + robot_size x force (the world turns first, then moves)."""
    mag = math.hypot(fx, fy)
    if mag < 1e-9:
        return Action(0.0, 0.0)
    diff = _wrap(math.atan2(fy, fx) - heading)
    turn = max(-max_turn_rate, min(max_turn_rate, diff))
    left = diff - turn  # misalignment after this tick's turn: don't drive sideways at full speed
    speed = min(max_speed, robot_size * mag) * max(0.0, math.cos(left))
    return Action(speed, turn)


def _wall_force(pos: np.ndarray, arena_radius: float | None, margin: float) -> tuple[float, float]:
    if arena_radius is None:
        return 0.0, 0.0
    r = math.hypot(pos[0], pos[1])
    excess = r - (arena_radius - margin)
    if excess <= 0 or r < 1e-9:
        return 0.0, 0.0
    gain = 2.0 * excess / margin
    return -gain * pos[0] / r, -gain * pos[1] / r


class _Wander:
    """A persistent random heading, re-drawn with a fixed chance per tick."""

    def __init__(self) -> None:
        self.rng = np.random.default_rng(0)
        self.heading = 0.0

    def reset(self, rng: np.random.Generator, heading: float) -> None:
        self.rng = rng
        self.heading = heading

    def step(self, probability: float) -> float:
        if self.rng.random() < probability:
            self.heading = float(self.rng.uniform(-math.pi, math.pi))
        return self.heading


class ForceController:
    """A-CMOMMT (cooperative=True: weights lowered for targets present teammates
    observe) and Local (cooperative=False: every w_lk = 1).

    Resultant = sum_k w_lk f_lk + sum_i g_li (seed section 2.2), plus, when no
    target is in view (the search behaviour), a pull along a wandering heading,
    and near the arena wall a push back inwards. The goal point is the
    position plus robot_size x resultant.
    """

    def __init__(self, name: str, params: dict, cooperative: bool):
        self.name = name
        self.cooperative = cooperative
        self.params = resolve_params(name, params, FORCE_PARAMS)
        self._wander = _Wander()
        self.covered = 0.0

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        self._wander.reset(rng, float(obs.pose[2]))

    def ranges(self, sensing_range: float) -> tuple[float, float, float, float, float]:
        p = self.params
        do3 = p["do3"] or p["predictive_range"] or sensing_range
        do1 = p["do1"] if p["do1"] is not None else 0.4 * sensing_range
        do2 = p["do2"] if p["do2"] is not None else 0.75 * sensing_range
        dr1 = p["dr1"] if p["dr1"] is not None else 0.4 * sensing_range
        dr2 = p["dr2"] if p["dr2"] is not None else 1.0 * sensing_range
        return do1, do2, do3, dr1, dr2

    def forces(self, obs: Observation) -> tuple[float, float, bool]:
        """The resultant (fx, fy) and whether any target exerted a force (sets self.covered:
        1 - the largest weight of a target in view, 0 when none is covered). Python floats
        over the observation's lists (see _forces: numpy's results, bit for bit)."""
        self.covered = 0.0
        p = self.params
        do1, do2, do3, dr1, dr2 = self.ranges(obs.sensing_range)
        pose, offsets, robots = obs.lists()
        px, py = pose[0], pose[1]
        # built once (a plain Observation converts its arrays on every call)
        mates_targets, mates_pos = obs.teammate_lists() if p["predictive_range"] > 0 or self.cooperative else ({}, {})
        if p["predictive_range"] > 0 and mates_targets:
            offsets = list(offsets) + self._predicted(px, py, mates_targets, obs.sensing_range, do3)
        if offsets and not 0 < do1 < do2 < do3:
            # A degenerate force profile (do3 defaults to the sensing range, which a degrade fault
            # or a driver may set to 0): nothing sensed attracts. It raised before, so a robot
            # sent no command for that tick (make chaos's fuzzing found it).
            offsets = []
        k = len(offsets)
        if not k and not robots:
            return 0.0, 0.0, False
        # one hypot call for the targets' and the robots' distances
        xs, ys = zip(*offsets, *robots)
        dist = hypots(xs, ys)
        fx = fy = 0.0
        tracking = False
        if k:  # the profile is valid here: a degenerate one emptied offsets above
            d = dist[:k]
            mag = [attraction(x, do1, do2, do3) for x in d]
            if self.cooperative:
                w = weights([px, py], [[px + o[0], py + o[1]] for o in offsets], mates_targets, mates_pos,
                            p["weight_rule"], p["shared_weight"], p["match_radius"], obs.sensing_range)
                mag = [m * wi for m, wi in zip(mag, w)]
                self.covered = 1.0 - max(w)
            safe = [1e-9 if x < 1e-9 else x for x in d]  # np.maximum(d, 1e-9)
            fx += numpy_sum([m * o[0] / sd for m, o, sd in zip(mag, offsets, safe)])
            fy += numpy_sum([m * o[1] / sd for m, o, sd in zip(mag, offsets, safe)])
            tracking = any(x <= do3 for x in d)
        if robots:
            check_robot_ranges(dr1, dr2)
            d = dist[k:]
            mag = [repulsion(x, dr1, dr2) for x in d]
            safe = [1e-9 if x < 1e-9 else x for x in d]  # np.maximum(d, 1e-9)
            fx += numpy_sum([m * r[0] / sd for m, r, sd in zip(mag, robots, safe)])
            fy += numpy_sum([m * r[1] / sd for m, r, sd in zip(mag, robots, safe)])
        return fx, fy, tracking

    def _predicted(self, px: float, py: float, mates_targets: dict[str, list], sensing_range: float,
                   do3: float) -> list[list[float]]:
        """Targets present teammates broadcast that lie beyond own sensing but within do3, as
        offsets from (px, py).

        A target several teammates report (within match_radius of one already kept, in
        teammate-id order) is kept once: otherwise it would pull as many times as it has
        observers, unlike a target the robot sees itself."""
        off = [[sx - px, sy - py] for _, seen in sorted(mates_targets.items()) for sx, sy in seen]
        if not off:
            return []
        d = hypots([o[0] for o in off], [o[1] for o in off])
        r2 = self.params["match_radius"] ** 2
        kept: list[list[float]] = []
        for (ox, oy), dist in zip(off, d):
            if not (dist > sensing_range and dist <= do3):
                continue
            if not any((ox - kx) * (ox - kx) + (oy - ky) * (oy - ky) <= r2 for kx, ky in kept):
                kept.append([ox, oy])
        return kept

    def act(self, obs: Observation) -> Action:
        p = self.params
        fx, fy, tracking = self.forces(obs)
        pull = 1.0 if not tracking else p["covered_search"] * self.covered
        if pull > 0:
            h = self._wander.step(p["search_turn_probability"])
            fx += pull * p["search_gain"] * math.cos(h)
            fy += pull * p["search_gain"] * math.sin(h)
        pose = obs.lists()[0]
        wx, wy = _wall_force(pose, p["arena_radius"], p["wall_margin"])
        if wx or wy:
            fx, fy = fx + wx, fy + wy
            if not tracking:  # point the wander heading back inside so it does not fight the wall
                self._wander.heading = math.atan2(fy, fx)
        return steer(fx, fy, float(pose[2]), obs.max_speed, obs.max_turn_rate, p["robot_size"])


class RandomController:
    """The paper's random-movement control: full speed along a heading that
    changes to a uniform random one with a fixed chance per tick; turns back
    inwards at the arena wall."""

    name = "random"

    def __init__(self, params: dict):
        self.params = resolve_params("random", params, RANDOM_PARAMS)
        self._wander = _Wander()

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        self._wander.reset(rng, float(obs.pose[2]))

    def act(self, obs: Observation) -> Action:
        p = self.params
        h = self._wander.step(p["heading_change_probability"])
        fx, fy = math.cos(h), math.sin(h)
        wx, wy = _wall_force(obs.pose, p["arena_radius"], p["wall_margin"])
        if wx or wy:
            fx, fy = fx + wx, fy + wy
            self._wander.heading = math.atan2(fy, fx)
        return steer(fx, fy, float(obs.pose[2]), obs.max_speed, obs.max_turn_rate, obs.max_speed)


class FixedController:
    """The paper's fixed-position control: hold the start position."""

    name = "fixed"

    def __init__(self, params: dict):
        self.params = resolve_params("fixed", params, FIXED_PARAMS)

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        pass

    def act(self, obs: Observation) -> Action:
        return Action(0.0, 0.0)
