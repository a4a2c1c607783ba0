"""Figure 3's open order, A-CMOMMT against Local, paired seed by seed on evaluation seeds beyond 30.

At 30 seeds the paired difference A-CMOMMT - Local contains 0 in most settings (docs/figures/fig3.md),
so the seed's "A-CMOMMT performs best for n/m > 1/2" is undecided there. This runs only that pair on
evaluation seeds 31-K through the same sweep grid as `swarm figures 3 --seeds K` (deploy/_figures.py,
label fig3-paired, so either reuses the other's rows) and joins them to seeds 1-30 from the committed
docs/figures/fig3.json, after checking that every run of the four-controller grid re-made in this tree
(runs/figures/fig3-*.csv) gives the committed score exactly. Writes docs/figures/fig3_paired.md and .json,
Figure 3's supplement: docs/figures/claims.md takes Figure 3's paired verdicts from whichever of fig3.md
and fig3_paired.md has more seeds.

    nice -n 5 .venv/bin/python bench/fig3_paired.py [--seeds 100] [--workers 2]

Seeds: evaluation seeds 1-K (K at most 100); nothing here is tuned.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from deploy import _figures as F  # noqa: E402
from deploy._stats import interval, paired_difference  # noqa: E402

RESULTS = REPO / "docs" / "figures"
COMMITTED = REPO / "docs" / "figures" / "fig3.json"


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


# beyond this many times the seeds run, "more seeds would decide" is no plan: the pair is level
TIE_FACTOR = 10


def verdict(d: dict) -> str:
    lo, hi = d["ci95"]
    if lo > 0:
        return "holds"
    if hi < 0:
        return "does not hold (Local ahead)"
    half = (hi - lo) / 2
    # seeds at which an interval of this spread would just exclude 0, if the mean stayed where it is
    need = d["seeds"] * (half / abs(d["mean"])) ** 2 if d["mean"] else math.inf
    if need > TIE_FACTOR * d["seeds"]:
        return (f"undecided: a tie (A-CMOMMT - Local {d['mean']:+.3f} [{lo:+.3f}, {hi:+.3f}]; "
                "no feasible number of seeds decides it)")
    return f"undecided (about {need:.0f} seeds would decide it if the mean held)"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100, metavar="K", help="evaluation seeds 1-K, 31 to 100")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    if not 31 <= a.seeds <= F.MAX_EVALUATION_SEEDS:
        print(f"fig3_paired: --seeds {a.seeds}: must be 31 to {F.MAX_EVALUATION_SEEDS}", file=sys.stderr)
        return 2
    committed = json.loads(COMMITTED.read_text())
    if committed["seeds"] != F.EVALUATION_SEEDS:
        print(f"fig3_paired: {COMMITTED} holds seeds {committed['seeds'][:3]}..., not 1-30", file=sys.stderr)
        return 2
    total, same = committed_rechecked(committed)
    if total and same != total:
        print(f"fig3_paired: {total - same} of {total} re-made runs differ from {COMMITTED}: "
              "the code moved, regenerate Figure 3 first", file=sys.stderr)
        return 2
    further = list(range(len(F.EVALUATION_SEEDS) + 1, a.seeds + 1))
    grid, table = F._sweep({"controllers": F.FIG3_PAIR, "seeds": further, "ticks": 1000, "overrides": world()},
                           workers=a.workers, progress=lambda m: print(m, file=sys.stderr, flush=True),
                           label="fig3-paired")
    from deploy._sweep import summarize

    more = {(e["world.target_motion"], e["world.targets"], e["controller"]): e["cmommt.observed_fraction"]["per_seed"]
            for e in summarize(grid, table)}
    rows, out = [], {"seeds": list(range(1, a.seeds + 1)), "score": "cmommt.observed_fraction",
                     "rechecked": {"runs": total, "identical": same}, "settings": []}
    for motion in F.FIG3_MOTIONS:
        for n in F.FIG3_TARGETS:
            first = {c: committed["per_seed"][motion][str(n)][c] for c in F.FIG3_PAIR}
            full = {c: first[c] + list(more[(motion, n, c)]) for c in F.FIG3_PAIR}
            d30 = paired_difference(first["a-cmommt"], first["local"])
            dnew = paired_difference(list(more[(motion, n, "a-cmommt")]), list(more[(motion, n, "local")]))
            d = paired_difference(full["a-cmommt"], full["local"])
            ia, ib = interval(full["a-cmommt"]), interval(full["local"])
            setting = {"target_motion": motion, "targets": n, "n_over_m": n / F.FIG3_ROBOTS,
                       "a_cmommt": ia, "local": ib, "paired": d, "paired_1_30": d30,
                       f"paired_31_{a.seeds}": dnew, "verdict": verdict(d),
                       "per_seed": {c: [round(x, 6) for x in full[c]] for c in F.FIG3_PAIR}}
            out["settings"].append(setting)
            rows.append(f"| {motion} | {n / F.FIG3_ROBOTS:g} | {ia[0]:.3f} | {ib[0]:.3f} | "
                        f"{d30['mean']:+.3f} [{d30['ci95'][0]:+.3f}, {d30['ci95'][1]:+.3f}] | "
                        f"{dnew['mean']:+.3f} [{dnew['ci95'][0]:+.3f}, {dnew['ci95'][1]:+.3f}] | "
                        f"{d['mean']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] | {d['wins']} of {d['seeds']} | "
                        f"{setting['verdict'] if n / F.FIG3_ROBOTS > 0.5 else '(n/m <= 1/2: no claim)'} |")
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "fig3_paired.json").write_text(json.dumps(out, indent=1) + "\n")
    checked = (f"{same} of {total} runs of seeds 1-30 re-made in this tree give the committed score exactly"
               if total else "no run of seeds 1-30 was re-made in this tree to check them against")
    md = [f"# Figure 3: A-CMOMMT - Local, paired, on evaluation seeds 1-{a.seeds}", "",
          f"Made by bench/fig3_paired.py. Observed fraction (the seed's A / n), m = {F.FIG3_ROBOTS} robots, 1000 ticks, "
          "deploy/scenarios/cmommt-paper.toml, controllers with their defaults: Figure 3's runs. Seeds 1-30 are "
          f"the committed docs/figures/fig3.json ({checked}); seeds 31-{a.seeds} run here for the pair only. "
          "Intervals: 95 %, Student t over the paired differences; `A-CMOMMT - Local` is the paired "
          f"difference on all seeds 1-{a.seeds}.", "",
          f"Command: `nice -n 5 .venv/bin/python bench/fig3_paired.py --seeds {a.seeds}`.", "",
          f"Seeds: evaluation seeds 1-{a.seeds} (1-30 committed, 31-{a.seeds} run for A-CMOMMT and Local only).", "",
          f"| target motion | n/m | A-CMOMMT (1-{a.seeds}) | Local (1-{a.seeds}) | paired, seeds 1-30 | "
          f"paired, seeds 31-{a.seeds} | A-CMOMMT - Local | A-CMOMMT ahead | "
          "the seed's \"A-CMOMMT best for n/m > 1/2\", against Local |",
          "|---|---|---|---|---|---|---|---|---|", *rows, ""]
    (RESULTS / "fig3_paired.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
