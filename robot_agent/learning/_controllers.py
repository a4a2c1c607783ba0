"""The two learned CMOMMT controllers, behind the shared Controller interface."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robot_agent.controllers._base import Action, Observation

from ._actions import COMPASS_HEADINGS, lazy_action
from ._features import situation, vq_features, wrap_angle
from ._gla import nearest_code
from ._lazy import LazyMemory, PessimisticPolicy
from ._qlearning import greedy_random_tie
from ._policy import load_policy, resolve_policy_path


def _turn_toward(heading: float, goal: float, max_turn_rate: float) -> float:
    return float(np.clip(wrap_angle(goal - heading), -max_turn_rate, max_turn_rate))


LAZYQ_PARAMS = ("neighbours", "bound_neighbours", "utility", "tie_break", "blind", "arena_radius", "wall_margin",
                "heading_change_probability", "pair_ticks", "policy")


class LazyQController:
    """Pessimistic lazy Q-learning (seed 2.3): probes the lazy memory every tick.

    With no target in view (``blind``): "memory" (default, the algorithm read
    literally) probes the memory anyway - every empty situation matches every
    other, the matcher draws n of them, and the robot copies the best-bounded
    one's action; "wander" (a named option beyond the seed) does what
    exploration did - straight ahead at full speed, a new random heading with
    probability 0.05 per tick, turning back inwards near the wall when
    ``arena_radius`` is known.
    ``pair_ticks`` (default 1: one memory pair per tick) is how many ticks one
    memory pair covers, which the seed leaves open: a chosen action's speed is
    held, without turning, for that many ticks before the memory is probed again.
    Parameters given here override those stored in the policy file
    (neighbours n, bound_neighbours, utility, tie_break, pair_ticks).
    """

    name = "lazyq"

    def __init__(self, policy: PessimisticPolicy, source: str = "", blind: str = "memory",
                 arena_radius: float | None = None, wall_margin: float = 300.0,
                 heading_change_probability: float = 0.05, pair_ticks: int = 1):
        if blind not in ("wander", "memory"):
            raise ValueError(f"blind: expected 'wander' or 'memory', got {blind!r}")
        if int(pair_ticks) != pair_ticks or pair_ticks < 1:
            raise ValueError(f"pair_ticks: expected a positive whole number, got {pair_ticks!r}")
        self.pair_ticks = int(pair_ticks)
        self._held_ticks = 0
        self._held_speed = 0.0
        self.policy = policy
        self.source = source
        self.blind = blind
        self.arena_radius = None if arena_radius is None else float(arena_radius)
        self.wall_margin = float(wall_margin)
        self.heading_change_probability = float(heading_change_probability)
        self.last_memory_index = -1
        self._rng: np.random.Generator | None = None
        self._wander_heading = 0.0

    @classmethod
    def from_file(cls, path: str | Path | None = None, params: dict | None = None) -> "LazyQController":
        params = dict(params or {})
        unknown = sorted(set(params) - set(LAZYQ_PARAMS))
        if unknown:
            raise ValueError(f"controller 'lazyq': unknown parameter {unknown[0]!r}; allowed: {', '.join(LAZYQ_PARAMS)}")
        file = resolve_policy_path("lazyq", path or params.pop("policy", None))
        stored, arrays = load_policy(file, "lazyq")
        neighbours = int(params.get("neighbours", stored.get("neighbours", 8)))
        if "followers" in arrays:
            memory = LazyMemory(arrays["situations"], arrays["actions"], arrays["followers"], arrays["utilities"],
                                arrays.get("returns"))
        else:  # format of a single run: situations s(0..N), observed counts
            memory = LazyMemory.from_run(arrays["situations"], arrays["actions"], arrays["observed"])
        radius = params.get("arena_radius")
        utility = str(params.get("utility", stored.get("utility", "reinforcement")))
        tie_break = str(params.get("tie_break", stored.get("tie_break", "nearest")))
        bound = params.get("bound_neighbours", stored.get("bound_neighbours"))
        policy = PessimisticPolicy(memory, neighbours, utility, None if bound is None else int(bound), tie_break)
        return cls(policy, str(file), blind=str(params.get("blind", stored.get("blind", "memory"))),
                   arena_radius=None if radius is None else float(radius),
                   wall_margin=float(params.get("wall_margin", 300.0)),
                   heading_change_probability=float(params.get("heading_change_probability", 0.05)),
                   pair_ticks=params.get("pair_ticks", stored.get("pair_ticks", 1)))

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        self.last_memory_index = -1
        self._held_ticks = 0
        self._rng = rng
        self._wander_heading = float(obs.pose[2])

    def _wander(self, obs: Observation) -> Action:
        rng = self._rng if self._rng is not None else np.random.default_rng(0)
        if rng.random() < self.heading_change_probability:
            self._wander_heading = float(rng.uniform(-np.pi, np.pi))
        x, y = float(obs.pose[0]), float(obs.pose[1])
        r = float(np.hypot(x, y))
        if self.arena_radius is not None and r > self.arena_radius - self.wall_margin and r > 1e-9:
            outward = np.arctan2(y, x)
            if np.cos(wrap_angle(self._wander_heading - outward)) > 0.0:  # heading out: turn back in
                self._wander_heading = float(wrap_angle(outward + np.pi + rng.uniform(-np.pi / 2, np.pi / 2)))
        return Action(float(obs.max_speed), _turn_toward(float(obs.pose[2]), self._wander_heading, obs.max_turn_rate))

    def act(self, obs: Observation) -> Action:
        if self.blind == "wander" and len(obs.targets) == 0:
            self.last_memory_index = -1
            self._held_ticks = 0
            return self._wander(obs)
        if self._held_ticks > 0:  # still inside the ticks the last memory pair covers
            self._held_ticks -= 1
            return Action(speed=self._held_speed, turn_rate=0.0)
        s = situation(np.asarray(obs.target_ring, float), np.asarray(obs.robot_ring, float),
                      np.asarray(float(obs.pose[2])), float(obs.sensing_range))
        index, self.last_memory_index = self.policy.choose(s, self._rng)
        rotation, speed = lazy_action(index)
        turn = float(np.clip(rotation, -obs.max_turn_rate, obs.max_turn_rate))
        self._wander_heading = float(obs.pose[2]) + turn  # leaving a target: carry on the way it was going
        self._held_ticks, self._held_speed = self.pair_ticks - 1, float(speed) * float(obs.max_speed)
        return Action(speed=self._held_speed, turn_rate=turn)


UNVISITED_RULES = ("random", "nearest", "first")


class VqqlController:
    """Q-learning over a GLA codebook (seed 2.4) with the eight compass macro-actions.

    A macro-action lasts until the quantised state changes (or max_macro_ticks).
    With no target in view the robot does what ``blind`` says: "stay"
    (the paper: it remains motionless until a target enters its view) or
    "wander" (a named option: straight lines, a new random heading with
    probability 0.05 per tick).

    The greedy action breaks ties at random (the robot's seeded generator), as
    learning does. A state never visited in training (``visits`` all 0, so its
    row is all 0) follows ``unvisited``:
    - "random" (default): a uniformly random macro-action, the same rule as any
      tie, so an unknown state means "no preference", never a fixed heading;
    - "nearest" (named option): the greedy action of the nearest visited code vector;
    - "first": the lowest-index action, "go North" (the old, silent behaviour;
      kept to reproduce earlier results).
    """

    name = "vqql"

    def __init__(self, codebook: np.ndarray, q_values: np.ndarray, attributes: int, blind: str = "stay",
                 max_macro_ticks: int = 100, source: str = "", visits: np.ndarray | None = None,
                 unvisited: str = "random"):
        if blind not in ("stay", "wander"):
            raise ValueError(f"blind: expected 'stay' or 'wander', got {blind!r}")
        if unvisited not in UNVISITED_RULES:
            raise ValueError(f"unvisited: expected one of {', '.join(UNVISITED_RULES)}, got {unvisited!r}")
        if q_values.shape != (len(codebook), len(COMPASS_HEADINGS)):
            raise ValueError(f"q_values: expected shape {(len(codebook), len(COMPASS_HEADINGS))}, got {q_values.shape}")
        self.codebook = np.asarray(codebook, float)
        self.q_values = np.asarray(q_values, float)
        self.attributes = int(attributes)
        self.blind = blind
        self.max_macro_ticks = int(max_macro_ticks)
        self.source = source
        self.unvisited = unvisited
        visited = (np.ones(len(codebook), bool) if visits is None
                   else np.asarray(visits).reshape(len(codebook), -1).sum(axis=1) > 0)
        self.visited = visited
        # "nearest": each unvisited state borrows the row of its nearest visited code vector
        self._row_of = np.arange(len(codebook))
        if unvisited == "nearest" and visited.any() and not visited.all():
            idx, _ = nearest_code(self.codebook[visited], self.codebook[~visited])
            self._row_of[~visited] = np.flatnonzero(visited)[idx]
        self._rng = np.random.default_rng(0)
        self._state = -1
        self._action = 0
        self._ticks = 0
        self._wander_heading = 0.0

    @classmethod
    def from_file(cls, path: str | Path | None = None, params: dict | None = None) -> "VqqlController":
        params = dict(params or {})
        unknown = sorted(set(params) - set(VQQL_PARAMS))
        if unknown:
            raise ValueError(f"controller 'vqql': unknown parameter {unknown[0]!r}; allowed: {', '.join(VQQL_PARAMS)}")
        attributes = params.get("attributes")
        file = resolve_policy_path("vqql", path or params.pop("policy", None), attributes)
        stored, arrays = load_policy(file, "vqql")
        attr = int(stored["attributes"])
        if attributes is not None and int(attributes) != attr:
            raise ValueError(f"attributes: the policy {str(file)!r} uses {attr}, the parameters ask for {attributes}")
        return cls(arrays["codebook"], arrays["q_values"], attr,
                   blind=str(params.get("blind", stored.get("blind", "stay"))),
                   max_macro_ticks=int(params.get("max_macro_ticks", stored.get("max_macro_ticks", 100))),
                   source=str(file), visits=arrays.get("visits"),
                   unvisited=str(params.get("unvisited", "random")))

    def state_of(self, obs: Observation) -> tuple[int, bool]:
        t = np.asarray(obs.targets, float).reshape(-1, 2)
        r = np.asarray(obs.robots, float).reshape(-1, 2)
        x = vq_features(t, np.ones(len(t), bool), r, np.ones(len(r), bool), float(obs.sensing_range), self.attributes)
        index, _ = nearest_code(self.codebook, x)
        return int(index[0]), len(t) > 0

    def choose(self, state: int) -> int:
        """The macro-action for a quantised state (see the class notes on ties and unvisited states)."""
        if self.unvisited == "first":
            return int(np.argmax(self.q_values[state]))
        return greedy_random_tie(self.q_values[self._row_of[state]], self._rng)

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        self._rng = rng
        self._state = -1
        self._ticks = 0
        self._wander_heading = float(obs.pose[2])

    def act(self, obs: Observation) -> Action:
        heading = float(obs.pose[2])
        state, sees_target = self.state_of(obs)
        if not sees_target:
            self._state = -1
            if self.blind == "stay":
                return Action(0.0, 0.0)
            if self._rng.random() < 0.05:
                self._wander_heading = float(self._rng.uniform(-np.pi, np.pi))
            return Action(float(obs.max_speed), _turn_toward(heading, self._wander_heading, obs.max_turn_rate))
        if state != self._state or self._ticks >= self.max_macro_ticks:
            self._state = state
            self._action = self.choose(state)
            self._ticks = 0
        self._ticks += 1
        goal = COMPASS_HEADINGS[self._action]
        return Action(float(obs.max_speed), _turn_toward(heading, goal, obs.max_turn_rate))


VQQL_PARAMS = ("attributes", "blind", "max_macro_ticks", "unvisited", "policy")


def make_lazyq(params: dict | None = None, policy_path: str | None = None) -> LazyQController:
    """Registry factory: a lazyq controller from a policy file (default: the shipped one).
    params: neighbours, bound_neighbours, utility reinforcement|return, tie_break nearest|mean,
    blind memory|wander, arena_radius, wall_margin, heading_change_probability."""
    return LazyQController.from_file(policy_path or None, params)


def make_vqql(params: dict | None = None, policy_path: str | None = None) -> VqqlController:
    """Registry factory: a vqql controller (params: attributes 2|6, blind stay|wander, max_macro_ticks,
    unvisited random|nearest|first)."""
    return VqqlController.from_file(policy_path or None, params)
