"""The controller interface: one method from an observation to an action.

Every CMOMMT controller (a-cmommt, local, random, fixed, lazyq, vqql) implements
``Controller``; the agent builds an ``Observation`` from its sensor message and
its team view (teammates' broadcasts only, never the world's truth).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass
class Observation:
    tick: int
    time: float  # run-clock seconds
    pose: np.ndarray  # (3,) x, y, heading (radians) as the robot believes it
    targets: np.ndarray  # (k, 2) world-frame offsets from the robot to targets in range
    robots: np.ndarray  # (m, 2) world-frame offsets to robots in range
    target_ring: np.ndarray  # (16,) nearest target distance per sector; sensing_range = none
    robot_ring: np.ndarray  # (16,)
    sensing_range: float
    max_speed: float  # distance per tick
    max_turn_rate: float  # radians per tick
    # From present teammates' activity broadcasts (robots_present): absolute positions
    # of the targets each observes, and where each believes it is.
    teammate_targets: dict[str, np.ndarray] = field(default_factory=dict)  # id -> (p, 2)
    teammate_positions: dict[str, np.ndarray] = field(default_factory=dict)  # id -> (2,)

    # Python lists of the same values, for a controller that loops over the few entries a
    # robot sees: at these sizes numpy's cost per call exceeds the arithmetic. A mission may
    # hand over a subclass that holds the lists already (CmommtMission's SensorObservation).
    def lists(self) -> tuple[list[float], list[list[float]], list[list[float]]]:
        """(pose, targets, robots) as lists of floats: [x, y, heading], [[dx, dy], ...] twice."""
        return (np.asarray(self.pose, dtype=float).tolist(), np.asarray(self.targets, dtype=float).reshape(-1, 2).tolist(),
                np.asarray(self.robots, dtype=float).reshape(-1, 2).tolist())

    def teammate_lists(self) -> tuple[dict[str, list[list[float]]], dict[str, list[float]]]:
        """teammate_targets and teammate_positions, in their order, with lists for arrays (read only)."""
        return ({k: np.asarray(v, dtype=float).reshape(-1, 2).tolist() for k, v in self.teammate_targets.items()},
                {k: np.asarray(v, dtype=float).tolist() for k, v in self.teammate_positions.items()})


@dataclass
class Action:
    speed: float  # distance per tick (the world clips to the body's limit)
    turn_rate: float  # radians per tick, counter-clockwise positive


@runtime_checkable
class Controller(Protocol):
    name: str

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        """Called once with the first observation (and again after a restart)."""
        ...

    def act(self, obs: Observation) -> Action:
        ...
