"""A-CMOMMT force magnitudes and target weights (seed section 2.2, docs/parameters.md).

The printed piecewise formulas of section 2.2 are damaged; docs/parameters.md fixes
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

from collections.abc import Sequence

import numpy as np

WEIGHT_RULES = ("nearby", "shared", "closer", "count")

# The controller's arithmetic runs on Python floats over the few entries a robot sees (at
# these sizes numpy's cost per call exceeds the work), and gives numpy's results bit for
# bit: + - * / and comparisons are the same IEEE operations; a distance is numpy's hypot
# (math.hypot rounds differently now and then), one call per list; a sum is numpy_sum.


def hypots(xs: Sequence[float], ys: Sequence[float]) -> list[float]:
    """np.hypot elementwise (the library's hypot, as the vectorised code used)."""
    if not xs:
        return []
    return np.hypot(xs, ys).tolist()


_PAIRWISE_EXACT_UP_TO = 8192  # numpy reduces in buffers of this many; beyond, ask numpy


def numpy_sum(values: list[float]) -> float:
    """float(np.sum(values)) for float64 values, computed in Python: numpy's pairwise
    summation (below 8 values one after the other from 0.0; up to 128 eight partial sums;
    above, the halves at a multiple of 8), so that a sum does not change by a rounding when
    the arrays it came from become lists."""
    n = len(values)
    if n < 8:  # the common case, inlined
        res = 0.0
        for v in values:
            res += v
        return res
    if n > _PAIRWISE_EXACT_UP_TO:
        return float(np.sum(np.asarray(values, dtype=float)))
    return _pairwise(values, 0, n)


def _pairwise(a: list[float], lo: int, n: int) -> float:
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3, r4, r5, r6, r7 = a[lo:lo + 8]
        i = 8
        whole = n - n % 8
        while i < whole:
            j = lo + i
            r0 += a[j]
            r1 += a[j + 1]
            r2 += a[j + 2]
            r3 += a[j + 3]
            r4 += a[j + 4]
            r5 += a[j + 5]
            r6 += a[j + 6]
            r7 += a[j + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        for j in range(lo + i, lo + n):
            res += a[j]
        return res
    half = n // 2
    half -= half % 8
    return _pairwise(a, lo, half) + _pairwise(a, lo + half, n - half)


def check_target_ranges(do1: float, do2: float, do3: float) -> None:
    if not 0 < do1 < do2 < do3:
        raise ValueError(f"need 0 < do1 < do2 < do3, got do1={do1}, do2={do2}, do3={do3}")


def check_robot_ranges(dr1: float, dr2: float) -> None:
    if not 0 < dr1 < dr2:
        raise ValueError(f"need 0 < dr1 < dr2, got dr1={dr1}, dr2={dr2}")


def attraction(d: float, do1: float, do2: float, do3: float) -> float:
    """|f_lk| at one distance (ranges checked by the caller: check_target_ranges)."""
    if d <= do1:
        return d / do1 - 1.0
    if d <= do2:
        return (d - do1) / (do2 - do1)
    if d <= do3:
        return (do3 - d) / (do3 - do2)
    return 0.0


def repulsion(d: float, dr1: float, dr2: float) -> float:
    """|g_li| at one distance (ranges checked by the caller: check_robot_ranges); never positive."""
    if d <= dr1:
        return -1.0
    if d <= dr2:
        return (d - dr2) / (dr2 - dr1)
    return 0.0


def target_attraction(d: np.ndarray | float, do1: float, do2: float, do3: float) -> np.ndarray:
    """|f_lk| for distance(s) d (vectorised)."""
    check_target_ranges(do1, do2, do3)
    d = np.asarray(d, dtype=float)
    return np.array([attraction(x, do1, do2, do3) for x in d.ravel().tolist()], dtype=float).reshape(d.shape)


def robot_repulsion(d: np.ndarray | float, dr1: float, dr2: float) -> np.ndarray:
    """|g_li| for distance(s) d (vectorised); never positive."""
    check_robot_ranges(dr1, dr2)
    d = np.asarray(d, dtype=float)
    return np.array([repulsion(x, dr1, dr2) for x in d.ravel().tolist()], dtype=float).reshape(d.shape)


def target_weights(own_position: np.ndarray, targets_abs: np.ndarray, teammate_targets: dict[str, np.ndarray],
                   teammate_positions: dict[str, np.ndarray], rule: str, shared_weight: float,
                   match_radius: float, nearby_range: float | None = None) -> np.ndarray:
    """w_lk for each target this robot sees (rows of targets_abs, world frame): weights() on arrays."""
    own = np.asarray(own_position, dtype=float).tolist()
    targets = np.asarray(targets_abs, dtype=float).reshape(-1, 2).tolist()
    mates = {k: np.asarray(v, dtype=float).reshape(-1, 2).tolist() for k, v in teammate_targets.items()}
    positions = {k: np.asarray(v, dtype=float).tolist() for k, v in teammate_positions.items()}
    return np.array(weights(own, targets, mates, positions, rule, shared_weight, match_radius, nearby_range),
                    dtype=float)


# A squared distance this far (relatively) from the squared range decides "beyond the range"
# as hypot would: hypot and x*x + y*y are each within a few ulps of the true values.
_GUARD = 1e-9


def weights(own_position: list[float], targets_abs: list[list[float]], teammate_targets: dict[str, list],
            teammate_positions: dict[str, list], rule: str, shared_weight: float,
            match_radius: float, nearby_range: float | None = None) -> list[float]:
    """w_lk for each target this robot sees (targets_abs: [x, y] in the world frame).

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
    ones = [1.0] * k
    if k == 0 or not teammate_targets:
        return ones
    ox, oy = own_position[0], own_position[1]
    r2 = match_radius * match_radius
    # Who counts first: of a hundred teammates a few are nearby, and the match below is
    # the costly part (the same weights either way: a teammate that does not count adds nothing).
    counted = teammate_targets
    if rule == "nearby":
        if nearby_range is None or not teammate_positions:
            return ones
        counted = {}
        near2 = nearby_range * nearby_range
        lo, hi = near2 * (1 - _GUARD), near2 * (1 + _GUARD)
        for rid, seen in teammate_targets.items():  # any order gives the same counts
            if not seen:
                continue  # sees nothing: counts for nothing wherever it is
            pos = teammate_positions.get(rid)
            if pos is None:
                continue
            dx, dy = pos[0] - ox, pos[1] - oy
            s = dx * dx + dy * dy
            if s > hi or (not s < lo and hypots([dx], [dy])[0] > nearby_range):
                continue  # beyond the range (hypot(dx, dy) > nearby_range)
            counted[rid] = seen
    own_dist = hypots([x - ox for x, _ in targets_abs], [y - oy for _, y in targets_abs]) if rule == "closer" else ()
    observers = [0] * k
    for rid, seen in counted.items():
        if len(seen) == 0:
            continue
        pos = None
        if rule in ("closer", "nearby"):
            pos = teammate_positions.get(rid)
            if pos is None:
                continue
        if rule == "closer":
            px, py = pos[0], pos[1]
            theirs = hypots([x - px for x, _ in targets_abs], [y - py for _, y in targets_abs])
        for i, (tx, ty) in enumerate(targets_abs):
            if rule == "closer" and not theirs[i] < own_dist[i]:
                continue
            for sx, sy in seen:
                dx, dy = tx - sx, ty - sy
                if dx * dx + dy * dy <= r2:
                    observers[i] += 1
                    break
    if rule == "count":
        return np.power(shared_weight, np.asarray(observers, dtype=float)).tolist()  # numpy's pow, as before
    return [shared_weight if n > 0 else 1.0 for n in observers]
