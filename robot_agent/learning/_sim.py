"""A batched CMOMMT world for training: B independent worlds stepped at once.

The physics follow DESIGN.md's fixed parameters (disc arena, 360-degree
sensing, targets at constant speed changing heading with probability 0.05 per
tick and reflecting at the wall; robots turn by at most max_turn_rate, then
move forward by at most max_speed). Robots are clamped inside the disc.
``CoreTrainingWorld`` (below) gives the same interface over world_service's
BatchedCmommt and is what training uses; ``TrainingWorld`` is kept as an
independent stand-in (tests compare the two).
"""

from __future__ import annotations

import numpy as np

from ._features import ring_from_offsets, wrap_angle


class TrainingWorld:
    def __init__(self, batch: int, robots: int, targets: int, rng: np.random.Generator,
                 arena_radius: float = 5000.0, sensing_range: float = 1000.0, max_speed: float = 40.0,
                 max_turn_rate: float = np.pi, target_speed: float = 20.0,
                 heading_change_probability: float = 0.05):
        self.batch, self.n_robots, self.n_targets = batch, robots, targets
        self.rng = rng
        self.arena_radius = float(arena_radius)
        self.sensing_range = float(sensing_range)
        self.max_speed = float(max_speed)
        self.max_turn_rate = float(max_turn_rate)
        self.target_speed = float(target_speed)
        self.heading_change_probability = float(heading_change_probability)
        self.target_speeds = np.full((batch, targets), self.target_speed)
        self.reset()

    def uniform_in_disc(self, shape: tuple) -> np.ndarray:
        r = self.arena_radius * np.sqrt(self.rng.random(shape))
        a = self.rng.uniform(0, 2 * np.pi, shape)
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)

    def reset(self, worlds: np.ndarray | None = None) -> None:
        if worlds is None:
            worlds = np.arange(self.batch)
        worlds = np.asarray(worlds)
        n = len(worlds)
        if not hasattr(self, "robot_pos"):
            self.robot_pos = np.zeros((self.batch, self.n_robots, 2))
            self.robot_heading = np.zeros((self.batch, self.n_robots))
            self.target_pos = np.zeros((self.batch, self.n_targets, 2))
            self.target_heading = np.zeros((self.batch, self.n_targets))
        self.robot_pos[worlds] = self.uniform_in_disc((n, self.n_robots))
        self.robot_heading[worlds] = self.rng.uniform(-np.pi, np.pi, (n, self.n_robots))
        self.target_pos[worlds] = self.uniform_in_disc((n, self.n_targets))
        self.target_heading[worlds] = self.rng.uniform(-np.pi, np.pi, (n, self.n_targets))

    # --- perception --------------------------------------------------------
    def target_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(B, R, T, 2) offsets robot -> target, and (B, R, T) in range."""
        off = self.target_pos[:, None, :, :] - self.robot_pos[:, :, None, :]
        return off, np.hypot(off[..., 0], off[..., 1]) <= self.sensing_range

    def robot_offsets(self) -> tuple[np.ndarray, np.ndarray]:
        """(B, R, R, 2) offsets robot -> other robot, and (B, R, R) in range (never self)."""
        off = self.robot_pos[:, None, :, :] - self.robot_pos[:, :, None, :]
        vis = np.hypot(off[..., 0], off[..., 1]) <= self.sensing_range
        vis &= ~np.eye(self.n_robots, dtype=bool)[None]
        return off, vis

    def rings(self) -> tuple[np.ndarray, np.ndarray]:
        toff, tvis = self.target_offsets()
        roff, rvis = self.robot_offsets()
        return ring_from_offsets(toff, tvis, self.sensing_range), ring_from_offsets(roff, rvis, self.sensing_range)

    def place_robot(self, world: int, robot: int, xy: np.ndarray) -> None:
        self.robot_pos[world, robot] = xy

    def observed_fraction(self) -> np.ndarray:
        """(B,) fraction of targets seen by at least one robot: the CMOMMT score per tick."""
        _, vis = self.target_offsets()
        return vis.any(axis=1).mean(axis=-1) if self.n_targets else np.zeros(self.batch)

    # --- dynamics ----------------------------------------------------------
    def step(self, speed: np.ndarray, turn_rate: np.ndarray) -> None:
        turn = np.clip(turn_rate, -self.max_turn_rate, self.max_turn_rate)
        self.robot_heading = wrap_angle(self.robot_heading + turn)
        v = np.clip(speed, 0.0, self.max_speed)
        self.robot_pos += v[..., None] * np.stack([np.cos(self.robot_heading), np.sin(self.robot_heading)], -1)
        r = np.hypot(self.robot_pos[..., 0], self.robot_pos[..., 1])
        out = r > self.arena_radius
        if out.any():
            self.robot_pos[out] *= (self.arena_radius / r[out])[:, None]
        change = self.rng.random(self.target_heading.shape) < self.heading_change_probability
        self.target_heading = np.where(change, self.rng.uniform(-np.pi, np.pi, self.target_heading.shape),
                                       self.target_heading)
        direction = np.stack([np.cos(self.target_heading), np.sin(self.target_heading)], -1)
        self.target_pos += self.target_speeds[..., None] * direction
        r = np.hypot(self.target_pos[..., 0], self.target_pos[..., 1])
        out = r > self.arena_radius
        if out.any():
            # Reflect the heading about the wall's normal and put the target back inside.
            p = self.target_pos[out]
            normal = p / r[out][:, None]
            d = direction[out]
            d = d - 2.0 * np.sum(d * normal, axis=1)[:, None] * normal
            self.target_heading[out] = np.arctan2(d[:, 1], d[:, 0])
            self.target_pos[out] = normal * (2.0 * self.arena_radius - r[out])[:, None]


class CoreTrainingWorld:
    """The same interface as ``TrainingWorld`` over world_service's BatchedCmommt,
    so training sees exactly the physics and sensing the evaluated robots see."""

    def __init__(self, batch: int, robots: int, targets: int, rng: np.random.Generator,
                 arena_radius: float = 5000.0, sensing_range: float = 1000.0, max_speed: float = 40.0,
                 max_turn_rate: float = np.pi, target_speed: float = 20.0,
                 heading_change_probability: float = 0.05):
        from world_service._cmommt import BatchedCmommt, CmommtParams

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
    """The world_service core when it is importable, else the stand-in above."""
    try:
        import world_service._cmommt  # noqa: F401
    except ImportError:  # pragma: no cover - the repository ships world_service
        return TrainingWorld(batch, robots, targets, rng, **world)
    return CoreTrainingWorld(batch, robots, targets, rng, **world)
