"""Tabular Q-learning (seed Table 1, eq. 1) over a finite set of states and actions,
with the semi-Markov form VQQL needs (seed 2.4.1).

A VQQL macro-action runs until the quantised state changes, so one transition
can last many ticks. The seed: the agent "updates its policy taking into
account the region in which it arrives and the time that it has taken". The
semi-Markov (SMDP) reading of eq. 1 discounts the next state's value by the
duration tau of the macro-action::

    Q(s,a) <- (1 - alpha) Q(s,a) + alpha (r + gamma**tau max_a' Q(s',a'))

tau = 1 is eq. 1 as printed (the ``one-step`` update, a named option).
"""

from __future__ import annotations

import numpy as np


def smdp_target(reward: float, gamma: float, duration: float, next_max: float | None) -> float:
    """r + gamma**duration * max_a' Q(s', a'); no bootstrap (next_max None) at a trial's end."""
    return float(reward) + (0.0 if next_max is None else float(gamma) ** float(duration) * float(next_max))


class QTable:
    """Q(s, a) initialised to 0, updated by eq. 1 (SMDP form) with a constant learning rate."""

    def __init__(self, n_states: int, n_actions: int, alpha: float = 0.05, gamma: float = 0.6):
        if n_states < 1 or n_actions < 1:
            raise ValueError(f"n_states and n_actions must be positive, got {n_states}, {n_actions}")
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha: expected 0 < alpha <= 1, got {alpha}")
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma: expected 0 <= gamma <= 1, got {gamma}")
        self.values = np.zeros((n_states, n_actions))
        self.visits = np.zeros((n_states, n_actions), dtype=np.int64)
        self.alpha = float(alpha)
        self.gamma = float(gamma)

    def update(self, state: int, action: int, reward: float, next_state: int | None,
               duration: float = 1.0) -> float:
        """Q(s,a) <- (1-alpha) Q(s,a) + alpha (r + gamma**duration max_a' Q(s',a'))."""
        if duration < 0:
            raise ValueError(f"duration: expected a non-negative time, got {duration}")
        next_max = None if next_state is None else float(self.values[next_state].max())
        q = (1.0 - self.alpha) * self.values[state, action] + self.alpha * smdp_target(
            reward, self.gamma, duration, next_max)
        self.values[state, action] = q
        self.visits[state, action] += 1
        return q

    def greedy(self, state: int) -> int:
        """The best action; ties go to the lowest index, so a policy is a pure function of the table."""
        return int(np.argmax(self.values[state]))

    def epsilon_greedy(self, state: int, epsilon: float, rng: np.random.Generator) -> int:
        if rng.random() < epsilon:
            return int(rng.integers(self.values.shape[1]))
        return greedy_random_tie(self.values[state], rng)


def greedy_random_tie(row: np.ndarray, rng: np.random.Generator) -> int:
    """argmax with ties drawn at random: an untried row (all 0) gives a uniformly random
    action, as it does while learning, instead of always the first one ("go North")."""
    best = np.flatnonzero(row == row.max())
    return int(best[rng.integers(len(best))]) if len(best) > 1 else int(best[0])
