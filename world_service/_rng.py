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
        self._refill_states: list[dict] | None = None
        self._next = chunk

    def _refill(self) -> None:
        # The states before the draw let a checkpoint store a few integers instead of the chunk.
        self._refill_states = [g.bit_generator.state for g in self.generators]
        self._buf = self._draw(self.generators)
        self._next = 0
        self._derive()

    def _draw(self, generators: list[np.random.Generator]) -> np.ndarray:
        size = (self.chunk, *self.shape)
        if self.kind == "uniform":
            parts = [g.random(size) for g in generators]
        else:
            parts = [g.standard_normal(size) for g in generators]
        return np.stack(parts, axis=1)  # (chunk, K, *shape)

    def _derive(self) -> None:
        """Arrays computed from the chunk (none here; subclasses add theirs)."""

    # Pickling (checkpoints): the chunk is drawn again from the states it came from,
    # so a checkpoint holds the generators' states, not chunk-sized arrays.
    _DERIVED: tuple[str, ...] = ("_buf",)

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in self._DERIVED}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._buf = None
        states = state.get("_refill_states")
        if states is not None:
            self._buf = self._draw([_generator_from_state(s) for s in states])
            self._derive()

    def next(self) -> np.ndarray:
        if self._next >= self.chunk:
            self._refill()
        out = self._buf[self._next]  # type: ignore[index]
        self._next += 1
        return out


def _generator_from_state(state: dict) -> np.random.Generator:
    bit_generator = getattr(np.random, state["bit_generator"])()
    bit_generator.state = state
    return np.random.Generator(bit_generator)
