"""Controllers and missions as plugins: ours through our entry points, anyone's by entry
point or "package.module:factory"; a bad plugin stops `swarm up` and `swarm sim` with
exit 2, naming the plugin and the field, before anything starts."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

import swarm_bus
from swarm_bus import _plugins

REPO = Path(__file__).resolve().parents[2]

# A controller and a mission of a package that is not ours, importable from the test's folder.
PLUGIN = '''
import msgspec
from robot_agent.controllers import Action
from robot_agent import CmommtMission

class Params(msgspec.Struct, forbid_unknown_fields=True):
    turn_rate: float = msgspec.field(default=0.1)

class Circle:
    Params = Params
    def __init__(self, params):
        self.turn_rate = params.turn_rate
    def reset(self, rng, obs):
        pass
    def act(self, obs):
        return Action(speed=obs.max_speed, turn_rate=self.turn_rate)

class MissionParams(msgspec.Struct, forbid_unknown_fields=True):
    label: str = "x"

class Labelled(CmommtMission):
    Params = MissionParams
    def __init__(self, spec, scenario, rng, params):
        super().__init__(spec, scenario, rng)
        self.label = params.label
'''


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    (tmp_path / "myplugin.py").write_text(PLUGIN)
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('the plugin cannot start')\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for name in ("myplugin", "broken_plugin"):
        sys.modules.pop(name, None)
    for key in [k for k in _plugins._loaded if k[1].startswith(("myplugin", "broken_plugin"))]:
        _plugins._loaded.pop(key)


def test_our_entry_points_are_the_shipped_table_and_resolve_through_metadata():
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"]
    for kind, group in _plugins.GROUPS.items():
        assert project[group] == _plugins.SHIPPED[kind]
        for name in _plugins.SHIPPED[kind]:
            plugin = _plugins.load(kind, name)
            assert plugin.origin.startswith("alliance-swarm (entry point"), plugin.origin  # installed, not the copy
            assert plugin.distribution == "alliance-swarm"
    assert _plugins.load("controller", "boxpush").mission == "boxpush"
    assert _plugins.load("controller", "a-cmommt").mission == "cmommt"


def test_a_module_path_controller_and_mission_run_in_a_brain(plugin_dir):
    from robot_agent import RobotBrain
    from swarm_bus import SimClock

    raw = {"ticks": 20, "robots": [{"name": "c", "count": 2, "controller": "myplugin:Circle",
                                    "controller_params": {"turn_rate": 0.3},
                                    "mission": "myplugin:Labelled", "mission_params": {"label": "yes"}}]}
    sc = swarm_bus.parse_scenario(raw)
    spec = sc.robots[0]
    assert (spec.controller, spec.mission, spec.mission_params) == ("myplugin:Circle", "myplugin:Labelled", {"label": "yes"})
    brain = RobotBrain(spec, sc, SimClock(sc.tick_seconds), seed=1)
    assert brain.mission.label == "yes" and brain.mission.controller.turn_rate == 0.3
    from deploy.sim import simulate

    run = simulate(sc, 1)
    # the plugin drove: full speed, constant turn, so each body's heading changed by 0.3 per tick
    h0, h1 = run.truths[5].poses[0][2], run.truths[6].poses[0][2]
    assert (h1 - h0) % (2 * np.pi) == pytest.approx(0.3)


CASES = {
    "unknown name": ({"controller": "no-such-controller"}, "robots[0].controller",
                     "unknown controller 'no-such-controller'"),
    "import error": ({"controller": "broken_plugin:Circle"}, "robots[0].controller",
                     "controller 'broken_plugin:Circle': importing 'broken_plugin' failed: RuntimeError: the plugin cannot start"),
    "missing module": ({"controller": "not_installed_pkg.mod:Circle"}, "robots[0].controller",
                       "controller 'not_installed_pkg.mod:Circle': no module named 'not_installed_pkg'"),
    "missing attribute": ({"controller": "myplugin:Square"}, "robots[0].controller",
                          "controller 'myplugin:Square': module 'myplugin' has no attribute 'Square'"),
    "bad parameter": ({"controller": "myplugin:Circle", "controller_params": {"turn_rate": "fast"}},
                      "robots[0].controller_params.turn_rate", "(a parameter of controller 'myplugin:Circle')"),
    "unknown parameter": ({"controller": "myplugin:Circle", "controller_params": {"speed": 3}},
                          "robots[0].controller_params.speed", "unknown key; allowed keys here are: turn_rate"),
    "unknown mission": ({"mission": "no-such-mission"}, "robots[0].mission", "mission 'no-such-mission': unknown"),
    "bad mission parameter": ({"mission": "myplugin:Labelled", "mission_params": {"label": 3}},
                              "robots[0].mission_params.label", "(a parameter of mission 'myplugin:Labelled')"),
    "policy for a controller that reads none": ({"controller": "myplugin:Circle", "policy": "pyproject.toml"},
                                                "robots[0].policy", "reads no policy file"),
}


def _raw(group: dict) -> dict:
    return {"name": "bad-plugin", "ticks": 20, "robots": [{"name": "c", "count": 2, **group}]}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_plugin_is_refused_at_its_field(case, plugin_dir):
    group, field, said = CASES[case]
    if "policy" in group:
        (plugin_dir / "pyproject.toml").write_text("")
    with pytest.raises(swarm_bus.ScenarioError) as info:
        swarm_bus.parse_scenario(_raw(group))
    assert info.value.field == field and said in str(info.value)


@pytest.mark.parametrize("command", ["up", "sim"])
def test_swarm_up_and_sim_exit_2_naming_the_plugin_before_anything_starts(command, plugin_dir):
    import json

    for case in ("unknown name", "import error", "bad parameter", "bad mission parameter"):
        group, field, said = CASES[case]
        f = plugin_dir / "bad.json"
        f.write_text(json.dumps(_raw(group)))
        out = plugin_dir / "run"
        p = subprocess.run([sys.executable, "-m", "deploy.cli", command, str(f), "--out", str(out), "--no-progress"],
                           cwd=plugin_dir, capture_output=True, text=True, timeout=120)
        assert p.returncode == 2, (case, p.stdout, p.stderr)
        assert p.stderr.startswith(f"swarm {command}: bad scenario: scenario field {field!r}: "), (case, p.stderr)
        assert said in p.stderr, (case, p.stderr)
        assert not out.exists(), case  # nothing started, no run folder


def test_the_json_schema_rejects_what_the_validator_rejects_for_an_installed_plugin(plugin_dir):
    import jsonschema

    import myplugin

    _plugins.register("controller", "circle-t", myplugin.Circle)
    _plugins.register("mission", "labelled-t", myplugin.Labelled)
    try:
        validator = jsonschema.Draft7Validator(swarm_bus.scenario_json_schema())
        good = {"controller": "circle-t", "controller_params": {"turn_rate": 0.2},
                "mission": "labelled-t", "mission_params": {"label": "a"}}
        cases = {
            "good": (good, True),
            "unknown controller": ({"controller": "circle-x"}, False),
            "parameter of the wrong type": ({**good, "controller_params": {"turn_rate": "fast"}}, False),
            "unknown parameter": ({**good, "controller_params": {"radius": 3}}, False),
            "unknown mission": ({**good, "mission": "labelled-x"}, False),
            "mission parameter of the wrong type": ({**good, "mission_params": {"label": 3}}, False),
            "a module path": ({"controller": "myplugin:Circle", "controller_params": {"turn_rate": 0.2}}, True),
        }
        for case, (group, ok) in cases.items():
            raw = _raw(group)
            try:
                swarm_bus.parse_scenario(raw)
                accepted = True
            except swarm_bus.ScenarioError:
                accepted = False
            assert accepted == ok, case
            assert validator.is_valid(raw) == ok, case
    finally:
        _plugins.unregister("controller", "circle-t")
        _plugins.unregister("mission", "labelled-t")


def test_a_source_checkout_without_metadata_still_finds_ours(monkeypatch):
    def missing(name):
        raise _plugins.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(_plugins, "_own", None)
    monkeypatch.setattr(_plugins, "_loaded", {})
    monkeypatch.setattr(_plugins, "_scan", {})
    monkeypatch.setattr(_plugins.metadata, "distribution", missing)
    monkeypatch.setattr(_plugins.metadata, "entry_points", lambda group: [])
    assert _plugins.names("controller", _plugins.OWN_DISTRIBUTION) == sorted(_plugins.SHIPPED["controller"])
    assert _plugins.load("controller", "a-cmommt").params is _plugins.load("controller", "local").params
    assert _plugins.load("mission", "boxpush").factory.__name__ == "BoxPushMission"
