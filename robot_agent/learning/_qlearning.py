"""Tabular Q-learning (seed Table 1, eq. 1) over a finite set of states and actions."""

from __future__ import annotations

import numpy as np


class QTable:
    """Q(s, a) initialised to 0, updated by eq. 1 with a constant learning rate."""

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

    def update(self, state: int, action: int, reward: float, next_state: int | None) -> float:
        """Q(s,a) <- (1-alpha) Q(s,a) + alpha (r + gamma max_a' Q(s',a')); no bootstrap at a trial's end."""
        future = 0.0 if next_state is None else self.gamma * float(self.values[next_state].max())
        q = (1.0 - self.alpha) * self.values[state, action] + self.alpha * (reward + future)
        self.values[state, action] = q
        self.visits[state, action] += 1
        return q

    def greedy(self, state: int) -> int:
        """The best action; ties go to the lowest index, so a policy is a pure function of the table."""
        return int(np.argmax(self.values[state]))

    def epsilon_greedy(self, state: int, epsilon: float, rng: np.random.Generator) -> int:
        if rng.random() < epsilon:
            return int(rng.integers(self.values.shape[1]))
        row = self.values[state]
        best = np.flatnonzero(row == row.max())
        # Random tie-break while learning, so an untried row does not always pick action 0.
        return int(best[rng.integers(len(best))]) if len(best) > 1 else int(best[0])
