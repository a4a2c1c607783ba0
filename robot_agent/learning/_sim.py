"""The training world: B independent CMOMMT worlds stepped at once.

It is an adapter over world_service's BatchedCmommt, the core the world process
runs, so a policy is trained on the physics and sensing it is evaluated on (a
separate stand-in with its own physics used to live here; it had drifted from the
core and was never used).
"""

from __future__ import annotations

import numpy as np


class CoreTrainingWorld:
    """B worlds over world_service's BatchedCmommt, so training sees exactly the physics
    and sensing the evaluated robots see (positions as (..., 2) arrays for the features)."""

    def __init__(self, batch: int, robots: int, targets: int, rng: np.random.Generator,
                 arena_radius: float = 5000.0, sensing_range: float = 1000.0, max_speed: float = 40.0,
                 max_turn_rate: float = np.pi, target_speed: float = 20.0,
                 heading_change_probability: float = 0.05):
        from world_service import BatchedCmommt, CmommtParams

        self.batch, self.n_robots, self.n_targets = batch, robots, targets
        self.rng = rng
        self.arena_radius = float(arena_radius)
        self.sensing_range = float(sensing_range)
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        params = CmommtParams(robots=robots, targets=targets, arena_radius=arena_radius, target_speed=target_speed,
                              heading_change_probability=heading_change_probability)
        self.core = BatchedCmommt(params, worlds=batch)
        self.core.max_speed[:] = max_speed
        self.core.max_turn_rate[:] = max_turn_rate
        self.core.sensing_range[:] = sensing_range
        self.reset()

    def reset(self, worlds: np.ndarray | None = None) -> None:
        if worlds is not None:
            raise NotImplementedError("the core resets every world at once")
        self.readings = self.core.reset(self.rng.integers(0, 2**63 - 1, size=self.batch))

    @property
    def robot_heading(self) -> np.ndarray:
        return self.core.robot_heading

    @property
    def robot_pos(self) -> np.ndarray:
        p = self.core.robot_pos
        return np.stack([p.real, p.imag], axis=-1)

    @property
    def target_pos(self) -> np.ndarray:
        p = self.core.target_pos
        return np.stack([p.real, p.imag], axis=-1)

    def place_robot(self, world: int, robot: int, xy: np.ndarray) -> None:
        self.core.robot_pos[world, robot] = complex(xy[0], xy[1])
        self.readings = self.core.observe()

    def _split(self, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
        off = self.readings.offsets[:, :, lo:hi]
        return np.stack([off.real, off.imag], axis=-1), self.readings.detected[:, :, lo:hi]

    def target_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        return self._split(0, self.n_targets)

    def robot_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        return self._split(self.n_targets, self.n_targets + self.n_robots)

    def rings(self) -> tuple[np.ndarray, np.ndarray]:
        return self.readings.target_ring, self.readings.robot_ring

    def observed_fraction(self) -> np.ndarray:
        return self.readings.observing.any(axis=1).mean(axis=-1) if self.n_targets else np.zeros(self.batch)

    def step(self, speed: np.ndarray, turn_rate: np.ndarray) -> None:
        self.readings = self.core.step(np.asarray(speed, float), np.asarray(turn_rate, float))


def make_training_world(batch: int, robots: int, targets: int, rng: np.random.Generator, **world):
    """B worlds of `robots` robots and `targets` targets; `world` sets CoreTrainingWorld's keyword
    parameters (arena_radius, sensing_range, max_speed, ...)."""
    return CoreTrainingWorld(batch, robots, targets, rng, **world)
