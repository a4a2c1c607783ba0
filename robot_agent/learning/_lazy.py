"""Lazy (instance-based) memory and the Pessimistic Algorithm (seed section 2.3).

The memory is the sequence of an exploration run: situations s(0..N), the
action a(k) taken from s(k), and the utility U(k) of arriving in s(k)
(+1 if more targets are observed than in s(k-1), -1 if fewer, 0 otherwise).

Probing follows the paper's modified matcher: the n nearest situations are
always used (no maximum distance), no random action, and no stored Q-values.
For the current situation sit:
  S(sit)        = the n memory situations s(k) nearest to sit (k < N, so s(k+1) exists)
  S_follow(sit) = {s(k+1)}
  LB(s(k+1))    = min U(s(m)) over the n memory situations s(m) nearest to s(k+1)
  action        = a(k) of the follower with the largest LB.
LB depends only on the memory, so it is computed once per memory.
Ties, which the paper leaves open: (1) when more memory situations lie at the
n-th distance than fit in S(sit) (with nothing in view every empty situation is
at distance 0), the tied ones are drawn at random from the robot's seeded
generator; without a generator, lowest index first. (2) Among followers with
equal LB, the larger mean utility over the same neighbours wins, then the
source nearest to sit, then (with a generator) a random one of those still equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def nearest_indices(memory: np.ndarray, query: np.ndarray, n: int,
                    rng: np.random.Generator | None = None) -> np.ndarray:
    """Indices of the n rows of memory nearest to query (Euclidean), nearest first.

    Rows tied at the n-th distance are taken by lowest index, or drawn at random
    with ``rng``."""
    diff = memory - query
    d2 = np.einsum("ij,ij->i", diff, diff)
    n = min(n, len(memory))
    # lexsort: primary key distance, secondary key index -> a stable, reproducible order.
    order = np.lexsort((np.arange(len(memory)), d2))
    if rng is None or n == len(memory):
        return order[:n]
    cut = d2[order[n - 1]]
    if d2[order[n]] > cut + 1e-12:  # no tie across the boundary
        return order[:n]
    closer = order[d2[order] < cut - 1e-12]
    tied = np.flatnonzero(np.abs(d2 - cut) <= 1e-12)
    return np.concatenate([closer, rng.choice(tied, size=n - len(closer), replace=False)])


def transition_utility(observed_before: np.ndarray, observed_after: np.ndarray) -> np.ndarray:
    """+1 if the number of observed targets rose, -1 if it fell, 0 if it stayed."""
    return np.sign(np.asarray(observed_after, dtype=float) - np.asarray(observed_before, dtype=float))


@dataclass
class LazyMemory:
    situations: np.ndarray  # (N+1, D)
    actions: np.ndarray  # (N,) action index taken from situations[k]
    observed: np.ndarray  # (N+1,) targets observed in situations[k]

    def __post_init__(self):
        self.situations = np.asarray(self.situations, dtype=float)
        self.actions = np.asarray(self.actions, dtype=np.int64)
        self.observed = np.asarray(self.observed, dtype=np.int64)
        if self.situations.ndim != 2 or len(self.situations) < 2:
            raise ValueError("situations: expected an (N+1, D) array with N >= 1")
        if len(self.actions) != len(self.situations) - 1 or len(self.observed) != len(self.situations):
            raise ValueError("actions must have N entries and observed N+1 for N+1 situations")

    @property
    def size(self) -> int:
        """Situation-action pairs: the paper's memory size."""
        return len(self.actions)

    def utilities(self) -> np.ndarray:
        """U(k) for k = 1..N (index 0 of the result is situation 1)."""
        return transition_utility(self.observed[:-1], self.observed[1:])


class PessimisticPolicy:
    """Chooses the action whose follower situation has the greatest lower bound on utility."""

    def __init__(self, memory: LazyMemory, neighbours: int = 8):
        if neighbours < 1:
            raise ValueError(f"neighbours: expected a positive integer, got {neighbours}")
        self.memory = memory
        self.neighbours = int(neighbours)
        utility = memory.utilities()  # for situations 1..N
        with_utility = memory.situations[1:]
        self._sources = memory.situations[:-1]  # situations that have a follower
        n_sources = len(self._sources)
        self.lower_bound = np.empty(n_sources)
        self.mean_utility = np.empty(n_sources)
        for k in range(n_sources):
            follower = memory.situations[k + 1]
            similar = nearest_indices(with_utility, follower, self.neighbours)
            self.lower_bound[k] = utility[similar].min()
            self.mean_utility[k] = utility[similar].mean()

    def choose(self, situation: np.ndarray, rng: np.random.Generator | None = None) -> tuple[int, int]:
        """(action index, memory index k of the chosen source situation)."""
        situation = np.asarray(situation, dtype=float)
        candidates = nearest_indices(self._sources, situation, self.neighbours, rng)
        diff = self._sources[candidates] - situation
        d2 = np.round(np.einsum("ij,ij->i", diff, diff), 9)
        lb, mean = self.lower_bound[candidates], self.mean_utility[candidates]
        key = np.lexsort((d2, -mean, -lb))
        best = key[0]
        if rng is not None:
            same = key[(lb[key] == lb[best]) & (mean[key] == mean[best]) & (d2[key] == d2[best])]
            best = same[rng.integers(len(same))] if len(same) > 1 else best
        k = int(candidates[best])
        return int(self.memory.actions[k]), k
