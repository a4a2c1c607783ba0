"""The public API H4's brain codes against: construction, params from a scenario, one step."""

import numpy as np
import pytest

import swarm_bus
from robot_agent.alliance import AllianceCore, AllianceParams, BehaviourSet, MotivationState


def test_params_from_scenario_table_and_bad_values():
    scenario = swarm_bus.parse_scenario({"alliance": {"strategy": "II", "mu": 4, "tau": 7.5}})
    params = AllianceParams.from_scenario(scenario.alliance)
    assert (params.strategy, params.mu, params.tau) == ("II", 4, 7.5)
    with pytest.raises(ValueError, match="alliance.phase"):
        AllianceParams(phase="sleepy")
    with pytest.raises(ValueError, match="min_delay"):
        AllianceParams(min_delay=5, max_delay=1)


def test_step_returns_full_state():
    clock = swarm_bus.ManualClock()
    core = AllianceCore("A", [BehaviourSet("push_left", "left"), BehaviourSet("push_right", "right")],
                        AllianceParams(), clock, np.random.default_rng(0))
    clock.advance(0.5)
    state = core.step({"push_left": True, "push_right": False})
    assert isinstance(state, MotivationState)
    assert state.time == 0.5 and state.active is None and state.threshold == 1.0
    assert set(state.motivation) == set(state.impatience) == set(state.category) == {"push_left", "push_right"}
    assert state.motivation["push_right"] == 0.0 and state.motivation["push_left"] > 0
    assert state.task_times == {"A:left": 5.0, "A:right": 5.0}
    with pytest.raises(ValueError, match="unknown behaviour set"):
        core.complete("fly")
