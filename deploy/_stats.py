"""The statistics every table of the project reports: a mean with its 95 percent
Student-t interval over seeds, and the paired difference of two rows on the same seeds.

One place for them, so `swarm sim`, `swarm sweep`, `swarm figures` and the benches
(bench/cmommt_eval.py, bench/learning.py) give the same interval for the same scores."""

from __future__ import annotations

import math
from typing import Iterable

# two-sided 97.5 percent quantiles of Student's t for 1..30 degrees of freedom; 1.96 beyond
_T975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131,
         2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042]


def mean_ci95(values: Iterable[float]) -> tuple[float, list[float]]:
    """Mean and its 95 percent Student-t interval [low, high] (a point when fewer than 2 values)."""
    values = [float(v) for v in values]
    n = len(values)
    m = sum(values) / n
    if n < 2:
        return m, [m, m]
    sd = math.sqrt(sum((v - m) ** 2 for v in values) / (n - 1))
    t = _T975[n - 2] if n - 1 <= len(_T975) else 1.96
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
