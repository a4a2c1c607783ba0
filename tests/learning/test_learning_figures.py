"""The learning figures keep the FIGURES_INTERFACE contract (two files, a paper column, the
command and the seeds) and the score cache reuses identical missions; missions are faked here
(the real ones are the committed docs/figures/)."""

import inspect
import json

import numpy as np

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
