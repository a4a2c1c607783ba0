"""The typed schema around the validator: shipped scenarios, names, dump/load, the JSON
Schema, the controller-parameter registry, --set overrides and the generated docs."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import jsonschema
import msgspec
import pytest

import swarm_bus
from deploy import _scenarios
from deploy.cli import main
from swarm_bus import _plugins
from swarm_bus import _schema as S
from swarm_bus._schema_doc import BEGIN, END, markdown_table

REPO = Path(__file__).resolve().parents[2]
RESOLVED = ("name", "mode", "ticks", "seed", "tick_seconds", "world", "bodies", "groups", "alliance",
            "controllers", "bus", "monitor", "faults")


def _resolved(sc: swarm_bus.Scenario) -> dict:
    return {k: getattr(sc, k) for k in RESOLVED} | {"robots": sc.robots}


@pytest.mark.parametrize("name", _scenarios.shipped())
def test_every_shipped_scenario_loads_by_name_and_round_trips(name, tmp_path):
    by_name = swarm_bus.load_scenario(name)
    assert by_name.source == str(_scenarios.find_scenario(name))
    path = tmp_path / "scenario.json"
    swarm_bus.dump_scenario(by_name, path)
    again = swarm_bus.load_scenario(path)
    assert _resolved(again) == _resolved(by_name)
    swarm_bus.dump_scenario(again, tmp_path / "twice.json")
    assert (tmp_path / "twice.json").read_text() == path.read_text()


@pytest.mark.parametrize("name", _scenarios.shipped())
def test_every_shipped_scenario_passes_the_json_schema(name):
    raw = tomllib.loads(_scenarios.find_scenario(name).read_text())
    validator = jsonschema.Draft7Validator(swarm_bus.scenario_json_schema())
    assert [e.message for e in validator.iter_errors(raw)] == []


def test_load_scenario_by_name_and_unknown_names():
    assert swarm_bus.load_scenario("cmommt-paper").robot_ids == [f"r{i}" for i in range(10)]
    assert swarm_bus.load_scenario("cmommt-paper.toml").name == "cmommt-paper"
    with pytest.raises(swarm_bus.ScenarioError, match="shipped scenarios: .*cmommt-chaos"):
        swarm_bus.load_scenario("no-such-scenario")
    with pytest.raises(swarm_bus.ScenarioError, match="no scenario file '../cmommt-paper'"):
        swarm_bus.load_scenario("../cmommt-paper")  # a name never walks out of the scenario folder


def test_defaults_are_the_fixed_cmommt_parameters():
    sc = swarm_bus.parse_scenario({})
    w = sc.world
    assert (w["arena_radius"], w["sensing_range"], w["targets"], w["target_speed"], w["target_motion"],
            w["heading_change_probability"]) == (5000.0, 1000.0, 10, 20.0, "random", 0.05)
    assert sc.ticks == 1000 and len(sc.robots) == 10 and sc.bodies["cmommt"]["max_speed"] == 40.0
    assert sc.bodies["cmommt"]["sensing_range"] == 1000.0  # -1 resolved to the world's
    assert sc.faults == [] and sc.bus["impairments"] == []


def test_swarm_schema_prints_the_json_schema(capsys):
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    jsonschema.Draft7Validator.check_schema(schema)
    assert schema["$schema"] == "http://json-schema.org/draft-07/schema#"
    group = schema["definitions"]["Group"]
    names, path = group["properties"]["controller"]["anyOf"]  # an installed name, or package.module:factory
    assert set(names["enum"]) >= {"a-cmommt", "local", "lazyq", "boxpush"} and path["pattern"]
    assert set(group["properties"]["mission"]["anyOf"][0]["enum"]) >= {"", "cmommt", "boxpush"}
    assert "weight_rule" in schema["definitions"]["ACmommtParams"]["properties"]


class TwirlParams(S.Table):
    rate: S.number(0.0, 10.0) = 1.0


def test_a_plugin_controller_declares_its_parameters():
    raw = {"robots": [{"name": "s", "count": 2, "controller": "twirl-test", "controller_params": {"rate": 3.0}}]}
    with pytest.raises(swarm_bus.ScenarioError, match="unknown controller 'twirl-test'"):
        swarm_bus.parse_scenario(raw)
    swarm_bus.register_controller_params("twirl-test", TwirlParams)
    try:
        assert swarm_bus.parse_scenario(raw).robots[0].controller_params == {"rate": 3.0}
        raw["robots"][0]["controller_params"] = {"rate": 30.0}
        with pytest.raises(swarm_bus.ScenarioError) as info:
            swarm_bus.parse_scenario(raw)
        assert str(info.value) == ("scenario field 'robots[0].controller_params.rate': 30.0 is above the maximum "
                                   "10.0 (allowed: 0 to 10) (a parameter of controller 'twirl-test')")
        validator = jsonschema.Draft7Validator(swarm_bus.scenario_json_schema())
        assert not validator.is_valid(raw)
        raw["robots"][0]["controller_params"] = {"rate": 3.0}
        assert validator.is_valid(raw)
    finally:
        _plugins._CONTROLLER_SCHEMAS.pop("twirl-test")
        _plugins._resolved.pop("twirl-test", None)


def test_a_controller_schema_from_param_specs_and_module_paths():
    from robot_agent.controllers import FORCE_PARAMS

    assert {f.name for f in msgspec.structs.fields(_plugins.controller_params_schema("a-cmommt"))} == set(FORCE_PARAMS)
    assert _plugins.controller_params_schema("a-cmommt") is _plugins.controller_params_schema("local")  # one spec, one Struct
    swarm_bus.register_controller_params("broken", "no_such_module:PARAMS")
    try:
        with pytest.raises(swarm_bus.ScenarioError, match="'robots\\[0\\].controller': controller 'broken': its "
                                                          "parameter schema cannot be loaded"):
            swarm_bus.parse_scenario({"robots": [{"name": "b", "controller": "broken"}]})
    finally:
        _plugins._CONTROLLER_SCHEMAS.pop("broken")


def test_set_overrides_are_read_as_toml_and_validated_once():
    sc = swarm_bus.load_scenario("cmommt-paper")
    assert swarm_bus.parse_set("world.targets=5") == ("world.targets", 5)
    assert swarm_bus.parse_set("name=run-7") == ("name", "run-7")  # not TOML: a string
    assert swarm_bus.parse_set('mode="realtime"') == ("mode", "realtime")
    changed = swarm_bus.apply_sets(sc, ["world.targets=5", "robots[0].count=3", "alliance.tau=2.5"])
    assert changed.world["targets"] == 5 and changed.robot_ids == ["r0", "r1", "r2"] and changed.alliance["tau"] == 2.5
    assert sc.world["targets"] == 10  # the original is untouched
    with pytest.raises(swarm_bus.ScenarioError, match="'world.targets': expected an integer, got str 'many'"):
        swarm_bus.apply_sets(sc, ["world.targets=many"])
    with pytest.raises(swarm_bus.ScenarioError, match="expected FIELD=VALUE"):
        swarm_bus.parse_set("world.targets")
    with pytest.raises(swarm_bus.ScenarioError, match="robots\\[5\\]"):
        swarm_bus.apply_sets(sc, ["robots[5].count=3"])


def test_the_docs_scenario_tables_are_generated_from_the_schema():
    text = (REPO / "docs" / "usage.md").read_text()
    block = text[text.index(BEGIN): text.index(END) + len(END)] + "\n"
    assert block == markdown_table(), "run: python -m swarm_bus._schema_doc docs/usage.md"


def test_every_fault_kind_of_the_wire_has_a_schema():
    assert set(S.FAULT_TYPES) == set(swarm_bus.FAULT_KINDS)


def test_the_learned_controllers_schemas_list_exactly_the_parameters_they_read():
    from robot_agent.learning import _controllers as learned

    assert {f.name for f in msgspec.structs.fields(S.LazyqParams)} == set(learned.LAZYQ_PARAMS)
    assert {f.name for f in msgspec.structs.fields(S.VqqlParams)} == set(learned.VQQL_PARAMS)
