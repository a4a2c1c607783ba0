"""learned-forces: the policy search over A-CMOMMT's force-field family and its controller."""

import json

import numpy as np
import pytest

from deploy._figures_learning import Job, score
from robot_agent.controllers import make_controller
from robot_agent.learning import POLICY_DIR, PolicyError, load_policy, save_policy
from robot_agent.learning import force_family as fam
from deploy._policy_search import CURVE_COLUMNS, SearchConfig, search, train_forces
from deploy._train import run as train_cli

TINY = SearchConfig(generations=2, population=3, elite=1, seeds_per_generation=1, validation_seeds=(1099, 1099),
                    ticks=30, workers=1)
SHIPPED = POLICY_DIR / "forces-cem.npz"


def policy_with(path, controller_params, curve=None, **extra):
    params = {"controller_params": controller_params, "curve_columns": list(CURVE_COLUMNS), **extra}
    return save_policy(path, "forces", params, seed=1000,
                       curve=np.zeros((1, len(CURVE_COLUMNS))) if curve is None else curve)


def literal_params():
    return fam.controller_params(fam.LITERAL_VALUES, fam.LITERAL_RULE, 1000.0)


def test_the_family_holds_the_literal_a_cmommt():
    from robot_agent.controllers import FORCE_PARAMS, ForceController

    p = literal_params()
    c = ForceController("x", p, cooperative=True)
    assert c.ranges(1000.0) == pytest.approx(ForceController("y", {}, cooperative=True).ranges(1000.0))
    for name in ("weight_rule", "shared_weight", "covered_search", "search_gain", "search_turn_probability",
                 "robot_size"):
        assert p[name] == pytest.approx(FORCE_PARAMS[name].default), name
    assert np.allclose(fam.from_unit(fam.LITERAL_UNIT), fam.LITERAL_VALUES)


def test_literal_values_reproduce_a_cmommt_and_the_learned_ones_do_not(tmp_path):
    """The ablation: learned-forces with the literal values is a-cmommt, run for run, so the
    shipped policy's difference comes from its learned values alone."""
    f = policy_with(tmp_path / "literal.npz", literal_params())
    base = score(Job.of("a-cmommt", 3, ticks=150))
    assert score(Job.of("learned-forces", 3, policy=f, ticks=150)) == base
    learned = score(Job.of("learned-forces", 3, policy=SHIPPED, ticks=150))
    params, _ = load_policy(SHIPPED, "forces")
    assert learned == score(Job.of("a-cmommt", 3, params["controller_params"], ticks=150))
    assert learned != base


def test_shipped_policy_header_says_how_it_was_trained():
    params, arrays = load_policy(SHIPPED, "forces")
    assert params["method"] == "cross-entropy" and params["family"] == list(fam.NAMES)
    seeds = [s for gen in params["fitness_seeds_used"] for s in gen] + params["validation_seeds"]
    assert all(1000 <= s <= 1099 for s in seeds)
    assert arrays["curve"].shape == (params["config"]["generations"], len(CURVE_COLUMNS))


def test_training_round_trip_and_determinism(tmp_path):
    a = train_forces(tmp_path / "a.npz", TINY, seed=1001)
    b = train_forces(tmp_path / "b.npz", TINY, seed=1001)
    c = train_forces(tmp_path / "c.npz", TINY, seed=1002)
    assert a["family_values"] == b["family_values"] and a["fitness_seeds_used"] == b["fitness_seeds_used"]
    assert a["family_values"] != c["family_values"]
    params, arrays = load_policy(tmp_path / "a.npz", "forces")
    assert params["controller_params"] == a["controller_params"]
    assert arrays["curve"].shape == (2, len(CURVE_COLUMNS))
    ctrl = make_controller("learned-forces", {"arena_radius": 5000.0}, str(tmp_path / "a.npz"))
    for k, v in a["controller_params"].items():
        assert ctrl.params[k] == v
    assert ctrl.params["arena_radius"] == 5000.0


def test_training_refuses_evaluation_seeds(tmp_path, capsys):
    for bad in (dict(fitness_seeds=(1, 30)), dict(validation_seeds=(25, 1099)), dict(fitness_seeds=(1000, 1200)),
                dict(fitness_seeds=(1000, 1090))):  # the last overlaps the validation seeds
        with pytest.raises(ValueError, match="seeds"):
            SearchConfig(**bad).check()
    with pytest.raises(ValueError, match="evaluation seed"):
        search(TINY, seed=7)
    out = tmp_path / "x.npz"
    assert train_cli(["forces", "--out", str(out), "--fitness-seeds", "1-30", "--no-progress"]) == 2
    assert "only tuning seeds" in capsys.readouterr().err and not out.exists()


def test_corrupt_or_mismatched_policy_files_are_refused_by_name(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 cut short")
    with pytest.raises(PolicyError, match="not a readable policy"):
        load_policy(tmp_path / "junk.npz", "forces")
    vq = save_policy(tmp_path / "v.npz", "vqql", {"attributes": 2}, codebook=np.eye(2), q_values=np.ones((2, 8)))
    with pytest.raises(PolicyError, match="holds a 'vqql' policy, expected 'forces'"):
        load_policy(vq, "forces")
    with pytest.raises(ValueError, match="expected 'forces'"):
        make_controller("learned-forces", {}, str(vq))
    cases = {
        "unknown parameter 'speed'": dict(controller_params={**literal_params(), "speed": 3.0}),
        "do1 < do2 < do3": dict(controller_params={**literal_params(), "do1": 900.0}),
        "arena_radius": dict(controller_params={**literal_params(), "arena_radius": 10.0}),
        "no controller_params": dict(controller_params={}),
        "training curve": dict(controller_params=literal_params(), curve=np.zeros((3, 2))),
    }
    for why, kw in cases.items():
        f = policy_with(tmp_path / "bad.npz", **kw)
        with pytest.raises(PolicyError, match=why):
            load_policy(f, "forces")
    f = save_policy(tmp_path / "nocurve.npz", "forces", {"controller_params": literal_params()})
    with pytest.raises(PolicyError, match="lacks the array"):
        load_policy(f, "forces")


def test_show_prints_the_header(tmp_path, capsys):
    f = policy_with(tmp_path / "p.npz", literal_params())
    assert train_cli(["show", str(f), "--method", "forces"]) == 0
    assert json.loads(capsys.readouterr().out)["kind"] == "forces"
