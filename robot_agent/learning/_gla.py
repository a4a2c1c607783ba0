"""The Generalized Lloyd Algorithm with splitting (seed section 2.4.2, Tables 2 and 3).

A vector quantizer maps a continuous input vector to the index of its nearest
code vector (centroid). ``design_codebook`` grows the codebook 1 -> 2 -> 4 ...
by splitting every centroid into y - epsilon and y + epsilon, then runs Lloyd
iterations (nearest-neighbour assignment, centroid update) until the relative
drop of the average distortion is below ``theta`` (eq. 3). A cell that ends up
empty is replaced by splitting the non-empty cell of largest average
distortion, as the paper prescribes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_CHUNK = 4096  # rows per distance block: bounds memory at chunk x N floats


def nearest_code(codebook: np.ndarray, vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest code vector for each row, and the squared distance to it."""
    codebook = np.asarray(codebook, dtype=float)
    vectors = np.asarray(vectors, dtype=float)
    if vectors.ndim == 1:
        vectors = vectors[None, :]
    c2 = np.einsum("ij,ij->i", codebook, codebook)
    index = np.empty(len(vectors), dtype=np.int64)
    dist2 = np.empty(len(vectors))
    for lo in range(0, len(vectors), _CHUNK):
        block = vectors[lo:lo + _CHUNK]
        # |x - y|^2 = |x|^2 - 2 x.y + |y|^2; the |x|^2 term does not change the argmin.
        d = c2[None, :] - 2.0 * block @ codebook.T
        i = np.argmin(d, axis=1)
        index[lo:lo + _CHUNK] = i
        exact = block - codebook[i]
        dist2[lo:lo + _CHUNK] = np.einsum("ij,ij->i", exact, exact)
    return index, dist2


@dataclass
class GlaResult:
    codebook: np.ndarray  # (N, K)
    distortion: float  # mean squared distance of the training vectors to their code vector
    iterations: int  # Lloyd iterations over all the splitting stages
    history: list  # (levels, distortion) after each stage


def lloyd(vectors: np.ndarray, codebook: np.ndarray, theta: float = 1e-3, epsilon: float = 1e-3,
          max_iterations: int = 100) -> tuple[np.ndarray, float, int]:
    """Table 2: Lloyd iterations from ``codebook`` until (D_m - D_m+1) / D_m < theta."""
    vectors = np.asarray(vectors, dtype=float)
    codebook = np.array(codebook, dtype=float, copy=True)
    n_levels, dim = codebook.shape
    previous = np.inf
    distortion = np.inf
    for iteration in range(1, max_iterations + 1):
        index, dist2 = nearest_code(codebook, vectors)
        counts = np.bincount(index, minlength=n_levels)
        sums = np.zeros_like(codebook)
        np.add.at(sums, index, vectors)
        nonempty = counts > 0
        codebook[nonempty] = sums[nonempty] / counts[nonempty, None]
        empty = np.flatnonzero(~nonempty)
        if len(empty):
            # Split the worst cells (largest average distortion) to fill the empty ones.
            cell_distortion = np.bincount(index, weights=dist2, minlength=n_levels)
            average = np.where(nonempty, cell_distortion / np.maximum(counts, 1), -np.inf)
            donors = np.argsort(-average, kind="stable")[: len(empty)]
            for hole, donor in zip(empty, donors):
                y = codebook[donor].copy()
                codebook[donor] = y - epsilon
                codebook[hole] = y + epsilon
        _, dist2 = nearest_code(codebook, vectors)
        distortion = float(dist2.mean())
        if len(empty) == 0 and np.isfinite(previous):
            if previous <= 0.0 or (previous - distortion) / previous < theta:
                return codebook, distortion, iteration
        previous = distortion
    return codebook, distortion, max_iterations


def design_codebook(vectors: np.ndarray, levels: int, theta: float = 1e-3, epsilon: float | None = None,
                    max_iterations: int = 100, on_stage=None) -> GlaResult:
    """Table 3: GLA with splitting, from the centroid of the data up to ``levels`` code vectors.

    ``on_stage(codebook)`` is called after every stage (1, 2, 4, ... levels), so one
    run yields the whole distortion curve (Figure 8).
    ``levels`` need not be a power of two: the last stage splits only as many
    cells (largest distortion first) as are needed. ``epsilon`` defaults to 1e-3
    of the data's spread, so splits are small next to the cells they split.
    """
    vectors = np.asarray(vectors, dtype=float)
    if vectors.ndim != 2 or len(vectors) == 0:
        raise ValueError("vectors: expected a non-empty (M, K) array")
    if not isinstance(levels, (int, np.integer)) or levels < 1:
        raise ValueError(f"levels: expected a positive integer, got {levels!r}")
    if levels > len(vectors):
        raise ValueError(f"levels: {levels} code vectors need at least as many training vectors, got {len(vectors)}")
    if epsilon is None:
        spread = float(np.max(vectors.std(axis=0))) if len(vectors) > 1 else 1.0
        epsilon = 1e-3 * (spread if spread > 0 else 1.0)
    codebook = vectors.mean(axis=0, keepdims=True)
    _, dist2 = nearest_code(codebook, vectors)
    distortion = float(dist2.mean())
    history = [(1, distortion)]
    total = 0
    if on_stage is not None:
        on_stage(codebook.copy())
    while len(codebook) < levels:
        grow = min(len(codebook), levels - len(codebook))
        index, dist2 = nearest_code(codebook, vectors)
        cell = np.bincount(index, weights=dist2, minlength=len(codebook)) / np.maximum(
            np.bincount(index, minlength=len(codebook)), 1)
        split = np.argsort(-cell, kind="stable")[:grow]
        new = codebook[split] + epsilon
        codebook = codebook.copy()
        codebook[split] -= epsilon
        codebook = np.vstack([codebook, new])
        codebook, distortion, iterations = lloyd(vectors, codebook, theta, epsilon, max_iterations)
        total += iterations
        history.append((len(codebook), distortion))
        if on_stage is not None:
            on_stage(codebook.copy())
    return GlaResult(codebook, distortion, total, history)
