"""bench/fig12_sensitivity.py: its refusals, its trainer against the repo's, and a tiny real run
(--quick) whose table, JSON and plot agree with the missions in its score cache."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def bench(monkeypatch):
    spec = importlib.util.spec_from_file_location("fig12_sensitivity", REPO / "bench" / "fig12_sensitivity.py")
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "fig12_sensitivity", mod)  # its dataclass looks its module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("args, said", [(["--seeds", "1"], "--seeds 1: 2 to 50"),
                                        (["--seeds", "10", "--per", "6"], "--per 6: 1 to 5 with --seeds 10"),
                                        (["--trials", "1000,30"], "multiples of 8"),
                                        (["--levels", "2048,256"], "the smaller first"),
                                        (["--levels", "big"], "comma-separated whole numbers")])
def test_bad_arguments_exit_2_with_one_line(bench, capsys, args, said, tmp_path):
    assert bench.main(args + ["--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and said in err
    assert not list(tmp_path.iterdir())


def test_shared_codebook_training_is_the_repos_trainer(bench, tmp_path):
    """design + learn (the codebook shared between units) writes the policy _train_vqql_snapshots writes."""
    from deploy._figures_learning import _train_vqql_snapshots
    from robot_agent.learning import load_policy

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    book = bench.design((str(tmp_path / "a"), 16, 2000, 1003))
    ours = bench.learn((str(tmp_path / "a"), 16, "smdp-10", (8, 16), 2000, 1003, book))
    theirs = _train_vqql_snapshots((str(tmp_path / "b"), 2, 16, (8, 16), {"samples": 2000}, 1003))
    for a, b in zip(ours, theirs):
        (ha, xa), (hb, xb) = load_policy(a, "vqql"), load_policy(b, "vqql")
        assert np.array_equal(xa["codebook"], xb["codebook"]) and np.array_equal(xa["q_values"], xb["q_values"])
    one_step = bench.learn((str(tmp_path / "a"), 16, "one-step", (16,), 2000, 1003, book))
    assert not np.array_equal(load_policy(one_step[0], "vqql")[1]["q_values"], xa["q_values"])


def test_quick_run_writes_md_json_png_on_tuning_seeds_only(bench, monkeypatch, tmp_path):
    cache = tmp_path / "scores.jsonl"
    monkeypatch.setenv("SWARM_SCORE_CACHE", str(cache))
    out = tmp_path / "out"
    assert bench.main(["--quick", "--workers", "1", "--out", str(out)]) == 0
    data = json.loads((out / "fig12_sensitivity.json").read_text())
    assert data["training_seeds"] == [1000, 1001] and data["mission_seeds"] == [[1050], [1051]]
    assert data["evaluation_seeds_used"] == []
    rows = data["rows"]
    assert [(r["unit"], r["trials"]) for r in rows] == [(u, L) for u in ("smdp-10", "smdp-1", "one-step")
                                                       for L in (16, 32)]
    assert [r["literal"] for r in rows] == [True] + [False] * 5
    missions = [json.loads(line) for line in cache.read_text().splitlines()]
    assert {json.loads(k)[1] for k, _ in missions} == {1050, 1051}  # every mission on a tuning seed
    scored = sorted(v for k, v in missions)
    ours = sorted(x for r in rows for n in ("16", "32") for x in r[n]["per_mission"])
    assert len(ours) == 6 * 2 * 2 and ours == pytest.approx(scored)
    for r in rows:
        assert r["verdict"] in ("holds", "does not hold", "undecided")
        gap = np.mean(r["32"]["per_mission"]) - np.mean(r["16"]["per_mission"])
        assert r["difference"]["mean"] == pytest.approx(gap)
        assert "disjoint intervals" in r["how"]
    md = (out / "fig12_sensitivity.md").read_text()
    assert "tuning seeds 1000-1001" in md and "No evaluation seed (1-100) is used" in md
    assert "bench/fig12_sensitivity.py --quick --workers 1" in md
    assert sum(line.startswith("- ") and "the rise with states" in line for line in md.splitlines()) == 5
    assert (out / "fig12_sensitivity.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_verdicts_pair_training_seeds_from_three_else_need_disjoint_intervals(bench):
    three = bench.Plan((256, 2048), (1000,), (1000, 1001, 1002), 2, 1000, 60000, 1)
    small = [0.50, 0.52, 0.40, 0.42, 0.60, 0.62]
    assert bench.verdict(three, small, [v + 0.01 for v in small])[0] == "holds"  # paired: every seed 0.01 up
    assert bench.verdict(three, small, [v - 0.01 for v in small])[0] == "does not hold"
    two = bench.Plan((256, 2048), (1000,), (1000, 1001), 3, 1000, 60000, 1)
    assert bench.verdict(two, small, [v + 0.01 for v in small])[0] == "undecided"  # the intervals overlap
    assert bench.verdict(two, small, [v + 0.5 for v in small])[0] == "holds"
    assert bench.verdict(two, small, [v - 0.5 for v in small])[0] == "does not hold"
    assert bench.compare("does not hold", "holds").startswith("reverses")
    assert bench.compare("undecided", "holds") == "becomes undecided here (holds in the literal setting)"
    assert bench.compare("undecided", "undecided") == "stays undecided, as in the literal setting"
