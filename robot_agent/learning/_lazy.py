"""Lazy (instance-based) memory and the Pessimistic Algorithm (seed section 2.3).

The memory holds N situation-action pairs of exploration, each with the
situation that followed it: (s(k), a(k), s(k+1), U(k+1)), where U of a
situation is +1 if more targets are observed in it than in the one before,
-1 if fewer, 0 otherwise. One exploration run gives consecutive pairs
(``LazyMemory.from_run``); pairs from several runs can be pooled
(``LazyMemory.concatenate``) and a memory of the paper's size drawn from the
pool (``LazyMemory.take``), since the algorithm only ever looks one step ahead.

Probing follows the paper's modified matcher: the n nearest situations are
always used (no maximum distance), no random action, and no stored Q-values.
For the current situation sit:
  S(sit)        = the n memory situations s(k) nearest to sit
  S_follow(sit) = {s(k+1)}
  LB(s(k+1))    = min U(s(m)) over the m memory followers s(m) nearest to s(k+1)
                  (m = bound_neighbours: the paper does not size this set; default n)
  action        = a(k) of the follower with the largest LB.
LB depends only on the memory, so it is computed once per memory.
Ties, which the paper leaves open: (1) for LB, every situation at the n-th
distance counts (with nothing in view all empty situations are at distance 0:
the pessimistic reading takes the worst of all of them, not of the n that
happen to come first). (2) For S(sit), situations tied at the n-th distance are
drawn at random from the robot's seeded generator (without one: lowest index).
(3) Among followers with equal LB (``tie_break``):
  "nearest" (default): the source situation nearest to sit wins, then the one
    the matcher listed first. The seed's modified comparator makes "no random
    selection of actions", and nearness is the matcher's own order.
  "mean" (named option): the larger mean utility over the same neighbours
    wins, then the nearest source, then (with a generator) a random one of
    those still equal. This is an addition beyond the seed: with the lower
    bound -1 for most pairs of a pooled memory, it decides most choices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_TIE = 1e-9


def _distances(memory: np.ndarray, query: np.ndarray) -> np.ndarray:
    diff = memory - query
    return np.einsum("ij,ij->i", diff, diff)


def nearest_indices(memory: np.ndarray, query: np.ndarray, n: int,
                    rng: np.random.Generator | None = None) -> np.ndarray:
    """Indices of the n rows of memory nearest to query (Euclidean), nearest first.

    Rows tied at the n-th distance are taken by lowest index, or drawn at random
    with ``rng``."""
    d2 = _distances(memory, query)
    n = min(n, len(memory))
    # lexsort: primary key distance, secondary key index -> a stable, reproducible order.
    order = np.lexsort((np.arange(len(memory)), d2))
    if rng is None or n == len(memory):
        return order[:n]
    cut = d2[order[n - 1]]
    if d2[order[n]] > cut + _TIE:  # no tie across the boundary
        return order[:n]
    closer = order[d2[order] < cut - _TIE]
    tied = np.flatnonzero(np.abs(d2 - cut) <= _TIE)
    return np.concatenate([closer, rng.choice(tied, size=n - len(closer), replace=False)])


def within_nth_distance(memory: np.ndarray, query: np.ndarray, n: int) -> np.ndarray:
    """Indices of every row no farther from query than its n-th nearest row."""
    d2 = _distances(memory, query)
    n = min(n, len(memory))
    cut = np.partition(d2, n - 1)[n - 1]
    return np.flatnonzero(d2 <= cut + _TIE)


def transition_utility(observed_before: np.ndarray, observed_after: np.ndarray) -> np.ndarray:
    """+1 if the number of observed targets rose, -1 if it fell, 0 if it stayed."""
    return np.sign(np.asarray(observed_after, dtype=float) - np.asarray(observed_before, dtype=float))


@dataclass
class LazyMemory:
    situations: np.ndarray  # (N, D) s(k): situations an action was taken from
    actions: np.ndarray  # (N,) a(k)
    followers: np.ndarray  # (N, D) s(k+1)
    utilities: np.ndarray  # (N,) U(s(k+1))
    # (N,) optional: sum over j >= 0 of discount**j U(s(k+1+j)) within the run, the
    # "more elaborate" utility the paper allows (a Monte-Carlo Q-value of the stored run)
    returns: np.ndarray | None = None

    def __post_init__(self):
        self.situations = np.asarray(self.situations, dtype=float)
        self.followers = np.asarray(self.followers, dtype=float)
        self.actions = np.asarray(self.actions, dtype=np.int64)
        self.utilities = np.asarray(self.utilities, dtype=float)
        if self.situations.ndim != 2 or len(self.situations) < 1:
            raise ValueError("situations: expected an (N, D) array with N >= 1")
        n = len(self.situations)
        if self.followers.shape != self.situations.shape:
            raise ValueError(f"followers: expected shape {self.situations.shape}, got {self.followers.shape}")
        if self.actions.shape != (n,) or self.utilities.shape != (n,):
            raise ValueError(f"actions and utilities: expected {n} entries each")
        if not np.isin(self.utilities, (-1.0, 0.0, 1.0)).all():
            raise ValueError("utilities: expected values in {-1, 0, +1}")
        if self.returns is not None:
            self.returns = np.asarray(self.returns, dtype=float)
            if self.returns.shape != (n,):
                raise ValueError(f"returns: expected {n} entries")

    @classmethod
    def from_run(cls, situations: np.ndarray, actions: np.ndarray, observed: np.ndarray,
                 discount: float | None = None) -> "LazyMemory":
        """The pairs of one run: situations s(0..N), a(0..N-1), targets observed in s(0..N).
        With ``discount``, also the discounted returns of U along the run."""
        situations = np.asarray(situations, dtype=float)
        observed = np.asarray(observed)
        if situations.ndim != 2 or len(situations) < 2:
            raise ValueError("situations: expected an (N+1, D) array with N >= 1")
        if len(actions) != len(situations) - 1 or len(observed) != len(situations):
            raise ValueError("actions must have N entries and observed N+1 for N+1 situations")
        u = transition_utility(observed[:-1], observed[1:])
        returns = None
        if discount is not None:
            if not 0.0 <= discount < 1.0:
                raise ValueError(f"discount: expected a value in [0, 1), got {discount}")
            returns = np.empty(len(u))
            acc = 0.0
            for k in range(len(u) - 1, -1, -1):
                acc = u[k] + discount * acc
                returns[k] = acc
        return cls(situations[:-1], actions, situations[1:], u, returns)

    @classmethod
    def concatenate(cls, memories: list["LazyMemory"]) -> "LazyMemory":
        fields = [np.concatenate([getattr(m, f) for m in memories])
                  for f in ("situations", "actions", "followers", "utilities")]
        has_returns = all(m.returns is not None for m in memories)
        return cls(*fields, np.concatenate([m.returns for m in memories]) if has_returns else None)

    def take(self, index: np.ndarray) -> "LazyMemory":
        index = np.asarray(index, dtype=np.int64)
        return LazyMemory(self.situations[index], self.actions[index], self.followers[index], self.utilities[index],
                          None if self.returns is None else self.returns[index])

    @property
    def size(self) -> int:
        """Situation-action pairs: the paper's memory size."""
        return len(self.actions)

    def counts(self) -> dict[str, int]:
        return {"gains": int((self.utilities > 0).sum()), "losses": int((self.utilities < 0).sum()),
                "unchanged": int((self.utilities == 0).sum())}


class PessimisticPolicy:
    """Chooses the action whose follower situation has the greatest lower bound on utility."""

    UTILITIES = ("reinforcement", "return")
    TIE_BREAKS = ("nearest", "mean")

    def __init__(self, memory: LazyMemory, neighbours: int = 8, utility: str = "reinforcement",
                 bound_neighbours: int | None = None, tie_break: str = "nearest"):
        # The paper gives n for S(sit) only; the size of S(s(k)), the neighbourhood a
        # lower bound is taken over, is left open (default: the same n).
        bound_neighbours = neighbours if bound_neighbours is None else bound_neighbours
        for field_name, value in (("neighbours", neighbours), ("bound_neighbours", bound_neighbours)):
            if value < 1:
                raise ValueError(f"{field_name}: expected a positive integer, got {value}")
        if utility not in self.UTILITIES:
            raise ValueError(f"utility: expected one of {', '.join(self.UTILITIES)}, got {utility!r}")
        if tie_break not in self.TIE_BREAKS:
            raise ValueError(f"tie_break: expected one of {', '.join(self.TIE_BREAKS)}, got {tie_break!r}")
        self.tie_break = tie_break
        if utility == "return" and memory.returns is None:
            raise ValueError("utility: 'return' needs a memory with returns (explore with a discount)")
        self.memory = memory
        self.neighbours = int(neighbours)
        self.bound_neighbours = int(bound_neighbours)
        self.utility = utility
        values = memory.utilities if utility == "reinforcement" else memory.returns
        self.lower_bound = np.empty(memory.size)
        self.mean_utility = np.empty(memory.size)
        for k in range(memory.size):
            similar = within_nth_distance(memory.followers, memory.followers[k], self.bound_neighbours)
            u = values[similar]
            self.lower_bound[k] = u.min()
            self.mean_utility[k] = u.mean()

    def choose(self, situation: np.ndarray, rng: np.random.Generator | None = None) -> tuple[int, int]:
        """(action index, memory index k of the chosen source situation)."""
        situation = np.asarray(situation, dtype=float)
        sources = self.memory.situations
        candidates = nearest_indices(sources, situation, self.neighbours, rng)
        d2 = np.round(_distances(sources[candidates], situation), 9)
        lb, mean = self.lower_bound[candidates], self.mean_utility[candidates]
        if self.tie_break == "nearest":
            best = np.lexsort((np.arange(len(candidates)), d2, -lb))[0]
            k = int(candidates[best])
            return int(self.memory.actions[k]), k
        key = np.lexsort((d2, -mean, -lb))
        best = key[0]
        if rng is not None:
            same = key[(lb[key] == lb[best]) & (mean[key] == mean[best]) & (d2[key] == d2[best])]
            best = same[rng.integers(len(same))] if len(same) > 1 else best
        k = int(candidates[best])
        return int(self.memory.actions[k]), k
