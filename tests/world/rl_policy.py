"""A linear policy trained in world_service.rl's env, as a controller of the swarm: the
controller docs/rl.md shows, used by tests/world/test_world_rl.py.

The policy maps the env's observation (world_service.rl.observation_vector) to
[speed, turn_rate]; the controller computes that very vector from its Observation, so it
drives a robot of the swarm as the policy drove the agent of the env."""

from __future__ import annotations

import msgspec
import numpy as np

from robot_agent.controllers import Action, Observation
from world_service.rl import OBSERVATION_SIZE, observation_vector


def linear_action(weights: np.ndarray, obs: np.ndarray, max_speed: float, max_turn_rate: float) -> np.ndarray:
    """[speed, turn_rate] = limits x tanh(W @ [obs, 1]): the policy, the same in env and swarm."""
    a = np.tanh(weights @ np.append(obs.astype(np.float64), 1.0))
    return np.array([a[0] * max_speed, a[1] * max_turn_rate])


class Params(msgspec.Struct, forbid_unknown_fields=True, kw_only=True):
    weights: str  # an .npz file with an array "weights" of shape (2, OBSERVATION_SIZE + 1)
    arena_radius: float = 5000.0  # the env's: the observation's position is over it


class LinearPolicy:
    name = "linear-policy"

    def __init__(self, params: Params):
        self.weights = np.load(params.weights)["weights"]
        if self.weights.shape != (2, OBSERVATION_SIZE + 1):
            raise ValueError(f"{params.weights}: weights of shape {self.weights.shape}, expected (2, {OBSERVATION_SIZE + 1})")
        self.arena_radius = params.arena_radius

    def reset(self, rng: np.random.Generator, obs: Observation) -> None:
        pass

    def act(self, obs: Observation) -> Action:
        v = observation_vector(obs.target_ring, obs.robot_ring, obs.pose, obs.sensing_range, self.arena_radius)
        speed, turn = linear_action(self.weights, v, obs.max_speed, obs.max_turn_rate)
        return Action(speed=float(speed), turn_rate=float(turn))


def factory(params: Params) -> LinearPolicy:
    return LinearPolicy(params)


factory.Params = Params  # the schema of its parameters (docs/plugins.md)
