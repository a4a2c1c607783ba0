"""The one validation pass: every broken scenario of broken_cases.py is refused with its
exact message, by the library, by `swarm up` and `swarm sim` (exit 2, no traceback,
nothing started), and, where JSON Schema can say the rule, by the published schema."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import jsonschema
import psutil
import pytest

import swarm_bus
from broken_cases import BASE, CASES
from deploy.cli import main

BY_ID = {c.id: c for c in CASES}
PY = sys.executable
REPO = Path(__file__).resolve().parents[2]


def _message(e: Exception) -> str:
    return str(e).replace(str(Path.cwd()), "CWD")


def test_the_table_has_the_issue_cases_and_ten_of_our_own():
    assert sum(c.issue for c in CASES) == 18
    assert sum(not c.issue for c in CASES) >= 10
    assert len(BY_ID) == len(CASES), "case ids are unique"


def test_the_base_scenario_is_valid():
    assert swarm_bus.parse_scenario(BASE).robot_ids == ["r0", "r1", "r2"]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_broken_scenario_is_refused_with_its_message(case):
    with pytest.raises(swarm_bus.ScenarioError) as info:
        swarm_bus.parse_scenario(case.raw())
    assert _message(info.value) == case.message
    assert case.message.startswith(f"scenario field {info.value.field!r}: ")


@pytest.fixture(scope="module")
def json_schema():
    schema = swarm_bus.scenario_json_schema()
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_the_json_schema_rejects_what_it_can_express(case, json_schema):
    rejected = not json_schema.is_valid(case.raw())
    # schema=False cases are the rules only the validator can check: the JSON Schema lets
    # them through (if it caught one, the table would be wrong about which rules need the validator)
    assert rejected == case.schema, (case.id, [e.message for e in json_schema.iter_errors(case.raw())])


def test_rules_only_the_validator_catches(json_schema, capsys):
    only = sorted(c.id for c in CASES if not c.schema)
    with capsys.disabled():
        print("\nrules only the validator catches (JSON Schema accepts these):\n  " + "\n  ".join(only))
    assert "fault names an unknown robot" in only and "fault at tick == ticks" in only
    assert "NaN start pose" in only  # JSON has no NaN; TOML does


def _children() -> set[int]:
    return {p.pid for p in psutil.Process().children(recursive=True)}


@pytest.mark.parametrize("command", ["up", "sim"])
def test_swarm_up_and_sim_refuse_every_case_before_starting_anything(command, tmp_path, capsys):
    before = _children()
    for case in CASES:
        f = tmp_path / "bad.json"
        f.write_text(json.dumps(case.raw()))  # Python's json keeps NaN
        out = tmp_path / "run"
        assert main([command, str(f), "--out", str(out), "--no-progress"]) == 2, case.id
        err = capsys.readouterr().err
        assert err.replace(str(Path.cwd()), "CWD") == f"swarm {command}: bad scenario: {case.message}\n", case.id
        assert not out.exists(), f"{case.id}: nothing may be written for a bad scenario"
        assert _children() <= before, f"{case.id}: a process was started"


TOML_CASES = {
    "NaN start pose": '[[robots]]\nname = "r"\ncount = 3\nstart = [[nan, 0.0]]\n',
    "loss probability above 1": '[[robots]]\nname = "r"\ncount = 3\n[[faults]]\nat = 5\nkind = "loss"\n'
                                'params = { probability = 1.5 }\n',
    "fault at tick == ticks": '[[robots]]\nname = "r"\ncount = 3\n[[faults]]\nat = 50\nkind = "kill"\ntarget = "r0"\n',
    "name escaping runs/": 'name = "../../tmp/x"\n',
}


@pytest.mark.parametrize("case_id", sorted(TOML_CASES))
@pytest.mark.parametrize("command", ["up", "sim"])
def test_a_broken_toml_file_exits_2_with_one_line_and_no_traceback(case_id, command, tmp_path):
    text = TOML_CASES[case_id]
    head = "" if text.startswith("name") else 'name = "t"\n'
    f = tmp_path / "bad.toml"
    f.write_text(head + "ticks = 50\n" + text)
    proc = subprocess.run([PY, "-m", "deploy.cli", command, str(f), "--out", str(tmp_path / "run"), "--no-progress"],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr == f"swarm {command}: bad scenario: {BY_ID[case_id].message}\n"
    assert not (tmp_path / "run").exists()


def test_a_scenario_at_the_limits_runs_whole_on_the_wire():
    """What passes validation must run whole: at every wire-derived limit at once, each tick
    is scored and every message the run makes survives the codec."""
    from deploy.sim import simulate
    from world_service import make_world

    from swarm_bus import _schema as S

    rid = "r" * S.ID_LENGTH
    raw = {"name": "limits", "ticks": 6, "tick_seconds": 1.0,
           "world": {"arena_radius": S.MAX_ARENA_RADIUS, "sensing_range": S.MAX_SENSING_RANGE, "targets": 3,
                     "target_speed": S.MAX_SPEED, "odometry_noise": 1000.0},
           "bodies": {"cmommt": {"max_speed": S.MAX_SPEED, "max_turn_rate": S.MAX_TURN_RATE}},
           "alliance": {"theta": S.MAX_THRESHOLD},
           "robots": [{"name": "r", "ids": [rid, "b"], "start": [[S.MAX_ARENA_RADIUS, 0.0, math.pi], [0.0, 0.0]]}],
           "faults": [{"at": 2, "kind": "latency", "target": "", "params": {"latency": S.MAX_DELAY}, "duration": 2}]}
    sc = swarm_bus.parse_scenario(raw)
    run = simulate(sc, ticks=6)
    assert len(run.truths) == 6
    for msg in run.truths + [a for per_tick in run.activities for a in per_tick]:
        assert swarm_bus.decode(swarm_bus.encode(msg)) is not None
    world = make_world(sc)
    truth, sensors = world.reset(1)
    for _ in range(3):
        for s in sensors.values():
            swarm_bus.decode(swarm_bus.encode(s))
        commands = {r: swarm_bus.Command(robot=r, tick=truth.tick, speed=S.MAX_SPEED, turn_rate=S.MAX_TURN_RATE)
                    for r in sensors}
        truth, sensors = world.step(commands)
        swarm_bus.decode(swarm_bus.encode(truth))


def test_the_scenarios_limits_come_from_the_message_classes():
    """Derived, not copied: the bounds are what the codec enforces, one step past each fails."""
    from swarm_bus import _schema as S

    ok = swarm_bus.Sensors(robot="r" * S.ID_LENGTH, tick=0, time=S.MAX_TIME, pose=[0.0, 0.0, 0.0],
                           sensing_range=S.MAX_SENSING_RANGE)
    swarm_bus.decode(swarm_bus.encode(ok))
    for field, value in (("robot", "r" * (S.ID_LENGTH + 1)), ("sensing_range", S.MAX_SENSING_RANGE * 2),
                         ("time", S.MAX_TIME * 2)):
        bad = swarm_bus.Sensors(**{**{f: getattr(ok, f) for f in ("robot", "tick", "time", "pose", "sensing_range")},
                                   field: value})
        with pytest.raises(swarm_bus.InvalidMessage):
            swarm_bus.decode(swarm_bus.encode(bad))
    with pytest.raises(swarm_bus.InvalidMessage):
        swarm_bus.decode(swarm_bus.encode(swarm_bus.Command(robot="r", tick=0, speed=S.MAX_SPEED * 2)))


PREFLIGHT = {
    # valid table by table, but the world cannot place anybody
    "obstacles cover the arena": ({"world": {"arena_radius": 100.0, "obstacles": [{"x": 0, "y": 0, "radius": 200}]}},
                                  "scenario field 'world.obstacles': obstacles cover (nearly) the whole arena: "
                                  "cannot place robots and targets"),
    # the policy file exists, but it is not what the parameters ask for (found by loading it)
    "policy of the wrong shape": ({"robots": [{"name": "r", "count": 3, "controller": "vqql",
                                               "policy": "robot_agent/learning/policies/vqql-2attr-16.npz",
                                               "controller_params": {"attributes": 6}}]},
                                  "scenario field 'robots[0].controller_params': controller 'vqql': attributes: the "
                                  "policy 'robot_agent/learning/policies/vqql-2attr-16.npz' uses 2, the parameters "
                                  "ask for 6"),
}


@pytest.mark.parametrize("case_id", sorted(PREFLIGHT))
@pytest.mark.parametrize("command", ["up", "sim"])
def test_what_only_building_finds_is_still_found_before_anything_starts(case_id, command, tmp_path, capsys,
                                                                        monkeypatch):
    monkeypatch.chdir(REPO)
    change, message = PREFLIGHT[case_id]
    swarm_bus.parse_scenario({**BASE, **change})  # the library's pass accepts it...
    f = tmp_path / "bad.json"
    f.write_text(json.dumps({**BASE, **change}))
    before = _children()
    assert main([command, str(f), "--out", str(tmp_path / "run"), "--no-progress"]) == 2
    assert capsys.readouterr().err == f"swarm {command}: bad scenario: {message}\n"  # ...the launcher's does not
    assert not (tmp_path / "run").exists() and _children() <= before


PROCESSES = {
    "robot_agent": ["--id", "r0"],
    "world_service": ["--out", "OUT"],
    "monitor": ["--out", "OUT"],
}


@pytest.mark.parametrize("case_id", ["fault names an unknown robot", "NaN start pose"])
@pytest.mark.parametrize("program", sorted(PROCESSES))
def test_every_process_runs_the_same_pass_on_its_scenario_file(program, case_id, tmp_path):
    """A process started by hand on a broken file (the launcher never gets this far) refuses it
    with the launcher's message, before it opens a session."""
    f = tmp_path / "scenario.json"
    f.write_text(json.dumps(BY_ID[case_id].raw()))
    extra = [str(tmp_path / "out") if a == "OUT" else a for a in PROCESSES[program]]
    proc = subprocess.run([PY, "-m", program, "--scenario", str(f), "--swarm-id", "t", *extra],
                          capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    assert BY_ID[case_id].message in proc.stderr and "Traceback" not in proc.stderr
