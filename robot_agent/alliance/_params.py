"""Behaviour sets and the parameters of the motivational core.

Every time and rate here is in seconds of the run's clock (simulated seconds in
lockstep, wall seconds in realtime): impatience rates are motivation per second,
task times, tau, psi and lambda are seconds, rho is broadcasts per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

STRATEGIES = ("I", "II", "III")
PHASES = ("active", "adaptive", "none")


@dataclass(frozen=True)
class BehaviourSet:
    """One behaviour set a_ij and the task h_i(a_ij) it achieves.

    Teammates' broadcasts name tasks, not behaviour sets, so two robots with
    different bodies (an R-2's ``push_left`` and GENGHIS's ``push`` at the left
    end) are recognised as doing the same task.

    ``prior_task_time`` is this robot's task_time for its own performance of the
    task before any trial (None = ``AllianceParams.initial_task_time``). A mission
    that knows a set costs extra (an R-2 must first travel to the far end of the
    box) says so here, so that an untried far-end push does not look as quick as
    a teammate's push at its own end.

    ``per_robot``: each robot's instance of the task is its own (CMOMMT's track: observe
    the targets in its own view), so a teammate's broadcast naming a task of this name
    concerns the teammate's instance, never this robot's (robot_agent/alliance/_core.py,
    "Per-robot tasks"). Default: one task shared by the team (box pushing's ends).
    """

    name: str
    task: str
    prior_task_time: float | None = None
    per_robot: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"BehaviourSet.name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.task, str) or not self.task:
            raise ValueError(f"BehaviourSet.task must be a non-empty string, got {self.task!r}")
        if self.prior_task_time is not None and not (math.isfinite(self.prior_task_time) and self.prior_task_time >= 0):
            raise ValueError(f"BehaviourSet.prior_task_time must be a finite number >= 0, got {self.prior_task_time!r}")
        if not isinstance(self.per_robot, bool):
            raise ValueError(f"BehaviourSet.per_robot must be true or false, got {self.per_robot!r}")


@dataclass(frozen=True)
class AllianceParams:
    """Every parameter of ALLIANCE / L-ALLIANCE (section 3.1.3 of the seed).

    phase: "active" (training: random increments, maximally patient, minimally
    acquiescent), "adaptive" (live: the full motivation product with learned
    rates), "none" (plain ALLIANCE: fixed, hand-set rates, no learned influence).
    """

    tau: float = 3.0  # s of silence after which a teammate is presumed dead
    rho: float = 1.0  # activity broadcasts per second (the brain's rate; used for the active-phase increment period)
    theta: float = 1.0  # activation threshold
    mu: int = 10  # trials kept per robot and task
    strategy: str = "III"
    phase: str = "adaptive"
    min_delay: float = 1.0  # s: the quickest a delta_fast lets motivation reach theta
    max_delay: float = 10.0  # s: the slowest
    boredom_rate: float = 0.0  # boredom per second while no set is active
    boredom_threshold: float = 1e9
    lambda_factor: float = 3.0  # lambda = lambda_factor x own task_time; 0 = never give up
    initial_task_time: float = 5.0  # s: task_time of a (robot, task) before any trial
    fixed_delta_fast: float = 0.0  # plain ALLIANCE: motivation per second; 0 = theta / min_delay
    fixed_delta_slow: float = 0.0  # plain ALLIANCE: motivation per second; 0 = theta / max_delay
    random_increment_period: float = 0.0  # active phase: s per theta*U(0,1) increment; 0 = 1/rho
    fixed_psi: float = 0.0  # plain ALLIANCE: s before yielding; 0 = initial_task_time
    fixed_lambda: float = 0.0  # plain ALLIANCE: s before giving up; 0 = lambda_factor x initial_task_time
    # Ablation (not the seed's): False = teammates' trials are not recorded, every teammate keeps
    # initial_task_time, so delta_slow toward any teammate is theta / initial_task_time.
    learn_teammates: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("strategy", "phase"):
                continue
            if f.name == "learn_teammates":
                if not isinstance(value, bool):
                    raise ValueError(f"alliance.learn_teammates must be true or false, got {value!r}")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"alliance.{f.name} must be a finite number, got {value!r}")
            if value < 0:
                raise ValueError(f"alliance.{f.name} must be >= 0, got {value!r}")
        if self.strategy not in STRATEGIES:
            raise ValueError(f"alliance.strategy {self.strategy!r} is not allowed; allowed values are {', '.join(STRATEGIES)}")
        if self.phase not in PHASES:
            raise ValueError(f"alliance.phase {self.phase!r} is not allowed; allowed values are {', '.join(PHASES)}")
        if not self.theta > 0:
            raise ValueError(f"alliance.theta must be > 0, got {self.theta}")
        if not self.rho > 0:
            raise ValueError(f"alliance.rho must be > 0, got {self.rho}")
        if int(self.mu) != self.mu or self.mu < 1:
            raise ValueError(f"alliance.mu must be an integer >= 1, got {self.mu!r}")
        if self.min_delay > self.max_delay:
            raise ValueError(f"alliance.min_delay ({self.min_delay}) must not exceed alliance.max_delay ({self.max_delay})")

    @property
    def increment_period(self) -> float:
        """Seconds over which one active-phase random increment theta*U(0,1) accrues."""
        return self.random_increment_period if self.random_increment_period > 0 else 1.0 / self.rho

    @classmethod
    def from_scenario(cls, alliance: dict[str, Any]) -> "AllianceParams":
        """Build from a scenario's [alliance] table (keys the core does not use, such as
        sensor_timeout, are the brain's and are ignored here)."""
        known = {f.name for f in fields(cls)}
        kwargs = {k: v for k, v in alliance.items() if k in known}
        if "mu" in kwargs:
            kwargs["mu"] = int(kwargs["mu"])
        return cls(**kwargs)
