"""bench/fig3_paired.py: its seed range, its verdicts, and that it refuses committed seeds 1-30 the
code no longer reproduces (the runs themselves are Figure 3's, tested in test_deploy_figures.py)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def bench():
    spec = importlib.util.spec_from_file_location("fig3_paired", REPO / "bench" / "fig3_paired.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("k", ["30", "101"])
def test_seeds_outside_31_to_100_exit_2_with_one_line(bench, capsys, k):
    assert bench.main(["--seeds", k]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--seeds {k}: must be 31 to 100" in err


def test_verdict_reads_the_paired_interval(bench):
    assert bench.verdict({"mean": 0.02, "ci95": [0.001, 0.04], "seeds": 100}) == "holds"
    assert bench.verdict({"mean": -0.02, "ci95": [-0.04, -0.001], "seeds": 100}).startswith("does not hold")
    # half-width 0.02 around 0.01 on 50 seeds: (0.02 / 0.01)^2 x 50 = 200 seeds would exclude 0
    assert "about 200 seeds" in bench.verdict({"mean": 0.01, "ci95": [-0.01, 0.03], "seeds": 50})


def test_committed_seeds_the_code_no_longer_reproduces_are_refused(bench, monkeypatch, tmp_path, capsys):
    committed = json.loads((REPO / "docs" / "figures" / "fig3.json").read_text())
    monkeypatch.delenv("SWARM_FIGURES_CACHE", raising=False)
    monkeypatch.setattr(bench.F, "CACHE_DIR", tmp_path)
    grid = {"controllers": bench.F.FIG3_CONTROLLERS, "seeds": [], "ticks": 1000, "overrides": bench.world()}
    cache = tmp_path / f"fig3-{bench.F.fingerprint(grid)}.csv"
    good = committed["per_seed"]["random"]["10"]["local"][0]
    cache.write_text("world.target_motion,world.targets,controller,seed,cmommt.observed_fraction\n"
                     f"random,10,local,1,{good}\nrandom,10,a-cmommt,1,0.123\n")
    assert bench.committed_rechecked(committed) == (2, 1)
    assert bench.main(["--seeds", "31"]) == 2
    assert "1 of 2 re-made runs differ" in capsys.readouterr().err


def test_verdict_calls_a_difference_no_feasible_number_of_seeds_decides_a_tie(bench):
    # linear n/m = 1 on seeds 1-87: mean -0.0004, half-width 0.0105: about 58000 seeds "would decide" it
    tie = bench.verdict({"mean": -0.0004, "ci95": [-0.011, 0.010], "seeds": 87})
    assert tie == ("undecided: a tie (A-CMOMMT - Local -0.000 [-0.011, +0.010]; "
                   "no feasible number of seeds decides it)")
    assert bench.verdict({"mean": 0.0, "ci95": [-0.01, 0.01], "seeds": 87}).startswith("undecided: a tie (")
    # (0.032 / 0.01)^2 = 10.24 x the seeds run: a tie; (0.03 / 0.01)^2 = 9 x: 450 seeds would decide
    assert bench.verdict({"mean": 0.01, "ci95": [-0.022, 0.042], "seeds": 50}).startswith("undecided: a tie (")
    assert bench.verdict({"mean": 0.01, "ci95": [-0.02, 0.04], "seeds": 50}) == \
        "undecided (about 450 seeds would decide it if the mean held)"
