"""bench/fig3_sensitivity.py: its refusals, and a scaled-down real run (one radius, 30 ticks) whose
table, JSON and plot agree with the runs in its cache."""

from __future__ import annotations

import csv
import json

import pytest

from tests.helpers import bench_module


@pytest.fixture
def bench():
    return bench_module("fig3_sensitivity")


@pytest.mark.parametrize("args, said", [(["--seeds", "2"], "--seeds 2: must be 3 to 100"),
                                        (["--seeds", "101"], "--seeds 101: must be 3 to 100"),
                                        (["--radii", "big"], "comma-separated whole numbers"),
                                        (["--radii", "0"], "must be positive")])
def test_bad_arguments_exit_2_with_one_line(bench, capsys, args, said):
    assert bench.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err


def test_a_scaled_down_run_pairs_the_cached_runs_seed_by_seed(bench, monkeypatch, tmp_path):
    monkeypatch.setenv("SWARM_FIGURES_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "out"
    assert bench.main(["--seeds", "3", "--radii", "2500", "--targets", "10", "--ticks", "30", "--workers", "1",
                       "--out", str(out)]) == 0
    rows = list(csv.DictReader(next((tmp_path / "cache").glob("fig3-sensitivity-*.csv")).open()))
    assert {int(r["seed"]) for r in rows} == {1000, 1001, 1002} and len(rows) == 2 * 2 * 3
    data = json.loads((out / "fig3_sensitivity.json").read_text())
    got = {(r["target_motion"]): r for r in data["rows"]}
    for motion in ("random", "linear"):
        score = {(r["controller"], int(r["seed"])): float(r["cmommt.observed_fraction"]) for r in rows
                 if r["world.target_motion"] == motion}
        diff = sum(score[("a-cmommt", s)] - score[("local", s)] for s in (1000, 1001, 1002)) / 3
        assert got[motion]["paired"]["mean"] == pytest.approx(diff)
        assert got[motion]["targets_per_disc"] == pytest.approx(1.6)  # 10 x (1000 / 2500)^2
    assert (out / "fig3_sensitivity.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "tuning seeds 1000-1002" in (out / "fig3_sensitivity.md").read_text()


def test_evaluate_scores_the_chosen_radius_beside_the_literal_runs_on_the_same_seeds(bench, monkeypatch, tmp_path):
    monkeypatch.setenv("SWARM_FIGURES_CACHE", str(tmp_path / "cache"))
    literal = {"seeds": [1, 2, 3, 4], "settings": [
        {"target_motion": m, "targets": 10, "per_seed": {"a-cmommt": [0.6, 0.61, 0.59, 0.0], "local": [0.4, 0.4, 0.4, 0.0]}}
        for m in ("random", "linear")]}
    (tmp_path / "literal.json").write_text(json.dumps(literal))
    out = tmp_path / "out"
    assert bench.main(["--evaluate", "2500", "--eval-seeds", "3", "--targets", "10", "--ticks", "30", "--workers",
                       "1", "--literal", str(tmp_path / "literal.json"), "--out", str(out)]) == 0
    rows = list(csv.DictReader(next((tmp_path / "cache").glob("fig3-sensitivity-*.csv")).open()))
    assert {int(r["seed"]) for r in rows} == {1, 2, 3}  # evaluation seeds, not tuning ones
    data = json.loads((out / "fig3_sensitivity_eval.json").read_text())
    for r in data["rows"]:
        assert r["arena_radius"] == 2500 and r["literal"]["arena_radius"] == 5000
        assert r["literal"]["paired"]["mean"] == pytest.approx(0.2)  # seeds 1-3 of the literal file only
        assert r["literal"]["verdict"] == "holds"
    assert (out / "fig3_sensitivity_eval.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "fig3_sensitivity_eval.md").read_text()
    assert "evaluation seeds 1-3" in md and "cmommt-dense (radius 2500)" in md


def test_evaluate_refuses_seeds_the_literal_file_does_not_hold(bench, capsys, tmp_path):
    (tmp_path / "literal.json").write_text(json.dumps({"seeds": [1, 2], "settings": []}))
    assert bench.main(["--evaluate", "2500", "--eval-seeds", "3", "--literal", str(tmp_path / "literal.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot read the literal runs of seeds 1-3" in err
