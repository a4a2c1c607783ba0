"""Properties of the spin controller itself (no swarm): whatever it observes, it
commands what a body can do, and it parameters are checked before anything runs."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import swarm_bus
from robot_agent.controllers import Observation, make_controller

coord = st.floats(-2000, 2000, allow_nan=False)


@st.composite
def observations(draw):
    k = draw(st.integers(0, 5))
    targets = np.array([[draw(coord), draw(coord)] for _ in range(k)]).reshape(-1, 2)
    return Observation(tick=draw(st.integers(0, 10_000)), time=0.0,
                       pose=np.array([draw(coord), draw(coord), draw(st.floats(-math.pi, math.pi))]),
                       targets=targets, robots=np.zeros((0, 2)), target_ring=np.full(16, 1000.0),
                       robot_ring=np.full(16, 1000.0), sensing_range=1000.0,
                       max_speed=draw(st.floats(0, 40)), max_turn_rate=draw(st.floats(0, math.pi)))


@settings(max_examples=300, deadline=None)
@given(obs=observations(), turn=st.floats(0, math.pi), standoff=st.floats(0, 1000), seed=st.integers(0, 2**32))
def test_commands_stay_within_the_body_limits(obs, turn, standoff, seed):
    c = make_controller("spin", {"turn_rate": turn, "standoff": standoff})
    c.reset(np.random.default_rng(seed), obs)
    a = c.act(obs)
    assert 0.0 <= a.speed <= obs.max_speed + 1e-9
    assert abs(a.turn_rate) <= obs.max_turn_rate + 1e-9
    if len(obs.targets) == 0:
        assert a.speed == pytest.approx(obs.max_speed)  # circling at full speed by default


def test_bad_parameters_are_refused_naming_the_field():
    raw = {"robots": [{"name": "s", "count": 2, "controller": "spin", "controller_params": {"turn_rate": 4.0}}]}
    with pytest.raises(swarm_bus.ScenarioError) as info:
        swarm_bus.parse_scenario(raw)
    assert info.value.field == "robots[0].controller_params.turn_rate"
    assert "(a parameter of controller 'spin')" in str(info.value)


def test_the_plugin_is_found_by_its_entry_point():
    from swarm_bus import _plugins

    plugin = _plugins.load("controller", "spin")
    assert plugin.distribution == "spin-controller" and "spin" in swarm_bus.controller_names()
    schema = swarm_bus.scenario_json_schema()
    assert "controller.spin.SpinParams" in schema["definitions"]
