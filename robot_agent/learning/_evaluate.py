"""Score controllers in the training world: the fast in-process check used by
tests and as the bench's fallback when the real world core is not available."""

from __future__ import annotations

from typing import Callable

import numpy as np

from robot_agent.controllers._base import Action, Observation

from ._features import ring_from_offsets
from ._sim import make_training_world


class RandomWalk:
    """Reference policy: full speed, a new random heading with probability 0.05 per tick."""

    name = "random-walk"

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        self.rng = rng
        self.turn_next = 0.0

    def act(self, obs: Observation) -> Action:
        turn = float(self.rng.uniform(-np.pi, np.pi)) if self.rng.random() < 0.05 else 0.0
        return Action(float(obs.max_speed), float(np.clip(turn, -obs.max_turn_rate, obs.max_turn_rate)))


def observations(w, tick: int) -> list[Observation]:
    toff, tvis = w.target_offsets()
    roff, rvis = w.robot_offsets()
    tring = ring_from_offsets(toff, tvis, w.sensing_range)
    rring = ring_from_offsets(roff, rvis, w.sensing_range)
    out = []
    for r in range(w.n_robots):
        pose = np.array([w.robot_pos[0, r, 0], w.robot_pos[0, r, 1], w.robot_heading[0, r]])
        out.append(Observation(tick=tick, time=float(tick), pose=pose, targets=toff[0, r][tvis[0, r]],
                               robots=roff[0, r][rvis[0, r]], target_ring=tring[0, r], robot_ring=rring[0, r],
                               sensing_range=w.sensing_range, max_speed=w.max_speed,
                               max_turn_rate=w.max_turn_rate))
    return out


def evaluate(make: Callable[[], object], seed: int, robots: int = 10, targets: int = 10,
             ticks: int = 1000) -> float:
    """Mean fraction of targets observed by at least one robot over the run."""
    rng = np.random.default_rng(seed)
    w = make_training_world(1, robots, targets, rng)
    controllers = [make() for _ in range(robots)]
    obs = observations(w, 0)
    for i, (c, o) in enumerate(zip(controllers, obs)):
        c.reset(np.random.default_rng([seed, i]), o)
    total = 0.0
    for t in range(ticks):
        total += float(w.observed_fraction()[0])
        acts = [c.act(o) for c, o in zip(controllers, obs)]
        w.step(np.array([[a.speed for a in acts]]), np.array([[a.turn_rate for a in acts]]))
        obs = observations(w, t + 1)
    return total / ticks
