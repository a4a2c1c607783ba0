"""Shipped scenarios by name: package data found through the entry-point group
alliance_swarm.scenarios (importlib.resources) or a folder added in-process, never a path
that a package below deploy builds to deploy/scenarios (docs/architecture.md, "Dependencies")."""

from __future__ import annotations

import ast
import os
import subprocess
import sys

import pytest

import swarm_bus
from swarm_bus import ScenarioError, _scenario
from tests.helpers import REPO

TINY = """\
seed = 1
ticks = 10
mode = "lockstep"
[world]
kind = "cmommt"
[[robots]]
name = "r"
count = 1
controller = "a-cmommt"
"""


@pytest.fixture
def own_folders(monkeypatch):
    """SCENARIO_DIRS as this test leaves it: its additions gone afterwards."""
    monkeypatch.setattr(_scenario, "SCENARIO_DIRS", list(_scenario.SCENARIO_DIRS))


def test_a_folder_added_in_process_is_found_by_name(tmp_path, own_folders, monkeypatch):
    (tmp_path / "tiny-field.toml").write_text(TINY)
    monkeypatch.chdir(REPO)  # no file of that name here: it must come from the folder
    with pytest.raises(ScenarioError, match="no scenario file 'tiny-field'"):
        swarm_bus.find_scenario("tiny-field")
    swarm_bus.add_scenario_dir(tmp_path)
    swarm_bus.add_scenario_dir(tmp_path)  # once is enough: not listed twice
    assert swarm_bus.find_scenario("tiny-field") == tmp_path / "tiny-field.toml"
    assert swarm_bus.load_scenario("tiny-field").ticks == 10
    assert "tiny-field" in swarm_bus.shipped_scenarios() and "cmommt-paper" in swarm_bus.shipped_scenarios()
    assert [str(d) for d in _scenario.scenario_dirs()].count(str(tmp_path)) == 1


def test_an_installed_packages_entry_point_ships_scenarios_to_a_process_that_never_imports_deploy(tmp_path):
    """Ours through our entry point (deploy's package data), and a user's package's the same way:
    nothing but importlib.metadata and importlib.resources, no path built to deploy/scenarios."""
    (tmp_path / "myfields" / "fields").mkdir(parents=True)
    (tmp_path / "myfields" / "__init__.py").write_text("")
    (tmp_path / "myfields" / "fields" / "tiny-field.toml").write_text(TINY)
    dist = tmp_path / "myfields-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: myfields\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[alliance_swarm.scenarios]\nmine = myfields:fields\n")
    code = ("import sys, swarm_bus; from world_service.rl import _load; "
            "print(swarm_bus.find_scenario('cmommt-paper')); print(_load('boxpush-failure').source); "
            "print(swarm_bus.load_scenario('tiny-field').source); print('tiny-field' in swarm_bus.shipped_scenarios()); "
            "print(sorted(m for m in sys.modules if m.startswith('deploy')))")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(tmp_path), os.environ.get("PYTHONPATH", "")) if p))
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    ours, rl_found, theirs, listed, deploy_modules = out.stdout.splitlines()
    assert ours.endswith("deploy/scenarios/cmommt-paper.toml") and rl_found.endswith("boxpush-failure.toml")
    assert theirs == str(tmp_path / "myfields" / "fields" / "tiny-field.toml") and listed == "True"
    assert set(ast.literal_eval(deploy_modules)) <= {"deploy"}, "at most the package anchor of its data, none of its code"
