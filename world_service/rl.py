"""The CMOMMT world as a PettingZoo ``ParallelEnv``: a multi-agent environment for
standard reinforcement-learning libraries, over the same world core the swarm runs.

    from world_service.rl import CmommtParallelEnv
    env = CmommtParallelEnv("cmommt-paper")          # a shipped scenario, a file or a Scenario
    obs, infos = env.reset(seed=1000)                 # tuning seeds 1000-1099 (docs/controllers.md)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        obs, rewards, terminations, truncations, infos = env.step(actions)

- ``possible_agents``: the scenario's robot ids, fixed; ``agents``: those alive now.
- Observation (``observation_vector``, float32, 36 values in [-1, 1]): the nearest target
  and the nearest robot per 22.5-degree sector of world-frame bearing as a fraction of the
  sensing range (16 + 16, 1 = nothing in range), then the believed position over the arena
  radius and the heading's cosine and sine. It is built from the robot's own Sensors
  message only, so a controller in the swarm computes the very same vector from its
  Observation (``observation_vector(obs.target_ring, ...)``, docs/rl.md).
- Action: ``Box([-max_speed, -max_turn_rate], [max_speed, max_turn_rate])`` of the robot's
  body, speed in distance per tick and turn rate in radians per tick (clipped to it).
- Reward: the seed's eq. 4 at every step: the number of targets robot i observes, minus 1
  if it sees another robot (section 2.4, Experiment 2; the seed gives it at a trial's last
  step, ``reward_every=K`` gives it only every K-th step, 0 between).
- Terminations: a robot killed or stopped (a scenario fault of kind kill or stop at tick
  ``at``) is terminated at that step and leaves ``agents``; it does not come back.
- Truncation: every agent after ``max_cycles`` steps (default the scenario's ``ticks``).
- Infos: ``tick``, ``targets_observed`` (sum_j b_ij), ``sees_robot`` (k), ``observed_fraction``
  (targets seen by at least one live robot / targets: the paper's A / n at this tick), and
  ``sensors``, the robot's Sensors message itself.

Scenario faults: kill/stop terminate, degrade/restore change the body; link faults
(loss, latency, partition, heal) are ignored, since nothing here travels over a bus; a
fault that brings a robot back or starts one (restart, replace, join, pause, resume) is
refused, since an agent of a ParallelEnv cannot be revived within an episode.

Needs the ``[rl]`` extra (pettingzoo and gymnasium).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np

try:
    from gymnasium import spaces
    from pettingzoo import ParallelEnv
except ImportError as e:  # pragma: no cover (the [rl] extra is in the test extra)
    raise ImportError("world_service.rl needs pettingzoo and gymnasium: pip install 'alliance-swarm[rl]'") from e

from swarm_bus import Command, Scenario, ScenarioError, Sensors, find_scenario, load_scenario

from ._world import CmommtWorld

RING = 16
OBSERVATION_SIZE = 2 * RING + 4
TERMINATING = ("kill", "stop")
BODY_FAULTS = ("degrade", "restore")
IGNORED = ("loss", "latency", "partition", "heal", "world-kill", "monitor-kill")


def observation_vector(target_ring, robot_ring, pose, sensing_range: float, arena_radius: float) -> np.ndarray:
    """The env's observation of one robot, from what its own sensors say (the same function
    for the env and for a controller in the swarm): rings over the sensing range, position
    over the arena radius, heading as cosine and sine; float32 in [-1, 1]."""
    rs = float(sensing_range) if sensing_range > 0 else 1.0
    out = np.empty(OBSERVATION_SIZE, dtype=np.float32)
    for j, ring in enumerate((target_ring, robot_ring)):
        r = np.asarray(ring, dtype=float) if len(ring) == RING else np.full(RING, rs)
        out[j * RING:(j + 1) * RING] = np.clip(r / rs, 0.0, 1.0)
    x, y, h = (float(v) for v in pose)
    out[2 * RING:] = (np.clip(x / arena_radius, -1.0, 1.0), np.clip(y / arena_radius, -1.0, 1.0), math.cos(h),
                      math.sin(h))
    return out


def eq4_reward(targets_observed: int, sees_robot: bool) -> float:
    """The seed's eq. 4: r_i = sum_j b_ij - k, k = 1 when robot i sees another robot."""
    return float(targets_observed) - (1.0 if sees_robot else 0.0)


class CmommtParallelEnv(ParallelEnv):
    metadata = {"name": "alliance_cmommt_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, scenario: Scenario | str | Path = "cmommt-paper", *, max_cycles: int | None = None,
                 reward_every: int = 1, seed: int | None = None, render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: this env renders nothing (plot its Truth with monitor)")
        sc = scenario if isinstance(scenario, Scenario) else _load(scenario)
        if sc.world["kind"] != "cmommt":
            raise ValueError(f"scenario {sc.name!r}: world.kind {sc.world['kind']!r}; this env is the CMOMMT world")
        if not isinstance(reward_every, int) or reward_every < 1:
            raise ValueError(f"reward_every {reward_every!r}: a whole number of steps >= 1")
        self.faults: list[dict] = []
        for i, f in enumerate(sc.faults):
            kind = f["kind"]
            if kind in TERMINATING and f.get("duration", 0) > 0:
                raise ValueError(f"scenario {sc.name!r} faults[{i}]: a {kind} with a duration restarts the robot; "
                                 "an agent of a ParallelEnv cannot be revived (give it no duration)")
            if kind in TERMINATING + BODY_FAULTS:
                self.faults.append(f)
            elif kind not in IGNORED:
                raise ValueError(f"scenario {sc.name!r} faults[{i}]: kind {kind!r} brings a robot back or starts one; "
                                 f"an agent of a ParallelEnv cannot be revived (allowed: {', '.join(TERMINATING + BODY_FAULTS)}, "
                                 f"ignored: {', '.join(IGNORED)})")
        self.scenario = sc
        self.world = CmommtWorld(sc)
        self.possible_agents = list(self.world.possible_agents)
        self.agents: list[str] = []
        self.max_cycles = int(sc.ticks if max_cycles is None else max_cycles)
        self.reward_every = reward_every
        self.arena_radius = float(sc.world["arena_radius"])
        self.render_mode = None
        self._seeds = np.random.default_rng(sc.seed if seed is None else seed)
        self._steps = 0
        self._last_obs: dict[str, np.ndarray] = {}
        # the world's own limits in float64: clipping to the Box's float32 bounds would move a
        # command the world (and a controller in the swarm) leaves as it is
        self._limits = {a: (float(self.world.body(a)["max_speed"]), float(self.world.body(a)["max_turn_rate"]))
                        for a in self.possible_agents}

    # --- spaces: one object per agent, always the same ---------------------------------
    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> spaces.Box:
        self.world._i(agent)  # KeyError naming the robots for an unknown agent
        return spaces.Box(low=-1.0, high=1.0, shape=(OBSERVATION_SIZE,), dtype=np.float32)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> spaces.Box:
        body = self.world.body(agent)
        hi = np.array([body["max_speed"], body["max_turn_rate"]], dtype=np.float32)
        return spaces.Box(low=-hi, high=hi, dtype=np.float32)

    def body_limits(self, agent: str) -> tuple[float, float]:
        """(max_speed, max_turn_rate) of the agent's body, as the world clips (float64; the
        action space's bounds are the same numbers in float32)."""
        self.world._i(agent)
        return self._limits[agent]

    # --- the episode ---------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict | None = None):
        """A new episode. `seed` fixes the world (starts, targets, noise); None draws one from
        the env's own generator (seeded by the constructor's `seed`, default the scenario's)."""
        if seed is None:
            seed = int(self._seeds.integers(0, 2**31 - 1))
        for i, a in enumerate(self.possible_agents):  # sample() differs per agent, and replays per seed
            self.action_space(a).seed(int(seed) + i)
        truth, sensors = self.world.reset(int(seed))
        self._steps = 0
        self._due = sorted(self.faults, key=lambda f: f["at"])
        self._apply_due(0)
        truth, sensors = self.world.observe()
        self.agents = [a for a in self.world.agents if a in sensors]
        obs = {a: self._observe(sensors[a]) for a in self.agents}
        return obs, self._infos(truth, sensors, self.agents)

    def step(self, actions: dict[str, Any]):
        live = list(self.agents)
        commands = {}
        tick = self.world.tick
        for a in live:
            if a not in actions:
                continue  # as a robot that sent nothing: the world's on_missing_command
            act = np.asarray(actions[a], dtype=float).reshape(-1)
            if act.shape != (2,) or not np.all(np.isfinite(act)):
                raise ValueError(f"action of {a!r}: expected [speed, turn_rate] as 2 finite numbers, got {actions[a]!r}")
            v, w = self._limits[a]
            commands[a] = Command(robot=a, tick=tick, speed=min(v, max(-v, float(act[0]))),
                                  turn_rate=min(w, max(-w, float(act[1]))))
        self.world.step(commands)
        self._steps += 1
        died = self._apply_due(self.world.tick)
        truth, sensors = self.world.observe()
        give = self._steps % self.reward_every == 0
        infos = self._infos(truth, sensors, live)
        truncate = self._steps >= self.max_cycles
        obs, rewards, terminations, truncations = {}, {}, {}, {}
        for a in live:
            dead = a not in sensors
            obs[a] = self._last_obs[a] if dead else self._observe(sensors[a])
            rewards[a] = eq4_reward(infos[a]["targets_observed"], infos[a]["sees_robot"]) if give and not dead else 0.0
            terminations[a] = dead or a in died
            truncations[a] = truncate and not terminations[a]
        self.agents = [a for a in live if not (terminations[a] or truncations[a])]
        return obs, rewards, terminations, truncations, infos

    def close(self) -> None:
        pass

    # --- helpers -------------------------------------------------------------------------------
    def _apply_due(self, tick: int) -> set[str]:
        """Faults due at `tick` (after the physics reached it, as the swarm's barrier does)."""
        died: set[str] = set()
        while self._due and self._due[0]["at"] <= tick:
            f = self._due.pop(0)
            for rid in _targets(f["target"]):
                if f["kind"] in TERMINATING:
                    self.world.set_alive(rid, False)
                    died.add(rid)
                elif f["kind"] == "degrade":
                    self.world.degrade(rid, dict(f.get("params") or {}))
                else:
                    self.world.restore(rid)
            if f["kind"] == "degrade" and f.get("duration", 0) > 0:
                undo = dict(f, kind="restore", at=f["at"] + f["duration"], duration=0)
                self._due.append(undo)
                self._due.sort(key=lambda g: g["at"])
        return died

    def _observe(self, s: Sensors) -> np.ndarray:
        v = observation_vector(s.target_ring, s.robot_ring, s.pose, s.sensing_range, self.arena_radius)
        self._last_obs[s.robot] = v
        return v

    def _infos(self, truth, sensors: dict[str, Sensors], agents: list[str]) -> dict[str, dict]:
        n_targets = max(1, len(truth.targets))
        seen = set()
        for row, alive in zip(truth.observing, truth.alive):
            if alive:
                seen.update(row)
        fraction = len(seen) / n_targets if truth.targets else 0.0
        out = {}
        for a in agents:
            i = self.world._i(a)
            s = sensors.get(a)
            out[a] = {"tick": truth.tick, "targets_observed": len(truth.observing[i]) if truth.alive[i] else 0,
                      "sees_robot": bool(s is not None and len(s.robots) > 0), "observed_fraction": fraction,
                      "sensors": s}
        return out


def _targets(spec) -> list[str]:
    items = [t.strip() for t in spec.split(",")] if isinstance(spec, str) else list(spec)
    return [t[len("robot/"):] if t.startswith("robot/") else t for t in items if t]


def _load(name: str | Path) -> Scenario:
    """A scenario file, or the name of a shipped one (swarm_bus.find_scenario)."""
    p = Path(name)
    if p.suffix or p.exists():
        return load_scenario(p)
    try:
        shipped = find_scenario(str(name))
    except ScenarioError:
        raise ValueError(f"scenario {str(name)!r}: no such file, and not a shipped scenario's name") from None
    return load_scenario(shipped)
