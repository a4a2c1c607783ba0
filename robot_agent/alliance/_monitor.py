"""L-ALLIANCE performance monitors: task completion times per robot and task.

task_time_i(k, j) = mean of the last mu completion times of robot k on task j
+ one standard deviation of those same trials. The standard deviation is the
population one (ddof = 0): with a single trial it is 0, so the first trial
alone already replaces the prior. Before any trial the caller's prior is used.
"""

from __future__ import annotations

import math
from collections import deque

from .formulas import task_time


class PerformanceMonitors:
    """The monitors mon_ij of one robot: only tasks it can do itself are kept."""

    def __init__(self, tasks: set[str], mu: int):
        self._tasks = frozenset(tasks)
        self._mu = int(mu)
        self._trials: dict[tuple[str, str], deque[float]] = {}
        self._cached: dict[tuple[str, str], float] = {}
        self.version = 0  # bumped on every recorded trial (lets callers cache derived values)

    def tracks(self, task: str) -> bool:
        return task in self._tasks

    def record(self, robot: str, task: str, duration: float) -> bool:
        """Add one trial; False (ignored) for a task this robot cannot do or a bad duration."""
        if task not in self._tasks or not math.isfinite(duration) or duration < 0:
            return False
        key = (robot, task)
        trials = self._trials.get(key)
        if trials is None:
            trials = self._trials[key] = deque(maxlen=self._mu)
        trials.append(float(duration))
        self._cached[key] = task_time(trials)
        self.version += 1
        return True

    def trials(self, robot: str, task: str) -> list[float]:
        return list(self._trials.get((robot, task), ()))

    def task_time(self, robot: str, task: str, prior: float) -> float:
        return self._cached.get((robot, task), prior)

    def has_trials(self, robot: str, task: str) -> bool:
        return (robot, task) in self._cached

    def robots(self) -> set[str]:
        return {robot for robot, _ in self._trials}
