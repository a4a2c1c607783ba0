"""A-CMOMMT force magnitudes and target weights (seed section 2.2, DESIGN.md).

The printed piecewise formulas of section 2.2 are damaged; DESIGN.md fixes
the continuous piecewise-linear reading used here. Positive = attraction
towards the other entity, negative = repulsion; ``d`` is the distance.

Target attraction ``|f_lk|`` (parameters 0 < do1 < do2 < do3)::

    d <= do1          d/do1 - 1                 -1 at d=0 up to 0 at do1 (too close: back off)
    do1 < d <= do2    (d - do1)/(do2 - do1)     0 up to 1 (pull harder as it drifts away)
    do2 < d <= do3    (do3 - d)/(do3 - do2)     1 down to 0 (about to be lost: others matter more)
    d > do3           0

do3 is the sensing range unless a predictive range is configured.

Robot repulsion ``|g_li|`` (parameters 0 < dr1 < dr2)::

    d <= dr1          -1
    dr1 < d <= dr2    (d - dr2)/(dr2 - dr1)     -1 up to 0
    d > dr2           0

Both are continuous, so a robot's heading never jumps when an entity
crosses a breakpoint.
"""

from __future__ import annotations

import numpy as np

WEIGHT_RULES = ("nearby", "shared", "closer", "count")


def target_attraction(d: np.ndarray | float, do1: float, do2: float, do3: float) -> np.ndarray:
    """|f_lk| for distance(s) d (vectorised)."""
    if not 0 < do1 < do2 < do3:
        raise ValueError(f"need 0 < do1 < do2 < do3, got do1={do1}, do2={do2}, do3={do3}")
    d = np.asarray(d, dtype=float)
    return np.where(
        d <= do1, d / do1 - 1.0,
        np.where(d <= do2, (d - do1) / (do2 - do1),
                 np.where(d <= do3, (do3 - d) / (do3 - do2), 0.0)))


def robot_repulsion(d: np.ndarray | float, dr1: float, dr2: float) -> np.ndarray:
    """|g_li| for distance(s) d (vectorised); never positive."""
    if not 0 < dr1 < dr2:
        raise ValueError(f"need 0 < dr1 < dr2, got dr1={dr1}, dr2={dr2}")
    d = np.asarray(d, dtype=float)
    return np.where(d <= dr1, -1.0, np.where(d <= dr2, (d - dr2) / (dr2 - dr1), 0.0))


def target_weights(own_position: np.ndarray, targets_abs: np.ndarray, teammate_targets: dict[str, np.ndarray],
                   teammate_positions: dict[str, np.ndarray], rule: str, shared_weight: float,
                   match_radius: float, nearby_range: float | None = None) -> np.ndarray:
    """w_lk for each target this robot sees (rows of targets_abs, world frame).

    A target counts as observed by a teammate when one of the target positions
    that teammate broadcast (observed_targets, only teammates in robots_present
    are passed in) lies within ``match_radius`` of it: robots cannot tell
    targets apart, and a broadcast is up to 1/rho old, so identity is by
    proximity. The rules:

    - ``nearby`` (the seed's literal w_lk, the default): w = shared_weight if the
      target is in the field of view of another *nearby* robot, else 1. Nearby =
      its broadcast position is within ``nearby_range`` (the sensing range) of
      this robot; a teammate without a broadcast position does not count.
    - ``shared``: w = shared_weight if any present teammate observes it, else 1.
    - ``closer``: as shared, but only teammates nearer to the target than this
      robot (by their broadcast position) count, so that of two robots on one
      target the nearer keeps it and the farther is freed for others.
    - ``count``: w = shared_weight ** (number of present teammates observing it).
    """
    k = len(targets_abs)
    weights = np.ones(k)
    if k == 0 or not teammate_targets:
        return weights
    own_dist = np.hypot(*(targets_abs - own_position).T) if k else np.zeros(0)
    observers = np.zeros(k)
    r2 = match_radius * match_radius
    # Who counts first: of a hundred teammates a few are nearby, and the match below is
    # the costly part (the same weights either way: a teammate that does not count adds nothing).
    counted = teammate_targets
    if rule == "nearby":
        if nearby_range is None:
            return weights
        # one vectorised distance per teammate (elementwise the same hypot as one at a time)
        ids = list(teammate_positions)
        if not ids:
            return weights
        off = np.array(list(teammate_positions.values()), dtype=float).reshape(-1, 2) - own_position
        far = np.hypot(off[:, 0], off[:, 1]) > nearby_range
        # in teammate_positions' order; any order gives the same counts (whole numbers added)
        counted = {rid: teammate_targets[rid] for rid in (ids[i] for i in np.flatnonzero(~far))
                   if rid in teammate_targets}
    for rid, seen in counted.items():
        if len(seen) == 0:
            continue
        if rule in ("closer", "nearby"):
            pos = teammate_positions.get(rid)
            if pos is None:
                continue
        diff = targets_abs[:, None, :] - seen[None, :, :]
        hit = ((diff * diff).sum(axis=2) <= r2).any(axis=1)
        if rule == "closer":
            hit &= np.hypot(*(targets_abs - pos).T) < own_dist
        observers += hit
    if rule == "count":
        return shared_weight ** observers
    return np.where(observers > 0, shared_weight, 1.0)
