"""The learning figures keep the FIGURES_INTERFACE contract (two files, a paper column, the
command and the seeds) and the score cache reuses identical missions; missions are faked here
(the real ones are the committed docs/figures/)."""

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import deploy._figures_learning as F


def test_figure_functions_have_the_interface_signature():
    for n in (5, 8, 10, 12):
        sig = inspect.signature(getattr(F, f"make_fig{n}"))
        assert list(sig.parameters) == ["out", "quick", "workers", "progress"]
        assert all(sig.parameters[p].kind is inspect.Parameter.KEYWORD_ONLY for p in ("quick", "workers", "progress"))


def test_fig5_quick_writes_two_files_with_paper_column_seeds_and_command(tmp_path, monkeypatch):
    calls = []

    def fake(jobs, workers=1, progress=None, label=""):
        calls.append(jobs)
        return list(np.linspace(0.2, 0.8, len(jobs)))

    monkeypatch.setattr(F, "run_jobs", fake)
    lines = []
    F.make_fig5(tmp_path, quick=True, progress=lines.append)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig5.md", "fig5.png"]
    md = (tmp_path / "fig5.md").read_text()
    assert md.splitlines()[0].endswith("(quick)") and "| paper |" in md
    assert "`swarm figures 5 --quick`" in md and "tuning seed 1000+i" in md and "evaluation seed" in md
    jobs = calls[0]
    lazy = [j for j in jobs if j.controller == "lazyq"]
    assert lazy and all(1 <= j.seed <= 30 for j in jobs)  # scored on evaluation seeds only
    assert {j.controller for j in jobs} == {"lazyq", "random", "local-blind", "a-cmommt"}
    assert lines


def test_score_cache_reuses_identical_missions(tmp_path, monkeypatch):
    monkeypatch.setenv("SWARM_SCORE_CACHE", str(tmp_path / "c.jsonl"))
    ran = []
    monkeypatch.setattr(F, "score", lambda job: ran.append(job) or 0.5 + job.seed / 100)
    a = F.Job.of("random", 1, ticks=5)
    b = F.Job.of("random", 2, ticks=5)
    assert F.run_jobs([a, b]) == [0.51, 0.52]
    assert F.run_jobs([b, a, F.Job.of("random", 3, ticks=5)]) == [0.52, 0.51, 0.53]
    assert [j.seed for j in ran] == [1, 2, 3]
    (tmp_path / "c.jsonl").open("a").write('["cut short')  # a line torn by a kill is measured again
    assert F.run_jobs([a]) == [0.51]
    assert all(json.loads(line) for line in (tmp_path / "c.jsonl").read_text().splitlines()[:3])


def _fake_runs(monkeypatch):
    """Record every figure's jobs without running them: training is skipped, scores are fixed."""
    calls = []

    def fake_jobs(jobs, workers=1, progress=None, label=""):
        calls.extend(jobs)
        return list(np.linspace(0.2, 0.8, len(jobs)))

    def fake_map(fn, args, workers):
        if fn is F._train_vqql_snapshots:
            return [[f"{a[0]}/fake-{a[2]}-{n}.npz" for n in a[3]] for a in args]
        return [None for _ in args]

    monkeypatch.setattr(F, "run_jobs", fake_jobs)
    monkeypatch.setattr(F, "_map", fake_map)
    monkeypatch.setattr(F, "_unvisited", lambda path: 0)
    return calls


def test_full_figures_score_every_evaluation_seed_and_fig5_has_ten_experiments(tmp_path, monkeypatch):
    calls = _fake_runs(monkeypatch)
    F.make_fig5(tmp_path, quick=False)
    lazy = [j for j in calls if j.controller == "lazyq"]
    for size in F.FIG5_SIZES:
        mine = [j for j in lazy if f"m{size}-" in j.policy]
        experiments = {j.policy.rsplit("-", 1)[1] for j in mine}
        assert len(experiments) == 10  # memories of tuning seeds 1000-1009
        assert sorted(j.seed for j in mine) == list(F.EVAL_SEEDS)  # ten experiments x 3 seeds = 1-30
    for c in ("random", "local-blind", "a-cmommt"):
        assert sorted(j.seed for j in calls if j.controller == c) == list(F.EVAL_SEEDS)
    md = (tmp_path / "fig5.md").read_text()
    assert "10 experiments per point" in md and "evaluation seeds 1-30" in md and "| 10 x 3 |" in md
    for make, name in ((F.make_fig10, "fig10"),):  # fig12: five training runs share seeds 1-30 (below)
        calls.clear()
        make(tmp_path, quick=False)
        by_policy = {}
        for j in calls:
            by_policy.setdefault(j.policy, []).append(j.seed)
        assert by_policy and all(sorted(s) == list(F.EVAL_SEEDS) for s in by_policy.values()), name
        md = (tmp_path / f"{name}.md").read_text()
        assert "evaluation seeds 1-30" in md and "load" not in md


def test_paired_difference_is_seed_by_seed_and_refuses_other_seeds():
    import pytest

    from deploy._stats import interval, paired_difference

    d = paired_difference([0.5, 0.7, 0.6], [0.4, 0.5, 0.6])
    assert d["mean"] == pytest.approx(0.1) and d["wins"] == 2 and d["seeds"] == 3
    assert d["ci95"] == pytest.approx(list(interval([0.1, 0.2, 0.0])[1:]))
    with pytest.raises(ValueError, match="seeds must be the same"):
        paired_difference([0.5], [0.4, 0.5])


FIGURE_POOL = """
import ctypes, json, os, sys
sys.path.insert(0, {repo!r})
import numpy  # as `swarm figures` has: imported before any worker starts


def blas_threads(_):
    libs = sorted({{line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower()}})
    return ctypes.CDLL(libs[0]).scipy_openblas_get_num_threads64_()


if __name__ == "__main__":
    from deploy._figures_learning import _map
    print(json.dumps([blas_threads(0), _map(blas_threads, list(range(4)), 2)]))
"""


@pytest.mark.integration
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: BLAS runs one thread whatever the pool does")
def test_figure_workers_run_one_blas_thread_though_numpy_was_imported_first(tmp_path):
    """OPENBLAS_NUM_THREADS set in a forked worker after numpy is imported does nothing: each
    training worker ran as many BLAS threads as cores (2 here), all fighting over the same cores."""
    script = tmp_path / "figure_pool.py"
    script.write_text(FIGURE_POOL.format(repo=str(Path(__file__).resolve().parents[2])))
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    parent, workers = json.loads(done.stdout.splitlines()[-1])
    assert parent > 1 and workers == [1, 1, 1, 1], (parent, workers)


def test_fig12_trains_five_seeds_per_size_and_its_interval_is_over_their_means(tmp_path, monkeypatch):
    calls = _fake_runs(monkeypatch)
    monkeypatch.setattr(F, "_is_default_exp2", lambda path: False)  # every size trained here, none shipped
    F.make_fig12(tmp_path, quick=False)
    exp1 = [j for j in calls if j.policy.endswith("vqql-2attr-16.npz")]
    assert sorted(j.seed for j in exp1) == list(F.EVAL_SEEDS)
    jobs = [j for j in calls if j not in exp1]
    assert F.FIG12_LENGTHS == (1000, 3000, 10000)
    for n in F.FIG12_LEVELS:
        for L in F.FIG12_LENGTHS:  # each trial count a snapshot of the same five runs, on the same seeds
            mine = [j for j in jobs if j.policy.endswith(f"-{n}-{L}.npz")]
            runs = {j.policy for j in mine}
            assert len(runs) == 5  # tuning seeds 1000-1004
            assert sorted(j.seed for j in mine) == list(F.EVAL_SEEDS)  # 6 evaluation seeds each, 1-30 together
            assert all(len({j.seed for j in mine if j.policy == p}) == 6 for p in runs)
    md = (tmp_path / "fig12.md").read_text()
    assert (tmp_path / "fig12.png").stat().st_size > 0  # the plot beside the table
    assert "tuning seeds 1000-1004" in md and "over the 5 training-seed means" in md
    # scores rise by job order: the 64-state row's five means are its five blocks of six
    scores = list(np.linspace(0.2, 0.8, len(calls)))
    means = [float(np.mean(scores[6 * i:6 * i + 6])) for i in range(5)]
    row = next(x for x in md.splitlines() if x.startswith("| 64 |"))
    assert row.startswith(f"| 64 | {F.fmt(means)} | " + ", ".join(f"{v:.3f}" for v in means))


def test_fig12_is_redrawn_from_its_json_and_each_trial_count_gets_a_paired_claim(tmp_path, monkeypatch):
    from deploy import _claims

    _fake_runs(monkeypatch)
    monkeypatch.setattr(F, "_is_default_exp2", lambda path: False)
    F.make_fig12(tmp_path, quick=False)
    made = (tmp_path / "fig12.md").read_text()
    data = json.loads((tmp_path / "fig12.json").read_text())
    (tmp_path / "fig12.md").unlink()
    F._write_fig12(tmp_path, False, **F.fig12_inputs(data))  # no training: what the writer read, kept
    assert (tmp_path / "fig12.md").read_text() == made
    # 2048 states' runs were scored after 64's, so the fake scores rise: each count's paired row holds
    rows = [r for r in _claims.fig12(tmp_path) if "rises with the number of states" in r.claim]
    assert [r.claim.rsplit("after ", 1)[1] for r in rows] == ["1000 trials", "3000 trials", "10000 trials"]
    assert all(r.verdict == "holds" and "2048 - 64 paired over the training runs: +" in r.interval for r in rows)
    data["cell_means"]["2048/3000"] = [v - 0.5 for v in data["cell_means"]["2048/3000"]]
    F._write_fig12(tmp_path, False, **F.fig12_inputs(data))
    assert [r.verdict for r in _claims.fig12(tmp_path) if "rises" in r.claim] == ["holds", "does not hold", "holds"]
