"""bench/fig3_paired.py: its seed range, its verdicts, and that it refuses committed seeds 1-30 the
code no longer reproduces (the runs themselves are Figure 3's, tested in test_deploy_figures.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.helpers import bench_module

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def bench():
    return bench_module("fig3_paired")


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


def _cached_check_sample(bench, tmp_path, committed_pair: dict, changed: tuple | None = None) -> None:
    """The sweep cache (in tmp_path) holding the pair's seeds 1-3 and 31-33 as committed, but for the run `changed`."""
    from deploy import _scenarios
    from deploy._sweep import parse_grid

    seeds = bench.FIRST_CHECK_SEEDS + bench.CHECK_SEEDS
    data = {"controllers": bench.F.FIG3_PAIR, "seeds": seeds, "ticks": 1000, "overrides": bench.world()}
    grid = parse_grid(data, base_scenario=_scenarios.resolve(bench.F.BASE_SCENARIO), name="fig3-paired")
    lines = [",".join(grid.columns)]
    for s in committed_pair["settings"]:
        for c in bench.F.FIG3_PAIR:
            for seed in seeds:
                x = s["per_seed"][c][seed - 1] + (0.01 if (s["target_motion"], s["targets"], c, seed) == changed else 0)
                row = dict.fromkeys(grid.columns, "1") | {"world.target_motion": s["target_motion"],
                                                          "world.targets": str(s["targets"]), "controller": c,
                                                          "seed": str(seed), "cmommt.observed_fraction": repr(x)}
                lines.append(",".join(row[k] for k in grid.columns))
    (tmp_path / f"fig3-paired-{bench.F.fingerprint(data)}.csv").write_text("\n".join(lines) + "\n")


@pytest.fixture
def committed_pair(bench, monkeypatch, tmp_path):
    monkeypatch.delenv("SWARM_FIGURES_CACHE", raising=False)
    monkeypatch.setattr(bench.F, "CACHE_DIR", tmp_path)
    monkeypatch.setattr(bench, "RESULTS", tmp_path / "out")
    return json.loads(bench.COMMITTED_PAIRED.read_text())


def test_committed_pair_seeds_are_joined_after_seeds_31_to_33_re_made_identical(bench, committed_pair, tmp_path):
    _cached_check_sample(bench, tmp_path, committed_pair)
    k = len(committed_pair["seeds"])
    assert bench.main(["--seeds", str(k), "--workers", "1"]) == 0  # nothing left to run: all seeds are taken
    out = json.loads((tmp_path / "out" / "fig3_paired.json").read_text())
    assert out["rechecked_paired"] == {"seeds": [31, 32, 33], "runs": 48, "identical": 48}
    assert [s["per_seed"] for s in out["settings"]] == [s["per_seed"] for s in committed_pair["settings"]]
    md = (tmp_path / "out" / "fig3_paired.md").read_text()
    assert f"seeds 31-{k} are those of the committed docs/figures/fig3_paired.json of seeds 1-{k}" in md
    assert "48 of 48 runs of seeds 1-30 re-made in this tree give the committed score exactly" in md
    assert "48 of 48 runs of its seeds 31-33" in md and "no seed run here" in md


@pytest.mark.parametrize("changed, says", [
    (("linear", 5, "local", 32), "1 of 48 re-made runs of seeds 31-33 differ from"),
    (("random", 20, "a-cmommt", 2), "1 of 48 re-made runs of seeds 1-3 differ from"),
])
def test_committed_seeds_the_code_no_longer_reproduces_stop_it_naming_the_run(bench, committed_pair, tmp_path,
                                                                             capsys, changed, says):
    _cached_check_sample(bench, tmp_path, committed_pair, changed=changed)
    assert bench.main(["--seeds", "100", "--workers", "1"]) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.startswith(f"fig3_paired: {says}")
    motion, n, c, seed = changed
    assert f"first {motion} n/m = {n / 10:g} {c} seed {seed}: " in err
    assert not (tmp_path / "out").exists()  # nothing written, so the old rows are not joined
