"""`swarm figures`: the registry, --list, unknown and unavailable figures, and a quick Figure 3."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deploy import _figures
from deploy.cli import main as swarm

REPO = Path(__file__).resolve().parents[2]
FIGURES = [3, 5, 8, 10, 12, 14, 21, 23]


def test_the_registry_is_the_shared_interface():
    assert sorted(_figures.REGISTRY) == FIGURES
    assert _figures.REGISTRY[3] == "deploy._figures:make_fig3"
    assert _figures.REGISTRY[14] == "deploy._figures_approaches:make_fig14"
    assert all(_figures.REGISTRY[n].startswith("deploy._figures_learning:") for n in (5, 8, 10, 12))
    assert all(_figures.REGISTRY[n].startswith("deploy._figures_boxpush:") for n in (21, 23))


def test_list_names_every_figure_and_whether_it_is_available():
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "figures", "--list"], cwd=REPO, capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    lines = {int(line.split()[0]): line for line in p.stdout.splitlines() if line[:3].strip().isdigit()}
    assert sorted(lines) == FIGURES
    assert lines[3].rstrip().endswith("available") and "not available" not in lines[3]
    assert "not available" not in lines[14]


def test_an_unknown_figure_exits_2_naming_the_allowed_ones(capsys):
    assert swarm(["figures", "4"]) == 2
    err = capsys.readouterr().err
    assert "'4'" in err and "allowed: 3, 5, 8, 10, 12, 14, 21, 23" in err


def test_a_missing_module_makes_its_figure_not_available(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(_figures.REGISTRY, 5, "deploy._no_such_figures_module:make_fig5")
    assert _figures.availability()[5] and "not available" in _figures.availability()[5]
    assert swarm(["figures", "--list"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.strip().startswith("5 "))
    assert "not available" in line and "deploy._no_such_figures_module" in line
    assert swarm(["figures", "5", "--out", str(tmp_path)]) == 2  # asked for: a clear error, nothing written
    assert "figure 5 is not available" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setitem(_figures.REGISTRY, 5, "deploy._figures:no_such_function")
    assert "no function no_such_function" in _figures.availability()[5]


def test_an_approach_that_does_not_exist_is_a_not_available_row(monkeypatch, tmp_path):
    monkeypatch.setenv("SWARM_FIGURES_CACHE", str(tmp_path / "cache"))
    from deploy import _figures_approaches as fig14

    monkeypatch.setattr(fig14, "FIG14_APPROACHES", [
        fig14.Approach("random", "random", note="the seed: lowest"),
        fig14.Approach("lazyq", "lazyq"),
        fig14.Approach("no-such", "no-such-controller", paper="12 %"),
    ])
    out = tmp_path / "out"
    out.mkdir()
    fig14.make_fig14(out, quick=True, workers=1)
    tmp_path = out
    md = (tmp_path / "fig14.md").read_text()
    assert (tmp_path / "fig14.png").stat().st_size > 0
    row = next(x for x in md.splitlines() if x.startswith("| no-such "))
    assert "not available" in row and "12 %" in row
    assert next(x for x in md.splitlines() if x.startswith("| random "))[len("| random | `random` | "):][0].isdigit()
    assert "| approach | controller | ours | paper |" in md
    per_seed = json.loads((tmp_path / "fig14.json").read_text())
    assert per_seed["seeds"] == [1, 2, 3] and sorted(per_seed["per_seed"]) == ["lazyq", "random"]
    assert len(per_seed["per_seed"]["random"]) == 3
    paired = next(x for x in md.splitlines() if x.startswith("| lazyq - random | "))  # the pair both approaches ran
    assert paired.endswith(" of 3 |")


@pytest.mark.slow
def test_figure_3_quick_writes_its_plot_and_a_table_with_a_paper_column(tmp_path):
    import os

    env = dict(os.environ, SWARM_FIGURES_CACHE=str(tmp_path / "cache"))  # every run made here, none reused
    out = tmp_path / "out"
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "figures", "3", "--quick", "--out", str(out),
                        "--workers", "2"], cwd=REPO, capture_output=True, text=True, timeout=300, env=env)
    tmp_path = out
    assert p.returncode == 0, p.stderr
    assert sorted(x.name for x in tmp_path.iterdir()) == ["claims.md", "fig3.json", "fig3.md", "fig3.png"]
    assert (tmp_path / "fig3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (tmp_path / "fig3.md").read_text()
    assert "quick" in md.splitlines()[2]
    header = next(x for x in md.splitlines() if x.startswith("| target motion"))
    assert [c.strip() for c in header.strip("|").split("|")][-1] == "paper"
    main, paired = md.split("A-CMOMMT minus Local, paired")
    rows = [x for x in main.splitlines() if x.startswith("| random |") or x.startswith("| linear |")]
    assert len(rows) == 2 * len(_figures.FIG3_TARGETS_QUICK)
    assert len([x for x in paired.splitlines() if x.startswith(("| random |", "| linear |"))]) == len(rows)
    per_seed = json.loads((tmp_path / "fig3.json").read_text())
    assert per_seed["seeds"] == [1, 2, 3] and len(per_seed["per_seed"]["random"]["10"]["a-cmommt"]) == 3
    assert "`swarm figures 3 --quick`" in md and "evaluation seeds 1-3" in md
    cached = list((tmp_path.parent / "cache").glob("fig3-quick-*.csv"))
    assert len(cached) == 1 and len(cached[0].read_text().splitlines()) == 1 + 4 * 2 * 3 * 3


def test_seeds_out_of_range_exits_2(capsys):
    assert swarm(["figures", "3", "--seeds", "0"]) == 2
    assert "--seeds 0" in capsys.readouterr().err
    assert swarm(["figures", "3", "--seeds", "101"]) == 2
    err = capsys.readouterr().err
    assert "--seeds 101: must be 1 to 100" in err and "Traceback" not in err


def test_seeds_up_to_100_reach_the_figure_as_evaluation_seeds_1_to_k(monkeypatch, tmp_path):
    got = []

    def fake_figure(out_dir, quick, workers, progress, seeds=None):  # what reaches the figure is under test
        got.append(seeds)

    monkeypatch.setattr(_figures, "resolve_target", lambda n: fake_figure)
    assert swarm(["figures", "3", "--seeds", "100", "--out", str(tmp_path)]) == 0
    assert got == [list(range(1, 101))]
    assert _figures.EVALUATION_SEEDS == list(range(1, 31))  # the default stays 1-30
    assert "evaluation seeds 1-100" in _figures._seeds_line(list(range(1, 101)))
    assert "of the 100 evaluation seeds" not in "".join(_figures._header(3, False, list(range(1, 101))))


def test_quick_without_out_writes_to_a_scratch_folder_not_over_the_committed_figures(monkeypatch, tmp_path, capsys):
    wrote = []

    def fake_figure(out_dir, quick, workers, progress):  # the folder choice, not the figure, is under test
        wrote.append((Path(out_dir), quick))
        (Path(out_dir) / "fig3.png").write_bytes(b"png")
        (Path(out_dir) / "fig3.md").write_text("quick")

    monkeypatch.setattr(_figures, "resolve_target", lambda n: fake_figure)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "docs" / "figures").mkdir(parents=True)
    assert swarm(["figures", "3", "--quick"]) == 0
    assert wrote == [(Path("runs/figures-quick"), True)]
    assert (tmp_path / "runs" / "figures-quick" / "fig3.png").exists()
    assert list((tmp_path / "docs" / "figures").iterdir()) == []
    assert "writing to runs/figures-quick" in capsys.readouterr().err
    # --out still wins, and without --quick the default stays docs/figures
    assert swarm(["figures", "3", "--quick", "--out", str(tmp_path / "mine")]) == 0
    assert swarm(["figures", "3"]) == 0
    assert wrote[1:] == [(tmp_path / "mine", True), (Path("docs/figures"), False)]


def test_figure_3_beyond_30_seeds_runs_only_the_pair_on_the_further_seeds(monkeypatch, tmp_path):
    # scaled down: "the first 30" is the first 3 here, one setting, 200 ticks
    monkeypatch.setenv("SWARM_FIGURES_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(_figures, "EVALUATION_SEEDS", [1, 2, 3])
    monkeypatch.setattr(_figures, "FIG3_TARGETS_QUICK", [10])
    monkeypatch.setattr(_figures, "FIG3_MOTIONS", ["random"])
    out = tmp_path / "out"
    out.mkdir()
    _figures.make_fig3(out, quick=True, workers=1, seeds=[1, 2, 3, 4])
    main = next((tmp_path / "cache").glob("fig3-quick-*.csv")).read_text().splitlines()
    extra = next((tmp_path / "cache").glob("fig3-paired-*.csv")).read_text().splitlines()
    assert len(main) == 1 + 4 * 3 and len(extra) == 1 + 2  # Random and Fixed never run on seed 4
    data = json.loads((out / "fig3.json").read_text())
    assert data["seeds"] == [1, 2, 3] and data["paired"]["seeds"] == [1, 2, 3, 4]
    a, b = (data["paired"]["per_seed"]["random"]["10"][c] for c in ("a-cmommt", "local"))
    assert a[:3] == data["per_seed"]["random"]["10"]["a-cmommt"] and len(a) == len(b) == 4
    md = (out / "fig3.md").read_text()
    row = next(x for x in md.split("A-CMOMMT minus Local, paired")[1].splitlines() if x.startswith("| random |"))
    diff = sum(x - y for x, y in zip(a, b)) / 4
    assert f"{diff:+.3f} [" in row and row.endswith(f"| {sum(x > y for x, y in zip(a, b))} of 4 |")
    assert "evaluation seeds 1-4" in next(x for x in md.splitlines() if x.startswith("Seeds:"))
