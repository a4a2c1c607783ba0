"""Seeded random streams, drawn in chunks.

Every random choice of a world comes from one of a few named streams, each a
numpy Generator seeded from (run seed, stream name). Separate streams mean that
what the robots do (which changes how often sensors are read, or which faults
fire) never changes how the targets move.

Draws are made `chunk` ticks at a time and handed out one tick at a time: a
numpy call costs microseconds whatever its size, so this keeps the per-tick
loop cheap. A batched core keeps one generator per world, so world k of a
batch with seeds [s0, s1, ...] follows exactly the single world seeded s_k.
"""

from __future__ import annotations

import zlib

import numpy as np

STREAMS = ("start", "targets", "sensors", "odometry")


def generator(seed: int, stream: str) -> np.random.Generator:
    if stream not in STREAMS:
        raise ValueError(f"unknown random stream {stream!r}; streams are {STREAMS}")
    # crc32 of the name, not hash(): stable across processes and Python runs.
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), zlib.crc32(stream.encode())])))


class ChunkedDraws:
    """Per-tick arrays of shape (K, *shape) from K generators, drawn `chunk` ticks at a time."""

    def __init__(self, generators: list[np.random.Generator], shape: tuple[int, ...], kind: str, chunk: int = 256):
        if kind not in ("uniform", "normal"):
            raise ValueError(f"kind {kind!r}: allowed values are 'uniform', 'normal'")
        self.generators = generators
        self.shape = tuple(shape)
        self.kind = kind
        self.chunk = chunk
        self._buf: np.ndarray | None = None
        self._next = chunk

    def _refill(self) -> None:
        size = (self.chunk, *self.shape)
        if self.kind == "uniform":
            parts = [g.random(size) for g in self.generators]
        else:
            parts = [g.standard_normal(size) for g in self.generators]
        self._buf = np.stack(parts, axis=1)  # (chunk, K, *shape)
        self._next = 0

    def next(self) -> np.ndarray:
        if self._next >= self.chunk:
            self._refill()
        out = self._buf[self._next]  # type: ignore[index]
        self._next += 1
        return out
