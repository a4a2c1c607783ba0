"""docs/figures/claims.md is what `swarm figures` makes from the committed figure files, and
its verdicts follow the figures' numbers (deploy/_claims.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

from deploy import _claims, _figures
from deploy.cli import main as swarm

FIGS = Path(__file__).resolve().parents[2] / "docs" / "figures"


def test_the_committed_claims_page_is_what_the_generator_makes_from_the_committed_figures():
    made = _claims.claims_markdown(FIGS)
    committed = (FIGS / "claims.md").read_text(encoding="utf-8")
    assert committed == made, "docs/figures/claims.md is stale: `swarm figures` remakes it (deploy/_claims.py)"


def test_every_claim_the_issue_names_has_a_row():
    text = (FIGS / "claims.md").read_text(encoding="utf-8")
    for words in ("A-CMOMMT performs best for n/m > 1/2", "above Random and Fixed", "lazy Q above Random",
                  "lazy Q above the robot-unaware Local", "rises with the memory size", "GLA distortion",
                  "reaches about 59 %", "learn more slowly", "rises with the number of states",
                  "order A-CMOMMT > VQQL", "takes over GREEN's end", "set by delta_slow", "pushes less often",
                  "no takeover of GENGHIS's end", "stays aligned", "GENGHIS goes home"):
        assert words in text, words


def test_swarm_figures_writes_the_claims_page_beside_the_figures_it_made(monkeypatch, tmp_path):
    def copy_fig3(out, **_kw):
        shutil.copy(FIGS / "fig3.md", out / "fig3.md")

    monkeypatch.setattr(_figures, "resolve_target", lambda n: copy_fig3)
    assert swarm(["figures", "3", "--out", str(tmp_path), "--workers", "1"]) == 0
    page = (tmp_path / "claims.md").read_text(encoding="utf-8")
    assert page == _claims.claims_markdown(tmp_path)
    assert "| 3 | both force-vector approaches" in page and "| holds |" in page
    # the figures not in the folder: undecided, saying which file is missing
    assert "undecided: fig14.md is not in the folder" in page


def _fig3_with(tmp_path: Path, a_cmommt: str, local: str) -> Path:
    text = (FIGS / "fig3.md").read_text(encoding="utf-8").split("A-CMOMMT minus Local, paired")[0]  # no paired table
    row = next(x for x in text.splitlines() if x.startswith("| random | 1 |"))
    cells = row.split(" | ")
    cells[2], cells[3] = a_cmommt, local
    (tmp_path / "fig3.md").write_text(text.replace(row, " | ".join(cells)), encoding="utf-8")
    return tmp_path


def test_an_order_verdict_follows_the_intervals(tmp_path):
    def verdict(a, b):
        rows = _claims.fig3(_fig3_with(tmp_path, a, b))
        return next(r for r in rows if "random targets, n/m = 1)" in r.claim).verdict

    assert verdict("0.900 [0.880, 0.920]", "0.700 [0.680, 0.720]") == "holds"
    assert verdict("0.700 [0.680, 0.720]", "0.900 [0.880, 0.920]") == "does not hold"
    assert verdict("0.760 [0.730, 0.790]", "0.750 [0.720, 0.780]") == "undecided"


def test_a_value_verdict_is_whether_the_seeds_value_is_inside_our_interval():
    assert _claims.value(0.59, _claims.Est(0.58, 0.54, 0.63))[0] == "holds"
    verdict, text = _claims.value(0.71, _claims.Est(0.768, 0.732, 0.804))
    assert verdict == "does not hold" and "above the seed's 0.71" in text


def test_figure_3s_paired_difference_decides_the_pair_its_intervals_leave_open(tmp_path):
    folder = _fig3_with(tmp_path, "0.760 [0.730, 0.790]", "0.750 [0.720, 0.780]")  # intervals overlap
    text = (folder / "fig3.md").read_text(encoding="utf-8")
    paired = ("\n| target motion | n/m | A-CMOMMT - Local | A-CMOMMT ahead |\n|---|---|---|---|\n"
              "| random | 1 | {} | 25 of 30 |\n")

    def verdict(cell):
        (folder / "fig3.md").write_text(text + paired.format(cell), encoding="utf-8")
        row = next(r for r in _claims.fig3(folder) if "random targets, n/m = 1)" in r.claim)
        return row.verdict, row.interval

    assert verdict("+0.010 [+0.004, +0.016]") == ("holds", "A-CMOMMT - Local paired: +0.010 [+0.004, +0.016], "
                                                           "A-CMOMMT ahead on 25 of 30 seeds (fig3.md)")
    assert verdict("-0.010 [-0.016, -0.004]")[0] == "does not hold"
    assert verdict("+0.010 [-0.004, +0.016]")[0] == "undecided"


def test_figure_3s_paired_verdict_comes_from_fig3_paired_md_where_it_has_more_seeds(tmp_path):
    folder = _fig3_with(tmp_path, "0.760 [0.730, 0.790]", "0.750 [0.720, 0.780]")
    table = ("\n| target motion | n/m | A-CMOMMT - Local | A-CMOMMT ahead |\n|---|---|---|---|\n"
             "| random | 1 | {} | {} |\n")
    with (folder / "fig3.md").open("a", encoding="utf-8") as f:
        f.write(table.format("+0.010 [-0.004, +0.016]", "20 of 30"))

    def row(cell, ahead):
        (folder / "fig3_paired.md").write_text("Command: `bench`.\n\nSeeds: evaluation seeds 1-60.\n"
                                               + table.format(cell, ahead), encoding="utf-8")
        return next(r for r in _claims.fig3(folder) if "random targets, n/m = 1)" in r.claim)

    more = row("+0.010 [+0.004, +0.016]", "40 of 60")
    assert more.verdict == "holds" and more.interval.endswith("40 of 60 seeds (fig3_paired.md)")
    assert row("+0.010 [+0.004, +0.016]", "10 of 20").verdict == "undecided"  # fewer seeds: fig3.md's
    row("+0.010 [+0.004, +0.016]", "40 of 60")
    page = _claims.claims_markdown(folder)
    assert "- Figure 3's paired difference on more seeds ([fig3_paired.md](fig3_paired.md))" in page
    # the row's seeds column names the pair's seeds beside the four controllers'
    (line,) = [x for x in page.splitlines() if "random targets, n/m = 1)" in x]
    assert "| evaluation 1-30 (the four); evaluation 1-60 (the pair) |" in line, line


def test_figure_3s_paired_tie_is_not_called_decidable_by_more_seeds(tmp_path):
    folder = _fig3_with(tmp_path, "0.760 [0.730, 0.790]", "0.750 [0.720, 0.780]")
    table = ("\n| target motion | n/m | A-CMOMMT - Local | A-CMOMMT ahead | verdict |\n|---|---|---|---|---|\n"
             "| random | 1 | -0.000 [-0.011, +0.010] | 43 of 87 | {} |\n")

    def why(verdict):
        (folder / "fig3_paired.md").write_text("Command: `bench`.\n\nSeeds: evaluation seeds 1-87.\n"
                                               + table.format(verdict), encoding="utf-8")
        row = next(r for r in _claims.fig3(folder) if "random targets, n/m = 1)" in r.claim)
        assert row.verdict == "undecided"
        return row.why

    tie = why("undecided: a tie (A-CMOMMT - Local -0.000 [-0.011, +0.010]; no feasible number of seeds decides it)")
    assert tie.startswith("a tie:") and "more seeds would decide" not in tie
    assert why("undecided (about 200 seeds would decide it if the mean held)").endswith("more seeds would decide")


def test_figure_14s_paired_differences_decide_the_order_its_intervals_leave_open(tmp_path):
    text = (FIGS / "fig14.md").read_text(encoding="utf-8").split("Paired seed by seed")[0]
    pairs = [("a-cmommt", "vqql-6attr-2048"), ("vqql-6attr-2048", "vqql-2attr-16"), ("vqql-2attr-16", "lazyq")]

    def row(middle_cell):
        cells = ["+0.200 [+0.180, +0.220]", middle_cell, "+0.300 [+0.280, +0.320]"]
        table = "".join(f"| {x} - {y} | {c} | 90 of 100 |\n" for (x, y), c in zip(pairs, cells))
        (tmp_path / "fig14.md").write_text(text + "\nPaired seed by seed:\n\n| pair | difference | first ahead |\n"
                                           "|---|---|---|\n" + table, encoding="utf-8")
        return next(r for r in _claims.fig14(tmp_path) if r.claim.startswith("order"))

    assert row("+0.010 [+0.004, +0.016]").verdict == "holds"
    r = row("-0.020 [-0.030, -0.010]")
    assert r.verdict == "does not hold" and "vqql-6attr-2048 - vqql-2attr-16: -0.020 [-0.030, -0.010]" in r.interval
    r = row("-0.020 [-0.040, +0.010]")  # 100 x (0.025 / 0.020)^2: 156 seeds
    assert r.verdict == "undecided" and r.why == ("vqql-6attr-2048 - vqql-2attr-16's paired interval contains 0: "
                                                  "about 156 seeds would decide it (the seed's own gap, +0.05, "
                                                  "lies outside that interval)")
    r = row("-0.003 [-0.019, +0.013]")  # Figure 14 on seeds 1-100: some 2800 seeds, far past 10 times 100
    assert r.verdict == "undecided" and r.why.startswith("vqql-6attr-2048 - vqql-2attr-16 is a tie") and "2844" in r.why
    assert r.why.endswith("(the seed's own gap, +0.05, lies outside that interval)")  # 64 % - 59 %
    assert "own gap" not in row("+0.020 [-0.010, +0.060]").why  # +0.05 inside: nothing to add
    (tmp_path / "fig14.md").write_text(text, encoding="utf-8")  # no paired table: the intervals decide
    assert next(r for r in _claims.fig14(tmp_path) if r.claim.startswith("order")).interval.startswith("a-cmommt - ")
