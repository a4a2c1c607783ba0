"""The statistics every table of the project reports: a mean with its 95 percent
Student-t interval over seeds, and the paired difference of two rows on the same seeds.

One place for them, so `swarm sim`, `swarm sweep`, `swarm figures` and the benches
(bench/cmommt_eval.py, bench/learning.py) give the same interval for the same scores."""

from __future__ import annotations

import functools
import math
from typing import Iterable

def student_t_two_sided(t: float, df: int) -> float:
    """P(|T| <= t) for Student's t with `df` (a whole number >= 1) degrees of freedom: the
    finite series of Abramowitz & Stegun 26.7.3 (odd df) and 26.7.4 (even df) in
    theta = atan(t / sqrt(df)), exact for whole df (linear in df)."""
    if df < 1 or int(df) != df:
        raise ValueError(f"degrees of freedom {df!r}: a whole number >= 1")
    theta = math.atan(t / math.sqrt(df))
    c2, s = math.cos(theta) ** 2, math.sin(theta)
    if df % 2 == 0:
        term = total = 1.0
        for k in range(2, df, 2):  # (1*3*...*(k-1)) / (2*4*...*k) cos^k
            term *= c2 * (k - 1) / k
            total += term
        return s * total
    if df == 1:
        return 2.0 * theta / math.pi
    term = total = math.cos(theta)
    for k in range(3, df - 1, 2):  # (2*4*...*(k-1)) / (1*3*...*k) cos^k
        term *= c2 * (k - 1) / k
        total += term
    return 2.0 / math.pi * (theta + s * total)


@functools.lru_cache(maxsize=256)
def t_quantile_975(df: int) -> float:
    """The two-sided 95 percent quantile of Student's t (its 97.5th percentile) for `df`
    degrees of freedom, to 1e-12: the series above inverted by bisection."""
    lo, hi = 0.0, 1.0
    while student_t_two_sided(hi, df) < 0.95:
        hi *= 2.0
    while hi - lo > 1e-12 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if student_t_two_sided(mid, df) < 0.95 else (lo, mid)
    return 0.5 * (lo + hi)


def mean_ci95(values: Iterable[float]) -> tuple[float, list[float]]:
    """Mean and its 95 percent Student-t interval [low, high] (a point when fewer than 2 values)."""
    values = [float(v) for v in values]
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, [m, m]
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    t = t_quantile_975(n - 1)
    half = t * sd / math.sqrt(n)
    return m, [m - half, m + half]


def interval(values: Iterable[float]) -> tuple[float, float, float]:
    """(mean, low, high): mean_ci95 flattened, the form the figure tables format."""
    m, (lo, hi) = mean_ci95(values)
    return m, lo, hi


def paired_difference(values: list[float], base: list[float]) -> dict:
    """``values`` minus ``base`` seed by seed (same seeds, same starts): the mean difference, its
    95 percent interval, on how many seeds ``values`` won, and over how many seeds."""
    if len(values) != len(base):
        raise ValueError(f"paired difference of {len(values)} and {len(base)} scores: the seeds must be the same")
    d = [x - y for x, y in zip(values, base)]
    m, ci = mean_ci95(d)
    return {"mean": m, "ci95": ci, "wins": sum(x > 0 for x in d), "seeds": len(d)}


# beyond this many times the seeds run, "more seeds would decide" is no plan: the pair is level
TIE_FACTOR = 10


def seeds_to_decide(mean: float, low: float, high: float, seeds: int) -> float:
    """Seeds at which an interval of this spread would just exclude 0, if the mean stayed where it is
    (the half-width shrinks as one over the root of the seeds)."""
    return seeds * ((high - low) / 2 / abs(mean)) ** 2 if mean else math.inf


MIN_FOR_INTERVAL = 3  # with 2 values t is 12.7: the interval says nothing worth printing


def reported_interval(values: Iterable[float], bounds: tuple[float, float] | None = None) -> dict:
    """A table's mean and 95 percent interval: `ci95` None (and `ci95_note` "n < 3") with fewer
    than MIN_FOR_INTERVAL values; within `bounds` (a fraction's (0, 1)) clipped, `ci95_clipped` True."""
    values = [float(v) for v in values]
    m, (lo, hi) = mean_ci95(values)
    if len(values) < MIN_FOR_INTERVAL:
        return {"mean": m, "ci95": None, "ci95_note": f"n < {MIN_FOR_INTERVAL}", "ci95_clipped": False}
    clipped = False
    if bounds is not None and (lo < bounds[0] or hi > bounds[1]):
        lo, hi, clipped = max(lo, bounds[0]), min(hi, bounds[1]), True
    return {"mean": m, "ci95": [lo, hi], "ci95_note": f"clipped to [{bounds[0]:g}, {bounds[1]:g}]" if clipped else "",
            "ci95_clipped": clipped}
