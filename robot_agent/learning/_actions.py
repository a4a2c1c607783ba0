"""The discrete action sets of the two learners."""

from __future__ import annotations

import numpy as np

# Lazy Q: "rotation and forward movement". A rotation is applied once, in the
# tick the action is taken; the forward movement is a fraction of max speed.
LAZY_ROTATIONS = np.deg2rad([0.0, 45.0, -45.0, 90.0, -90.0, 135.0, -135.0, 180.0])
LAZY_SPEEDS = np.array([0.0, 0.5, 1.0])
N_LAZY_ACTIONS = len(LAZY_ROTATIONS) * len(LAZY_SPEEDS)


def lazy_action(index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rotation in radians, speed as a fraction of max) of lazy action indices."""
    index = np.asarray(index)
    return LAZY_ROTATIONS[index // len(LAZY_SPEEDS)], LAZY_SPEEDS[index % len(LAZY_SPEEDS)]


def lazy_index(rotation: np.ndarray, speed: np.ndarray) -> np.ndarray:
    return np.asarray(rotation) * len(LAZY_SPEEDS) + np.asarray(speed)


# VQQL: eight macro-actions "go North, go North-East, go East, ..."; North is +y.
COMPASS = ("N", "NE", "E", "SE", "S", "SW", "W", "NW")
COMPASS_HEADINGS = np.deg2rad([90.0, 45.0, 0.0, -45.0, -90.0, -135.0, 180.0, 135.0])
