"""One validation vocabulary: the wire and the scenario take a degrade and a burst by the same
Structs (the same fields, the same bounds), and say what is wrong with a field in the same words."""

from __future__ import annotations

import pytest

import swarm_bus
from swarm_bus import InvalidMessage, ScenarioError, WorldControl, decode, encode, parse_fault

ROBOTS = ["r0", "r1"]


def test_a_loss_fault_burst_takes_the_impairment_rules_defaults():
    # the impairment engine fills loss_bad 1, loss_good 0; a loss fault's burst may leave them out too
    f = parse_fault({"kind": "loss", "at": 0, "target": "", "params": {"burst": {"p_enter": 0.1, "p_exit": 0.5}}}, ROBOTS)
    assert (f.params.burst.loss_bad, f.params.burst.loss_good) == (1.0, 0.0)
    with pytest.raises(ScenarioError, match=r"'fault.params.burst.p_exit': is required"):
        parse_fault({"kind": "loss", "at": 0, "params": {"burst": {"p_enter": 0.1}}}, ROBOTS)


def test_a_degrade_fault_takes_every_parameter_the_world_degrades():
    f = parse_fault({"kind": "degrade", "at": 0, "target": "r0", "params": {"max_turn_rate": 0.1}}, ROBOTS)
    assert f.params.max_turn_rate == 0.1
    with pytest.raises(ScenarioError, match=r"'fault.params.max_turn_rate': 5000 is above the maximum 1000"):
        parse_fault({"kind": "degrade", "at": 0, "target": "r0", "params": {"max_turn_rate": 5000}}, ROBOTS)


@pytest.mark.parametrize("params", [{"sensor_noise_range": 5e5}, {"max_turn_rate": 5000.0}, {"max_speed": 2e6}])
def test_the_wire_refuses_a_degrade_the_scenario_refuses(params):
    with pytest.raises(ScenarioError):
        parse_fault({"kind": "degrade", "at": 0, "target": "r0", "params": params}, ROBOTS)
    with pytest.raises(InvalidMessage, match=f"field 'params.{next(iter(params))}': .* is above the maximum"):
        decode(encode(WorldControl(op="degrade", robot="r0", params=params)))


def test_the_wire_and_the_scenario_say_a_field_error_in_the_same_words():
    fault = {"kind": "loss", "at": 0, "target": "", "params": {"probability": 2.0}}
    with pytest.raises(ScenarioError) as scenario:
        parse_fault(fault, ROBOTS, where="")
    with pytest.raises(InvalidMessage) as wire:
        swarm_bus.Fault.from_fields(fault)
    assert scenario.value.message == "2.0 is above the maximum 1.0 (allowed: 0 to 1)"
    assert wire.value.reason == f"field 'params.probability': {scenario.value.message}"
