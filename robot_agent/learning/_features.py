"""What the learned controllers perceive, computed the same way from an
``Observation`` (at run time) and from the training world's arrays.

Every function takes arrays with any leading batch shape, so the training
world computes a whole batch at once and a controller passes one robot.
"""

from __future__ import annotations

import numpy as np

RING_SECTORS = 16
SECTOR = 2.0 * np.pi / RING_SECTORS


def ring_from_offsets(offsets: np.ndarray, visible: np.ndarray, sensing_range: float) -> np.ndarray:
    """World-frame ring as the Sensors contract defines it: sector s covers
    [s, s+1) * 2pi/16 from +x, nearest distance in it, sensing_range when empty.
    offsets (..., k, 2), visible (..., k) -> (..., 16)."""
    offsets = np.asarray(offsets, dtype=float)
    dist = np.hypot(offsets[..., 0], offsets[..., 1])
    angle = np.mod(np.arctan2(offsets[..., 1], offsets[..., 0]), 2.0 * np.pi)
    sector = np.minimum((angle // SECTOR).astype(np.int64), RING_SECTORS - 1)
    d = np.where(visible, dist, np.inf)
    # one-hot over sectors, then the minimum per sector
    per_sector = np.where(sector[..., None] == np.arange(RING_SECTORS), d[..., None], np.inf)
    ring = per_sector.min(axis=-2) if offsets.shape[-2] else np.full(offsets.shape[:-2] + (RING_SECTORS,), np.inf)
    return np.minimum(ring, sensing_range)


def body_frame(ring: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Rotate a world-frame ring so that sector 0 is straight ahead (nearest whole sector)."""
    ring = np.asarray(ring, dtype=float)
    shift = np.rint(np.asarray(heading, dtype=float) / SECTOR).astype(np.int64) % RING_SECTORS
    idx = (np.arange(RING_SECTORS) + shift[..., None]) % RING_SECTORS
    return np.take_along_axis(ring, idx, axis=-1)


def situation(target_ring: np.ndarray, robot_ring: np.ndarray, heading: np.ndarray,
              sensing_range: float) -> np.ndarray:
    """Lazy Q's 32-vector: both rings in the body frame as closeness 1 - d/range
    (0 = nothing in that sector, 1 = touching), so empty sectors weigh nothing."""
    t = body_frame(target_ring, heading)
    r = body_frame(robot_ring, heading)
    scale = float(sensing_range) if sensing_range > 0 else 1.0
    both = np.concatenate([t, r], axis=-1) / scale
    return np.clip(1.0 - both, 0.0, 1.0)


VQ_ATTRIBUTES = {2: ("furthest_target",), 6: ("nearest_target", "furthest_target", "nearest_robot")}


def _pick(offsets: np.ndarray, visible: np.ndarray, mask: float, furthest: bool) -> np.ndarray:
    dist = np.hypot(offsets[..., 0], offsets[..., 1])
    if offsets.shape[-2] == 0:
        return np.full(offsets.shape[:-2] + (2,), mask)
    key = np.where(visible, dist if furthest else -dist, -np.inf)
    i = np.argmax(key, axis=-1)
    chosen = np.take_along_axis(offsets, i[..., None, None].repeat(2, axis=-1), axis=-2)[..., 0, :]
    anyv = visible.any(axis=-1)
    return np.where(anyv[..., None], chosen, mask)


def vq_features(target_offsets: np.ndarray, target_visible: np.ndarray, robot_offsets: np.ndarray,
                robot_visible: np.ndarray, sensing_range: float, attributes: int) -> np.ndarray:
    """VQQL input: x, y of the furthest target in view (2 attributes), or of the
    nearest target, furthest target and nearest robot (6). A missing one is the
    mask (R, R), R = sensing range: the paper's (1000, 1000) at range 1000."""
    if attributes not in VQ_ATTRIBUTES:
        raise ValueError(f"attributes: expected one of {sorted(VQ_ATTRIBUTES)}, got {attributes!r}")
    mask = float(sensing_range)
    target_offsets = np.asarray(target_offsets, dtype=float)
    robot_offsets = np.asarray(robot_offsets, dtype=float)
    far = _pick(target_offsets, target_visible, mask, furthest=True)
    if attributes == 2:
        return far
    near = _pick(target_offsets, target_visible, mask, furthest=False)
    robot = _pick(robot_offsets, robot_visible, mask, furthest=False)
    return np.concatenate([near, far, robot], axis=-1)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi
