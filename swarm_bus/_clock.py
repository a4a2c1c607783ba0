"""Clocks behind one interface: the run's clock, in seconds.

Agent timing (tau, rho, impatience, acquiescence, task times) reads only
``clock.now()``. In lockstep that is simulated seconds (tick x tick_seconds,
advanced by the world's clock messages); in realtime it is wall seconds since
the process started; in tests a ManualClock makes timeouts take no wall time.
"""

from __future__ import annotations

import threading
import time as _time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    def now(self) -> float:
        """Seconds of the run's clock."""
        ...


class WallClock:
    """Monotonic wall seconds since construction (so that runs start near 0)."""

    def __init__(self) -> None:
        self._origin = _time.monotonic()

    def now(self) -> float:
        return _time.monotonic() - self._origin

    def sleep(self, seconds: float) -> None:
        _time.sleep(seconds)


class ManualClock:
    """A clock that moves only when told to: timing tests take no wall time (cf. trio's MockClock)."""

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)

    def now(self) -> float:
        return self._now

    def advance(self, seconds: float) -> float:
        if seconds < 0:
            raise ValueError("a clock does not go backwards")
        self._now += seconds
        return self._now

    def sleep(self, seconds: float) -> None:
        """Time passes at once (trio's autojump): swarm_bus.runtime.wait_until's timeout takes no wall time."""
        self.advance(seconds)

    def set(self, t: float) -> None:
        if t < self._now:
            raise ValueError(f"a clock does not go backwards ({t} < {self._now})")
        self._now = float(t)


class SimClock:
    """Simulated seconds, driven by the world's ticks: now() = tick * tick_seconds.

    A process updates it from each Clock or Sensors message it receives; it never
    runs backwards (a late, reordered message is ignored).
    """

    def __init__(self, tick_seconds: float) -> None:
        if not tick_seconds > 0:
            raise ValueError("tick_seconds must be > 0")
        self.tick_seconds = float(tick_seconds)
        self._tick = 0
        self._lock = threading.Lock()

    @property
    def tick(self) -> int:
        return self._tick

    def now(self) -> float:
        return self._tick * self.tick_seconds

    def on_tick(self, tick: int) -> bool:
        """Advance to `tick`; returns True when the clock moved."""
        with self._lock:
            if tick > self._tick:
                self._tick = tick
                return True
            return False
