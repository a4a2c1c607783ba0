"""Scoring of a run from its truth stream. Pure: no zenoh, no files.

CMOMMT (paper section 2.1): B(t) is the m x n matrix with b_ij(t) = 1 when robot
v_i observes target o_j at tick t; g(B(t), j) = 1 when at least one robot
observes o_j. The paper's metric is

    A = sum_t sum_j g(B(t), j) / T

i.e. the mean number of targets observed per tick, and the observed fraction
is A / n. Here T is the number of ticks with a recorded truth (``ticks``), not
the ticks the run planned (``ticks_planned``): ticks lost to a monitor gap are
left out of both sums, so A is the mean over what was seen. When ``ticks`` is
below ``ticks_planned``, the score covers part of the run only. Only bodies whose agent is alive count as observers: a dead robot's
body still sits in the arena with targets in its range, but nobody is looking.

Box pushing: progress (how far the box moved), the largest misalignment seen,
and the pushes per robot and per end (cumulative counts kept by the world).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from swarm_bus import Truth


@dataclass
class _TargetStats:
    observed_ticks: int = 0
    current_gap: int = 0
    longest_gap: int = 0
    first_observed_tick: int | None = None


@dataclass
class _RobotStats:
    ticks_alive: int = 0
    target_ticks: int = 0  # sum over ticks of the number of targets it observed
    targets_seen: set = field(default_factory=set)  # distinct target indices ever observed
    alive_from: int | None = None


class CmommtScorer:
    """Scores B(t) tick by tick; read ``result()`` at any time.

    Feed it the truths in increasing tick order, as the world publishes them and the trace
    records them. A repeated tick (a resumed world, a replayed trace) is ignored and counted
    in ``duplicate_ticks``. An older tick that arrives late is scored like any other: A,
    the observed fractions and the per-robot counts do not depend on order, but the gap
    counters (``longest_gap_ticks``) count truths in arrival order, so they are exact only
    for ordered input. Ticks never received (a monitor gap) do not lengthen a gap."""

    def __init__(self, tick_seconds: float | None = None, ticks_planned: int | None = None) -> None:
        self.tick_seconds = tick_seconds
        self.ticks_planned = ticks_planned  # the scenario's ticks, so a reader sees when T < planned
        self._observed_per_tick: dict[int, int] = {}  # tick -> number of targets observed
        self._alive_per_tick: dict[int, int] = {}
        self._targets: list[_TargetStats] = []
        self._robots: dict[str, _RobotStats] = {}
        self._n_targets = 0
        self.duplicate_ticks = 0

    def update(self, truth: Truth) -> None:
        tick = truth.tick
        if tick in self._observed_per_tick:
            self.duplicate_ticks += 1
            return
        n = len(truth.targets)
        self._n_targets = max(self._n_targets, n)
        while len(self._targets) < n:
            self._targets.append(_TargetStats())
        observed: set[int] = set()
        alive_count = 0
        for i, rid in enumerate(truth.robot_ids):
            stats = self._robots.setdefault(rid, _RobotStats())
            alive = bool(truth.alive[i]) if i < len(truth.alive) else False
            if not alive:
                continue
            alive_count += 1
            stats.ticks_alive += 1
            row = truth.observing[i] if i < len(truth.observing) else []
            # a malformed index (beyond the target list) must not count as an observation
            seen = {j for j in row if 0 <= j < n}
            stats.target_ticks += len(seen)
            stats.targets_seen |= seen
            observed |= seen
        for j, t in enumerate(self._targets[:n]):
            if j in observed:
                t.observed_ticks += 1
                t.current_gap = 0
                if t.first_observed_tick is None:
                    t.first_observed_tick = tick
            else:
                t.current_gap += 1
                t.longest_gap = max(t.longest_gap, t.current_gap)
        self._observed_per_tick[tick] = len(observed)
        self._alive_per_tick[tick] = alive_count

    # --- reading ----------------------------------------------------------
    @property
    def ticks(self) -> int:
        return len(self._observed_per_tick)

    @property
    def A(self) -> float:
        """The paper's A: total target-observations (at most one per target and tick) over T."""
        if not self._observed_per_tick:
            return 0.0
        return sum(self._observed_per_tick.values()) / len(self._observed_per_tick)

    @property
    def observed_fraction(self) -> float:
        return self.A / self._n_targets if self._n_targets else 0.0

    def series(self) -> dict[str, list]:
        """Per-tick series in tick order: tick, targets observed, fraction observed, robots alive."""
        ticks = sorted(self._observed_per_tick)
        n = self._n_targets or 1
        return {
            "tick": ticks,
            "observed": [self._observed_per_tick[t] for t in ticks],
            "fraction": [self._observed_per_tick[t] / n for t in ticks],
            "alive": [self._alive_per_tick[t] for t in ticks],
        }

    def result(self) -> dict[str, Any]:
        ticks = sorted(self._observed_per_tick)
        span = (ticks[-1] - ticks[0] + 1) if ticks else 0
        sec = self.tick_seconds
        return {
            "A": self.A,
            "observed_fraction": self.observed_fraction,
            "ticks": self.ticks,  # T in A: the ticks with a recorded truth
            "ticks_planned": self.ticks_planned,
            "first_tick": ticks[0] if ticks else None,
            "last_tick": ticks[-1] if ticks else None,
            "missing_ticks": span - len(ticks),
            "duplicate_ticks": self.duplicate_ticks,
            "targets": self._n_targets,
            "per_target": [
                {
                    "target": j,
                    "observed_ticks": t.observed_ticks,
                    "observed_time": t.observed_ticks * sec if sec else None,
                    "observed_fraction": t.observed_ticks / self.ticks if self.ticks else 0.0,
                    "longest_gap_ticks": t.longest_gap,
                    "longest_gap_time": t.longest_gap * sec if sec else None,
                    "first_observed_tick": t.first_observed_tick,
                }
                for j, t in enumerate(self._targets)
            ],
            "per_robot": {
                rid: {
                    "ticks_alive": r.ticks_alive,
                    "time_alive": r.ticks_alive * sec if sec else None,
                    "target_ticks": r.target_ticks,
                    "targets_seen": len(r.targets_seen),
                    "mean_targets_observed": r.target_ticks / r.ticks_alive if r.ticks_alive else 0.0,
                }
                for rid, r in sorted(self._robots.items())
            },
        }


# completed pushes listed per robot, end and truth at most: a count in a truth (up to 2**62) is not a loop
PUSHES_PER_UPDATE = 1000


class BoxScorer:
    """Box pushing from Truth.box: progress, misalignment, pushes per robot and per end.
    Like CmommtScorer, a repeated tick (a world resumed from its checkpoint) is ignored and counted."""

    def __init__(self, goal: float | None = None, misalignment_limit: float | None = None) -> None:
        self.goal = goal
        self.misalignment_limit = misalignment_limit
        self.progress = 0.0
        self.left = 0.0
        self.right = 0.0
        self.max_misalignment = 0.0
        self.ticks = 0
        self.goal_tick: int | None = None
        self.ticks_over_limit = 0
        self._pushes: dict[str, dict[str, int]] = {}
        self._last_tick = -1
        self._seen_ticks: set[int] = set()
        self.duplicate_ticks = 0
        self._series: list[tuple[int, float, float]] = []  # (tick, progress, misalignment)
        self._push_start: dict[str, tuple[str, int]] = {}  # robot -> (end, first tick seen pushing it)
        self._pushes_list: list[dict[str, Any]] = []  # completed pushes, in the order they ended

    def update(self, truth: Truth) -> None:
        box = truth.box
        if box is None:
            return
        if truth.tick in self._seen_ticks:
            self.duplicate_ticks += 1
            return
        self._seen_ticks.add(truth.tick)
        self.ticks += 1
        self.max_misalignment = max(self.max_misalignment, box.misalignment)
        if self.misalignment_limit is not None and box.misalignment > self.misalignment_limit:
            self.ticks_over_limit += 1
        if truth.tick >= self._last_tick:  # the latest state wins; counts are cumulative in the world
            self._last_tick = truth.tick
            self.progress, self.left, self.right = box.progress, box.left, box.right
            self._note_pushes(truth.tick, box)
            self._pushes = {r: dict(p) for r, p in box.pushes.items()}
        if self.goal is not None and self.goal_tick is None and box.progress >= self.goal:
            self.goal_tick = truth.tick
        self._series.append((truth.tick, box.progress, box.misalignment))

    def _note_pushes(self, tick: int, box) -> None:
        """One entry per completed push: a robot's count at an end rose at `tick` (tick_end);
        tick_start is the first tick it was seen pushing that end (None if never seen, e.g. a
        monitor that started late)."""
        for rid, counts in box.pushes.items():
            before = self._pushes.get(rid, {})
            for end in ("left", "right"):
                for _ in range(min(PUSHES_PER_UPDATE, max(0, counts.get(end, 0) - before.get(end, 0)))):
                    start = self._push_start.pop(rid, None)
                    self._pushes_list.append({"robot": rid, "end": end, "tick_end": tick,
                                              "tick_start": start[1] if start and start[0] == end else None})
        for rid in [r for r in self._push_start if box.pushing.get(r) != self._push_start[r][0]]:
            del self._push_start[rid]  # aborted (or dead): not a push
        for rid, end in box.pushing.items():
            if rid not in self._push_start:
                self._push_start[rid] = (end, tick)

    def series(self) -> dict[str, list]:
        rows = sorted(self._series)
        return {"tick": [r[0] for r in rows], "progress": [r[1] for r in rows], "misalignment": [r[2] for r in rows]}

    def result(self) -> dict[str, Any]:
        per_end = {"left": 0, "right": 0}
        for p in self._pushes.values():
            for end, n in p.items():
                per_end[end] = per_end.get(end, 0) + n
        return {
            "progress": self.progress,
            "left": self.left,
            "right": self.right,
            "max_misalignment": self.max_misalignment,
            "ticks": self.ticks,
            "duplicate_ticks": self.duplicate_ticks,
            "goal": self.goal,
            "goal_tick": self.goal_tick,
            "ticks_over_misalignment_limit": self.ticks_over_limit,
            "pushes_per_robot": {r: {"left": p.get("left", 0), "right": p.get("right", 0), "total": sum(p.values())}
                                 for r, p in sorted(self._pushes.items())},
            "pushes_per_end": per_end,
            "pushes": [{"robot": p["robot"], "end": p["end"], "tick_start": p["tick_start"], "tick_end": p["tick_end"]}
                       for p in self._pushes_list],
        }
