"""In-process CMOMMT evaluation of the hand-made controllers and every named option.

The fixed CMOMMT scenario of docs/parameters.md (deploy/scenarios/cmommt-paper.toml: 10 robots,
10 randomly moving targets, disc of radius 5000, sensing range 1000, 1000
ticks), every robot running the row's controller. Rows: the paper baselines
with their defaults (a-cmommt with the literal w_lk, local = Figure 3's
unweighted forces, local-blind = Figure 5's robot-unaware policy, random,
fixed), then each named option beyond the seed turned on alone, and the old
tuned combination. Writes bench/results/cmommt_eval.md and .json (mean
observed fraction = the paper's A / n, 95 percent Student-t interval over
seeds, paired differences against the literal a-cmommt) and prints the JSON.

    nice .venv/bin/python bench/cmommt_eval.py [--seeds 30] [--workers 2] [--rows a-cmommt,local]
    nice .venv/bin/python bench/cmommt_eval.py --tune [--workers 2]

Seeds: evaluation seeds 1-30 for the table. ``--tune`` chooses the one
untuned constant of the default a-cmommt (the lowered w_lk, which the seed
does not give) on tuning seeds 1000-1019 only and writes
bench/results/cmommt_tuning.json.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from deploy._figures_learning import Job, run_jobs  # noqa: E402
from deploy._stats import interval, paired_difference  # noqa: E402
from bench._rows import chosen, row_parser  # noqa: E402

RESULTS = REPO / "bench" / "results"

# name -> (controller, controller_params, what it is)
ROWS = {
    "a-cmommt": ("a-cmommt", {}, "the seed's A-CMOMMT: literal w_lk (lowered for a target a nearby robot sees)"),
    "local": ("local", {}, "Figure 3's non-weighted local force vectors (f and g, every w = 1)"),
    "local-blind": ("local-blind", {}, "Figure 5's non-cooperative, robot-unaware centre-of-gravity policy"),
    "random": ("random", {}, "random movement"),
    "fixed": ("fixed", {}, "fixed positions"),
    "a-cmommt+shared": ("a-cmommt", {"weight_rule": "shared"}, "option: any present teammate lowers w_lk"),
    "a-cmommt+closer": ("a-cmommt", {"weight_rule": "closer", "shared_weight": 0.25},
                        "option: only teammates nearer to the target lower w_lk (0.25)"),
    "a-cmommt+count": ("a-cmommt", {"weight_rule": "count"}, "option: w_lk = shared_weight ** observers"),
    "a-cmommt+covered_search": ("a-cmommt", {"covered_search": 1.0},
                                "option: a robot whose targets are all covered drifts off to search"),
    "a-cmommt+predictive_range": ("a-cmommt", {"predictive_range": 1500.0},
                                  "option: teammates' broadcast targets up to 1500 away attract too"),
    "a-cmommt+closer+covered_search": ("a-cmommt", {"weight_rule": "closer", "shared_weight": 0.25,
                                                    "covered_search": 1.0},
                                       "the previous default (tuned on seeds 1-8, retired)"),
}
TUNE_WEIGHTS = (0.0, 0.25, 0.5, 0.75)
TUNE_SEEDS = list(range(1000, 1020))


def paired(rows: dict, base: str = "a-cmommt") -> dict:
    """Per-seed differences against ``base`` (same seeds, same starts)."""
    out = {}
    if base not in rows:
        return out
    for name, r in rows.items():
        if name != base:
            out[f"{name} - {base}"] = paired_difference(r["per_seed"], rows[base]["per_seed"])
    return out


def tune(workers: int) -> dict:
    jobs = [Job.of("a-cmommt", s, {"shared_weight": w}) for w in TUNE_WEIGHTS for s in TUNE_SEEDS]
    jobs += [Job.of("local", s) for s in TUNE_SEEDS]
    scores = run_jobs(jobs, workers, lambda m: print(m, file=sys.stderr, flush=True), "tune: ")
    n = len(TUNE_SEEDS)
    result = {"bench": "cmommt_tuning", "seeds": TUNE_SEEDS, "parameter": "a-cmommt shared_weight (weight_rule nearby)",
              "scores": {str(w): interval(scores[i * n:(i + 1) * n]) for i, w in enumerate(TUNE_WEIGHTS)},
              "local": interval(scores[-n:])}
    result["chosen"] = max(TUNE_WEIGHTS, key=lambda w: result["scores"][str(w)][0])
    (RESULTS / "cmommt_tuning.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))
    return result


def main(argv: list[str] | None = None) -> int:
    ap = row_parser(__doc__.splitlines()[0], ROWS, str(RESULTS), "folder for cmommt_eval.md/.json ('' = do not write)",
                    "choose shared_weight on tuning seeds 1000-1019")
    args = ap.parse_args(argv)
    if args.render:
        Path(args.render).with_suffix(".md").write_text(markdown(json.loads(Path(args.render).read_text())))
        return 0
    if args.tune:
        tune(args.workers)
        return 0
    names, seeds = chosen(ap, args, ROWS)
    jobs = [Job.of(ROWS[n][0], s, ROWS[n][1]) for n in names for s in seeds]
    t0 = time.perf_counter()
    scores = run_jobs(jobs, args.workers, lambda m: print(m, file=sys.stderr, flush=True))
    rows = {}
    for i, n in enumerate(names):
        values = scores[i * len(seeds):(i + 1) * len(seeds)]
        mean, lo, hi = interval(values)
        rows[n] = {"controller": ROWS[n][0], "params": ROWS[n][1], "about": ROWS[n][2], "mean": mean,
                   "ci95": [lo, hi], "per_seed": values}
    result = {"bench": "cmommt_eval", "scenario": "deploy/scenarios/cmommt-paper.toml", "seeds": seeds,
              "metric": "observed_fraction (A / n)", "controllers": rows, "paired": paired(rows),
              "wall_seconds": round(time.perf_counter() - t0, 1), "workers": args.workers,
              "order": sorted(rows, key=lambda c: -rows[c]["mean"])}
    tuning = RESULTS / "cmommt_tuning.json"
    if tuning.is_file():
        result["tuning"] = json.loads(tuning.read_text())
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "cmommt_eval.json").write_text(json.dumps(result, indent=1) + "\n")
        (out / "cmommt_eval.md").write_text(markdown(result))
    print(json.dumps({k: v for k, v in result.items() if k not in ("controllers", "tuning")} | {
        "controllers": {c: {"mean": r["mean"], "ci95": r["ci95"]} for c, r in rows.items()}}, indent=1))
    return 0


def markdown(result: dict) -> str:
    s = result["seeds"]
    lines = [
        "# CMOMMT in-process evaluation (bench/cmommt_eval.py)", "",
        f"Scenario: deploy/scenarios/cmommt-paper.toml (the fixed parameters of docs/parameters.md: 10 robots, "
        f"10 randomly moving "
        f"targets, arena radius 5000, sensing range 1000, 1000 ticks). **Evaluation seeds {s[0]}-{s[-1]}** "
        f"({len(s)} seeds), never used to tune anything. Metric: mean fraction of targets observed by at least "
        f"one robot (the paper's A / n). Interval: 95 percent, Student t over seeds.", "",
        "| row | controller_params | mean observed fraction | 95% interval | what it is |", "|---|---|---|---|---|",
    ]
    for c, r in result["controllers"].items():
        p = json.dumps(r["params"]) if r["params"] else "defaults"
        lines.append(f"| {c} | `{p}` | {r['mean']:.3f} | {r['ci95'][0]:.3f} - {r['ci95'][1]:.3f} | {r['about']} |")
    lines += ["", "Paired differences against the literal a-cmommt, same seeds:", "",
              "| pair | mean difference | 95% interval | seeds won |", "|---|---|---|---|"]
    for k, r in result.get("paired", {}).items():
        lines.append(f"| {k} | {r['mean']:+.3f} | {r['ci95'][0]:+.3f} - {r['ci95'][1]:+.3f} | {r['wins']}/{r['seeds']} |")
    t = result.get("tuning")
    lines += ["", f"Order: {' > '.join(result['order'])}. Wall time: {result['wall_seconds']} s with "
              f"{result['workers']} worker(s).", ""]
    if t:
        sc = ", ".join(f"{w}: {v[0]:.3f}" for w, v in t["scores"].items())
        lines += [f"The default a-cmommt's one free constant, shared_weight (the lowered w_lk; the seed gives no "
                  f"value), was chosen on **tuning seeds {t['seeds'][0]}-{t['seeds'][-1]}** only "
                  f"(`bench/cmommt_eval.py --tune`): {sc} (local {t['local'][0]:.3f}); chosen {t['chosen']}. "
                  f"Nothing else was tuned: do1/do2/dr1/dr2, robot_size and the search parameters are the "
                  f"documented defaults, fixed before measuring.", ""]
    if len(s) < 30:
        lines += [f"Only evaluation seeds {s[0]}-{s[-1]} of 1-30; the full table (the default) is `--seeds 30`.", ""]
    seeds_flag = "" if len(s) == 30 and s[0] == 1 else f" --seeds {len(s)}"
    lines += [f"Command: `.venv/bin/python bench/cmommt_eval.py --workers {result['workers']}{seeds_flag}`", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
