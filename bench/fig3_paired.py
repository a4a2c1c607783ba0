"""Figure 3's open order, A-CMOMMT against Local, paired seed by seed on evaluation seeds beyond 30.

At 30 seeds the paired difference A-CMOMMT - Local contains 0 in most settings (docs/figures/fig3.md),
so the seed's "A-CMOMMT performs best for n/m > 1/2" is undecided there. This runs only that pair on
evaluation seeds 31-K through the same sweep grid as `swarm figures 3 --seeds K` (deploy/_figures.py,
label fig3-paired, so either reuses the other's rows) and joins them to seeds 1-30 from the committed
docs/figures/fig3.json, after checking that every run of the four-controller grid re-made in this tree
(runs/figures/fig3-*.csv) and the pair's seeds 1-3, re-made here, give the committed score exactly. Seeds 31-P of a committed fig3_paired.json of
seeds 1-P are taken from it rather than re-run (the sweep cache is keyed by the code, so any change would
re-make them all), after re-making its seeds 31-33 for both controllers in all 8 settings: any score that
differs stops it (--rerun re-makes seeds 31-K instead). Writes docs/figures/fig3_paired.md and .json,
Figure 3's supplement: docs/figures/claims.md takes Figure 3's paired verdicts from whichever of fig3.md
and fig3_paired.md has more seeds.

    nice -n 10 .venv/bin/python bench/fig3_paired.py [--seeds 100] [--workers 1] [--rerun]

Seeds: evaluation seeds 1-K (K at most 100); nothing here is tuned.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from deploy import _figures as F  # noqa: E402
from deploy._stats import TIE_FACTOR, interval, paired_difference, seeds_to_decide  # noqa: E402

RESULTS = REPO / "docs" / "figures"
COMMITTED = REPO / "docs" / "figures" / "fig3.json"
COMMITTED_PAIRED = REPO / "docs" / "figures" / "fig3_paired.json"
FIRST_CHECK_SEEDS = [1, 2, 3]  # the pair's, re-made against COMMITTED (whose cached grid rows may be gone)
CHECK_SEEDS = [31, 32, 33]  # re-made against COMMITTED_PAIRED before its further seeds are joined


def world() -> dict:
    return {"world": {"target_motion": F.FIG3_MOTIONS, "targets": F.FIG3_TARGETS}}


def committed_rechecked(committed: dict) -> tuple[int, int]:
    """(re-made runs compared, of them identical): the four-controller grid's cached rows in this tree
    against the committed per-seed scores."""
    grid = {"controllers": F.FIG3_CONTROLLERS, "seeds": [], "ticks": 1000, "overrides": world()}
    path = Path(os.environ.get("SWARM_FIGURES_CACHE") or F.CACHE_DIR) / f"fig3-{F.fingerprint(grid)}.csv"
    if not path.is_file():
        return 0, 0
    same = total = 0
    with path.open() as f:
        for r in csv.DictReader(f):
            seed = int(r["seed"])
            if seed not in committed["seeds"]:
                continue
            want = committed["per_seed"][r["world.target_motion"]][r["world.targets"]][r["controller"]]
            total += 1
            same += abs(want[committed["seeds"].index(seed)] - float(r["cmommt.observed_fraction"])) < 1e-6
    return total, same




def verdict(d: dict) -> str:
    lo, hi = d["ci95"]
    if lo > 0:
        return "holds"
    if hi < 0:
        return "does not hold (Local ahead)"
    need = seeds_to_decide(d["mean"], lo, hi, d["seeds"])
    if need > TIE_FACTOR * d["seeds"]:
        return (f"undecided: a tie (A-CMOMMT - Local {d['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]; "
                "no feasible number of seeds decides it)")
    return f"undecided (about {need:.0f} seeds would decide it if the mean held)"


def committed_pair(k: int) -> tuple[int, dict]:
    """(P, scores): the committed fig3_paired.json of seeds 1-P, its per-seed scores of seeds 31-min(P, k) by
    (motion, targets, controller); (30, {}) where it has none to give or its seeds 1-30 are not fig3.json's."""
    if not COMMITTED_PAIRED.is_file():
        return len(F.EVALUATION_SEEDS), {}
    old = json.loads(COMMITTED_PAIRED.read_text())
    first = json.loads(COMMITTED.read_text())
    p = len(old.get("seeds", []))
    if old.get("seeds") != list(range(1, p + 1)) or p < CHECK_SEEDS[-1]:
        return len(F.EVALUATION_SEEDS), {}
    took, n30 = min(p, k), len(F.EVALUATION_SEEDS)
    scores = {}
    for s in old["settings"]:
        for c in F.FIG3_PAIR:
            per = s["per_seed"][c]
            # its seeds 1-30 must be fig3.json's, or it was made from other rows than the ones joined here
            if any(abs(x - y) >= 1e-6 for x, y in zip(per[:n30], first["per_seed"][s["target_motion"]][str(s["targets"])][c])):
                print(f"fig3_paired: {COMMITTED_PAIRED.name}'s seeds 1-30 are not {COMMITTED.name}'s: "
                      f"not joining its seeds 31-{p}", file=sys.stderr)
                return n30, {}
            scores[(s["target_motion"], s["targets"], c)] = per[n30:took]
    return took, scores


def pair_scores(seeds: list[int], workers: int, progress) -> dict:
    """Per-seed scores of the pair on `seeds`, by (motion, targets, controller), through the sweep cache."""
    from deploy._sweep import summarize

    grid, table = F._sweep({"controllers": F.FIG3_PAIR, "seeds": seeds, "ticks": 1000, "overrides": world()},
                           workers=workers, progress=progress, label="fig3-paired")
    return {(e["world.target_motion"], e["world.targets"], e["controller"]): list(e["cmommt.observed_fraction"]["per_seed"])
            for e in summarize(grid, table)}


def _first(d: tuple) -> str:
    (motion, n, c), seed, x, want = d
    return f"first {motion} n/m = {n / F.FIG3_ROBOTS:g} {c} seed {seed}: {x:.6f} re-made, {want:.6f} committed"


def _span(a: int, b: int) -> str:
    return f"{a}" if a == b else f"{a}-{b}"


class Refused(Exception):
    """A check failed: the message says which; nothing is written."""


def checked_sources(a, committed: dict, progress) -> dict:
    """Re-make the check runs and say where each seed comes from: {"total", "same" (re-made runs
    of seeds 1-30 and how many gave the committed score), "took" (seeds 1-took from the committed
    files), "taken" (the pair's seeds 31-took), "check" (the fig3_paired.json sample)}."""
    total, same = committed_rechecked(committed)
    if total and same != total:
        raise Refused(f"{total - same} of {total} re-made runs differ from {COMMITTED}: "
                      "the code moved, regenerate Figure 3 first")
    n30 = len(F.EVALUATION_SEEDS)
    took, taken = (n30, {}) if a.rerun else committed_pair(a.seeds)
    sample = [x for x in CHECK_SEEDS if x <= took] if taken else []
    progress(f"check: the pair's seeds 1-3 re-made against {COMMITTED.name}"
             + (f", {_span(sample[0], sample[-1])} against {COMMITTED_PAIRED.name}" if sample else "")
             + f"; then seeds {_span(took + 1, a.seeds) if took < a.seeds else '(none)'} run")
    remade = pair_scores(FIRST_CHECK_SEEDS + sample, a.workers, progress)
    first_runs = len(FIRST_CHECK_SEEDS) * len(remade)
    differ = [((motion, n, c), seed, x, committed["per_seed"][motion][str(n)][c][seed - 1])
              for (motion, n, c), xs in remade.items() for seed, x in zip(FIRST_CHECK_SEEDS, xs)
              if abs(x - committed["per_seed"][motion][str(n)][c][seed - 1]) >= 1e-6]
    if differ:
        raise Refused(f"{len(differ)} of {first_runs} re-made runs of seeds 1-3 differ from {COMMITTED}, "
                      f"{_first(differ[0])}: the code moved, regenerate Figure 3 first")
    check = {"seeds": sample, "runs": 0, "identical": 0}
    if sample:
        k = len(FIRST_CHECK_SEEDS)
        differ = [(key, seed, x, taken[key][i]) for key, xs in remade.items()
                  for i, (seed, x) in enumerate(zip(sample, xs[k:])) if abs(x - taken[key][i]) >= 1e-6]
        runs = len(sample) * len(remade)
        if differ:
            raise Refused(f"{len(differ)} of {runs} re-made runs of seeds {_span(sample[0], sample[-1])} "
                          f"differ from {COMMITTED_PAIRED}, {_first(differ[0])}; its seeds 31-{took} may not be "
                          "joined: run with --rerun to re-make them")
        check = {"seeds": sample, "runs": runs, "identical": runs}
    return {"total": total + first_runs, "same": same + first_runs, "took": took, "taken": taken, "check": check}


def tabulate(a, committed: dict, src: dict, more: dict, further: list[int]) -> tuple[dict, list[str]]:
    """fig3_paired.json's content and the markdown table's rows, setting by setting."""
    n30, took, taken = len(F.EVALUATION_SEEDS), src["took"], src["taken"]
    rows, out = [], {"seeds": list(range(1, a.seeds + 1)), "score": "cmommt.observed_fraction",
                     "rechecked": {"runs": src["total"], "identical": src["same"]},
                     "sources": {"1-30": COMMITTED.name}, "settings": []}
    if took > n30:
        out["sources"][f"31-{took}"] = f"{COMMITTED_PAIRED.name} (seeds 1-{took} of it as committed)"
        out["rechecked_paired"] = src["check"]
    if further:
        out["sources"][_span(further[0], further[-1])] = "run"
    for motion in F.FIG3_MOTIONS:
        for n in F.FIG3_TARGETS:
            first = {c: committed["per_seed"][motion][str(n)][c] for c in F.FIG3_PAIR}
            later = {c: taken.get((motion, n, c), []) + more.get((motion, n, c), []) for c in F.FIG3_PAIR}
            full = {c: first[c] + later[c] for c in F.FIG3_PAIR}
            d30 = paired_difference(first["a-cmommt"], first["local"])
            dnew = paired_difference(later["a-cmommt"], later["local"])
            d = paired_difference(full["a-cmommt"], full["local"])
            ia, ib = interval(full["a-cmommt"]), interval(full["local"])
            setting = {"target_motion": motion, "targets": n, "n_over_m": n / F.FIG3_ROBOTS,
                       "a_cmommt": ia, "local": ib, "paired": d, "paired_1_30": d30,
                       f"paired_31_{a.seeds}": dnew, "verdict": verdict(d),
                       "per_seed": {c: [round(x, 6) for x in full[c]] for c in F.FIG3_PAIR}}
            if took > n30 and further:  # the seeds run here on their own, beside the ones taken
                setting[f"paired_{further[0]}_{further[-1]}"] = paired_difference(
                    more[(motion, n, "a-cmommt")], more[(motion, n, "local")])
            out["settings"].append(setting)
            rows.append(f"| {motion} | {n / F.FIG3_ROBOTS:g} | {ia[0]:.3f} | {ib[0]:.3f} | "
                        f"{d30['mean']:+.3f} [{d30['ci95'][0]:+.3f}, {d30['ci95'][1]:+.3f}] | "
                        f"{dnew['mean']:+.3f} [{dnew['ci95'][0]:+.3f}, {dnew['ci95'][1]:+.3f}] | "
                        f"{d['mean']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] | {d['wins']} of {d['seeds']} | "
                        f"{setting['verdict'] if n / F.FIG3_ROBOTS > 0.5 else '(n/m <= 1/2: no claim)'} |")
    return out, rows


def markdown(a, src: dict, further: list[int], rows: list[str]) -> list[str]:
    """fig3_paired.md's lines: what was run, where each seed comes from, the table."""
    n30, took, check = len(F.EVALUATION_SEEDS), src["took"], src["check"]
    checked = f"{src['same']} of {src['total']} runs of seeds 1-30 re-made in this tree give the committed score exactly"
    if took > n30:
        where = (f"seeds 31-{took} are those of the committed docs/figures/fig3_paired.json of seeds 1-{took} "
                 f"(made by this script on earlier code; {check['identical']} of {check['runs']} runs of its seeds "
                 f"{_span(check['seeds'][0], check['seeds'][-1])}, both controllers in all 8 settings, re-made in this "
                 "tree give its score exactly)")
        where += (f"; seeds {_span(further[0], further[-1])} run here for the pair only" if further else
                  "; no seed run here")
        seeds_line = (f"1-30 committed in fig3.json, 31-{took} committed in fig3_paired.json"
                      + (f", {_span(further[0], further[-1])} run" if further else "") + " for A-CMOMMT and Local only")
    else:
        where = f"seeds 31-{a.seeds} run here for the pair only"
        seeds_line = f"1-30 committed, 31-{a.seeds} run for A-CMOMMT and Local only"
    return [f"# Figure 3: A-CMOMMT - Local, paired, on evaluation seeds 1-{a.seeds}", "",
            f"Made by bench/fig3_paired.py. Observed fraction (the seed's A / n), m = {F.FIG3_ROBOTS} robots, 1000 ticks, "
            "deploy/scenarios/cmommt-paper.toml, controllers with their defaults: Figure 3's runs. Seeds 1-30 are "
            f"the committed docs/figures/fig3.json ({checked}); {where}. "
            "Intervals: 95 %, Student t over the paired differences; `A-CMOMMT - Local` is the paired "
            f"difference on all seeds 1-{a.seeds}. A verdict calls it a tie where excluding 0 at that mean would "
            f"take more than {TIE_FACTOR} times the seeds run.", "",
            f"Command: `nice -n 10 .venv/bin/python bench/fig3_paired.py --seeds {a.seeds} --workers 1`.", "",
            f"Seeds: evaluation seeds 1-{a.seeds} ({seeds_line}).", "",
            f"| target motion | n/m | A-CMOMMT (1-{a.seeds}) | Local (1-{a.seeds}) | paired, seeds 1-30 | "
            f"paired, seeds 31-{a.seeds} | A-CMOMMT - Local | A-CMOMMT ahead | "
            "the seed's \"A-CMOMMT best for n/m > 1/2\", against Local |",
            "|---|---|---|---|---|---|---|---|---|", *rows, ""]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100, metavar="K", help="evaluation seeds 1-K, 31 to 100")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rerun", action="store_true",
                    help="re-make seeds 31-K instead of taking those of the committed fig3_paired.json")
    a = ap.parse_args(argv)
    if not 31 <= a.seeds <= F.MAX_EVALUATION_SEEDS:
        print(f"fig3_paired: --seeds {a.seeds}: must be 31 to {F.MAX_EVALUATION_SEEDS}", file=sys.stderr)
        return 2
    committed = json.loads(COMMITTED.read_text())
    if committed["seeds"] != F.EVALUATION_SEEDS:
        print(f"fig3_paired: {COMMITTED} holds seeds {committed['seeds'][:3]}..., not 1-30", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    progress = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    try:
        src = checked_sources(a, committed, progress)
    except Refused as e:
        print(f"fig3_paired: {e}", file=sys.stderr)
        return 2
    further = list(range(src["took"] + 1, a.seeds + 1))
    more = pair_scores(further, a.workers, progress) if further else {}
    out, rows = tabulate(a, committed, src, more, further)
    md = markdown(a, src, further, rows)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "fig3_paired.json").write_text(json.dumps(out, indent=1) + "\n")
    (RESULTS / "fig3_paired.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    progress(f"fig3_paired: {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
