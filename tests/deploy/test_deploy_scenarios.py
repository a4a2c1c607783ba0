"""Bad scenarios are refused before anything starts, with a message naming the field."""

from __future__ import annotations

import psutil
import pytest

from deploy import _scenarios
from deploy.cli import main

BAD = {
    "unknown key": ("ticks = 10\nspeeed = 3\n", ["'speeed'", "unknown key", "allowed keys"]),
    "wrong type": ("ticks = \"many\"\n", ["'ticks'", "expected an integer", "str"]),
    "out of range": ("[world]\ntarget_speed = -5\n", ["'world.target_speed'", "below the minimum"]),
    "bad choice": ("mode = \"sometimes\"\n", ["'mode'", "'lockstep', 'realtime'"]),
    "bad controller": ("[[robots]]\nname = \"r\"\ncontroller = \"smart\"\n", ["'robots[0].controller'", "'a-cmommt'"]),
    "bad TOML": ("ticks = = 3\n", ["not valid TOML"]),
}


@pytest.mark.parametrize("kind", sorted(BAD))
@pytest.mark.parametrize("command", ["up", "sim", "compose"])
def test_bad_scenario_is_refused_with_a_clear_message(kind, command, tmp_path, capsys):
    text, expected = BAD[kind]
    f = tmp_path / "bad.toml"
    f.write_text(text)
    out = tmp_path / "run"
    args = [command, str(f)] + (["--out", str(out)] if command != "compose" else [])
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    assert main(args) == 2
    err = capsys.readouterr().err
    for piece in expected:
        assert piece in err, (piece, err)
    assert not out.exists(), "nothing may be started or written for a bad scenario"
    assert {p.pid for p in psutil.Process().children(recursive=True)} <= before


def test_missing_file_lists_the_shipped_scenarios(capsys):
    assert main(["up", "no-such-scenario"]) == 2
    err = capsys.readouterr().err
    assert "cmommt-paper" in err and "cmommt-chaos" in err


def test_scale_of_an_unknown_group_names_the_groups(capsys):
    assert main(["up", "cmommt-paper", "--scale", "robots=3"]) == 2
    assert "no group named 'robots'" in capsys.readouterr().err
    assert main(["up", "cmommt-paper", "--scale", "r:3"]) == 2
    assert "GROUP=N" in capsys.readouterr().err


def test_shipped_scenarios_load_and_match_the_design():
    paper = _scenarios.resolve("cmommt-paper")
    assert paper.robot_ids == [f"r{i}" for i in range(10)]
    assert paper.mode == "lockstep" and paper.ticks == 1000
    assert {r.controller for r in paper.robots} == {"a-cmommt"}
    w = paper.world
    assert (w["arena_radius"], w["sensing_range"], w["targets"], w["target_speed"], w["target_motion"],
            w["heading_change_probability"]) == (5000, 1000, 10, 20, "random", 0.05)
    assert paper.bodies["cmommt"]["max_speed"] == 40
    chaos = _scenarios.resolve("cmommt-chaos")
    kinds = [f["kind"] for f in chaos.faults]
    assert {"kill", "restart", "partition", "loss"} <= set(kinds)
    assert any(f["kind"] == "loss" and f["params"]["probability"] == 0.2 for f in chaos.faults)
    for name in _scenarios.shipped():
        _scenarios.resolve(name)


def test_overrides_and_demo():
    s = _scenarios.resolve("cmommt-chaos", seed=7, ticks=250, mode="realtime")
    assert s.seed == 7 and s.ticks == 250 and s.mode == "realtime"
    assert s.faults and all(f["at"] < 250 for f in s.faults)  # later faults are simply not reached
    assert _scenarios.resolve("cmommt-paper", scale=["r=3"]).robot_ids == ["r0", "r1", "r2"]
    # scaled down below the robots its faults name, chaos is refused up front (not by the monitor)
    with pytest.raises(_scenarios.ScenarioError, match=r"faults\[0\]\.target.*unknown robot 'r3'"):
        _scenarios.resolve("cmommt-chaos", scale=["r=3"])
    d = _scenarios.demo_scenario()
    assert d.name == "demo" and len(d.robots) == 10 and d.ticks == 1000 and d.mode == "lockstep"
    assert [(f["at"], f["kind"], f["target"]) for f in d.faults] == [(300, "kill", "r3"), (600, "restart", "r3")]


def test_cmommt_dense_is_cmommt_paper_in_the_arena_chosen_on_tuning_seeds():
    dense, paper = _scenarios.resolve("cmommt-dense").raw, _scenarios.resolve("cmommt-paper").raw
    assert dense["world"]["arena_radius"] == 2500.0  # bench/results/fig3_sensitivity.md's choice
    # the scenario bench/fig3_sensitivity.py --evaluate scores (cmommt-paper with one override)
    paper = dict(paper, name="cmommt-dense", description=dense["description"],
                 world=dict(paper["world"], arena_radius=2500.0))
    assert dense == paper
