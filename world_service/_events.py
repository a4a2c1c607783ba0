"""Rate limiting of the world's deadline-miss events (pure: the caller passes the time)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class _Pending:
    misses: int
    first_tick: int
    last_tick: int


class MissReporter:
    """Collects deadline misses per robot; ``due(now)`` hands out at most one report per
    robot per `interval` seconds, each with the misses gathered since that robot's
    previous report (so nothing is dropped, only batched). The first miss of a robot
    is reported at once."""

    def __init__(self, interval: float = 1.0):
        if interval < 0:
            raise ValueError("interval must be >= 0")
        self.interval = float(interval)
        self.totals: dict[str, int] = {}
        self._pending: dict[str, _Pending] = {}
        self._last_report: dict[str, float] = {}

    def note(self, robot: str, tick: int) -> None:
        self.totals[robot] = self.totals.get(robot, 0) + 1
        p = self._pending.get(robot)
        if p is None:
            self._pending[robot] = _Pending(1, tick, tick)
        else:
            p.misses += 1
            p.last_tick = tick

    def due(self, now: float) -> list[dict]:
        out = []
        for robot in sorted(self._pending):
            last = self._last_report.get(robot)
            if last is not None and now - last < self.interval:
                continue
            p = self._pending.pop(robot)
            self._last_report[robot] = now
            out.append({"robot": robot, "misses": p.misses, "first_tick": p.first_tick, "last_tick": p.last_tick,
                        "total": self.totals[robot]})
        return out

    @property
    def unreported(self) -> dict[str, int]:
        """Misses not yet in any report (the end-of-run event carries the totals)."""
        return {r: p.misses for r, p in self._pending.items()}
