"""Learned CMOMMT controllers against A-CMOMMT: the shipped policies and every named option.

In-process (deploy.sim.simulate: the world core plus one RobotBrain per robot,
the lockstep delivery rule) on deploy/scenarios/cmommt-paper.toml (the fixed
CMOMMT scenario of docs/parameters.md: 10 robots, 10 random targets, 1000 ticks), every robot running
the row's controller. Rows: each shipped policy with the seed-faithful defaults,
then each named option beyond the seed on its own, then learned-forces (a policy
search over A-CMOMMT's own force-field parameters: not one of the seed's learners)
beside the hand-set options of the same family, then the reference controllers.
Policies for option rows that need their own training are trained here on tuning
seed 1000. Writes bench/results/learning_eval.{json,md}: means with 95 percent
intervals over evaluation seeds 1-30, and each learned row's paired difference
against the literal a-cmommt (does any learned policy beat it?).

    nice .venv/bin/python bench/learning.py [--seeds 30] [--workers 2] [--rows lazyq,vqql-2attr-16]
    nice .venv/bin/python bench/learning.py --tune [--workers 2]

``--tune`` chooses lazy Q's matcher n (the seed gives none) on tuning seeds
only: memories explored with seeds 1000-1009, each scored on scenario seed
1010-1019, for n in 4, 8, 16, 32; writes bench/results/learning_tuning.json.
Figure 5 (lazy Q against memory size) is `swarm figures 5` (docs/figures/fig5.md).
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from deploy._figures_learning import Job, run_jobs  # noqa: E402
from deploy._stats import interval, paired_difference  # noqa: E402
from bench._rows import chosen, row_parser  # noqa: E402

RESULTS = REPO / "bench" / "results"
POLICIES = REPO / "robot_agent" / "learning" / "policies"
TRAIN_SEED = 1000

# Option rows needing a policy of their own: name -> (method, training keyword arguments)
TRAINED = {
    "lazyq-pooled": ("lazyq", {"runs": 20, "run_ticks": 900, "event_share": 0.25}),
    "vqql-2attr-16-one-step": ("vqql", {"experiment": 1, "update": "one-step"}),
    "vqql-6attr-2048-one-step": ("vqql", {"experiment": 2, "update": "one-step"}),
}


def learned_values(**override) -> dict:
    """The shipped learned-forces policy's controller_params, some replaced (for an analysis row)."""
    from robot_agent.learning import load_policy

    params, _ = load_policy(POLICIES / "forces-cem.npz", "forces")
    return dict(params["controller_params"], **override)


# name -> (controller, policy (a shipped file name, a TRAINED key or None), controller_params, what it is)
ROWS = {
    "lazyq": ("lazyq", "lazyq.npz", {}, "seed-faithful: one exploration run, 900 pairs, n = 8, pessimistic choice"),
    "lazyq+wander": ("lazyq", "lazyq.npz", {"blind": "wander"}, "option: wander when no target is in view"),
    "lazyq+mean": ("lazyq", "lazyq.npz", {"tie_break": "mean"}, "option: mean-utility tie-break"),
    "lazyq+pooled": ("lazyq", "lazyq-pooled", {}, "option: 20 runs pooled, gains/losses oversampled"),
    "lazyq+pooled+mean+wander": ("lazyq", "lazyq-pooled", {"tie_break": "mean", "blind": "wander"},
                                 "the previous shipped lazy Q (all three options)"),
    "vqql-2attr-16": ("vqql", "vqql-2attr-16.npz", {}, "seed-faithful experiment 1: 2 attributes, 16 states, SMDP"),
    "vqql-2attr-16+wander": ("vqql", "vqql-2attr-16.npz", {"blind": "wander"}, "option: wander when blind"),
    "vqql-2attr-16+one-step": ("vqql", "vqql-2attr-16-one-step", {}, "option: one-step update (gamma once)"),
    "vqql-6attr-2048": ("vqql", "vqql-6attr-2048.npz", {}, "seed-faithful experiment 2: 6 attributes, 2048 states"),
    "vqql-6attr-2048+wander": ("vqql", "vqql-6attr-2048.npz", {"blind": "wander"}, "option: wander when blind"),
    "vqql-6attr-2048+nearest": ("vqql", "vqql-6attr-2048.npz", {"unvisited": "nearest"},
                                "option: an unvisited state acts as its nearest visited one"),
    "vqql-6attr-2048+one-step": ("vqql", "vqql-6attr-2048-one-step", {}, "option: one-step update"),
    "learned-forces": ("learned-forces", "forces-cem.npz", {},
                       "not a seed learner: cross-entropy search over A-CMOMMT's force-field parameters "
                       "(`swarm train forces`, tuning seeds 1000-1099)"),
    "learned-forces-values+nearby": ("a-cmommt", None, learned_values(weight_rule="nearby"),
                                     "analysis: learned-forces' values with the literal weight rule (nearby)"),
    "a-cmommt+closer": ("a-cmommt", None, {"weight_rule": "closer", "shared_weight": 0.25},
                        "hand option of the same family: only nearer teammates lower w_lk (0.25)"),
    "a-cmommt+count": ("a-cmommt", None, {"weight_rule": "count"},
                       "hand option of the same family: w_lk = 0.5 ** observers"),
    "a-cmommt": ("a-cmommt", None, {}, "reference: the literal A-CMOMMT"),
    "local-blind": ("local-blind", None, {}, "reference: Figure 5's Local"),
    "random": ("random", None, {}, "reference: random movement"),
}
LEARNED = ("lazyq", "vqql", "learned-forces")
TRAIN_SEEDS = {"learned-forces": "tuning seeds 1000-1099 (fitness 1000-1079, validation 1080-1099)"}
PAPER = {"lazyq": "about 50%", "vqql-2attr-16": "about 59%", "vqql-6attr-2048": "64-65%",
         "a-cmommt": "about 71%", "local-blind": "below lazy Q", "random": "lowest"}
TUNE_N = (4, 8, 16, 32)


def train_option(name: str, folder: Path) -> Path:
    from robot_agent.learning import VqqlConfig, train_lazyq, train_vqql

    method, kw = TRAINED[name]
    path = folder / f"{name}.npz"
    if method == "lazyq":
        train_lazyq(path, seed=TRAIN_SEED, progress=None, **kw)
    else:
        kw = dict(kw)
        train_vqql(path, VqqlConfig.experiment(kw.pop("experiment"), **kw), TRAIN_SEED, progress=None)
    return path


def tune(workers: int) -> dict:
    from robot_agent.learning import train_lazyq

    with tempfile.TemporaryDirectory() as tmp:
        jobs = []
        for i in range(10):
            f = Path(tmp) / f"m{i}.npz"
            train_lazyq(f, seed=1000 + i, progress=None)
            jobs += [Job.of("lazyq", 1010 + i, {"neighbours": n}, f) for n in TUNE_N]
        scores = run_jobs(jobs, workers, lambda m: print(m, file=sys.stderr, flush=True), "tune: ")
    by_n = {str(n): interval(scores[k::len(TUNE_N)]) for k, n in enumerate(TUNE_N)}
    result = {"bench": "learning_tuning", "parameter": "lazyq neighbours n (matcher)",
              "memory_seeds": list(range(1000, 1010)), "scenario_seeds": list(range(1010, 1020)), "scores": by_n,
              "chosen": max(TUNE_N, key=lambda n: by_n[str(n)][0])}
    (RESULTS / "learning_tuning.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))
    return result


def main(argv=None) -> int:
    p = row_parser(__doc__.splitlines()[0], ROWS, str(RESULTS / "learning_eval"),
                   "path of learning_eval.json/.md (without the suffix)", "choose lazy Q's matcher n on tuning seeds")
    a = p.parse_args(argv)
    if a.render:
        Path(a.render).with_suffix(".md").write_text(markdown(json.loads(Path(a.render).read_text())))
        return 0
    if a.tune:
        tune(a.workers)
        return 0
    names, seeds = chosen(p, a, ROWS)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for n in names:
            pol = ROWS[n][1]
            if pol in TRAINED and pol not in files:
                files[pol] = train_option(pol, Path(tmp))
            elif pol is not None and pol not in files:
                files[pol] = POLICIES / pol
        jobs = [Job.of(ROWS[n][0], s, ROWS[n][2], files.get(ROWS[n][1], "")) for n in names for s in seeds]
        scores = run_jobs(jobs, a.workers, lambda m: print(m, file=sys.stderr, flush=True))
    rows = []
    base = None
    for i, n in enumerate(names):
        v = scores[i * len(seeds):(i + 1) * len(seeds)]
        mean, lo, hi = interval(v)
        pol = ROWS[n][1]
        rows.append({"name": n, "controller": ROWS[n][0], "params": ROWS[n][2], "about": ROWS[n][3],
                     "policy": (f"robot_agent/learning/policies/{pol}" if pol and pol.endswith(".npz")
                                else (f"trained here on seed {TRAIN_SEED}: {TRAINED[pol]}" if pol else "")),
                     **({"trained_on": TRAIN_SEEDS[ROWS[n][0]]} if ROWS[n][0] in TRAIN_SEEDS else {}),
                     "mean": mean, "ci95": [lo, hi], "scores": v, "paper": PAPER.get(n, "-")})
        if n == "a-cmommt":
            base = v
    if base is not None:
        for r in rows:
            if r["controller"] in LEARNED or (r["controller"] == "a-cmommt" and r["params"]):
                r["minus_a_cmommt"] = paired_difference(r["scores"], base)
    hand = [r for r in rows if r["controller"] == "a-cmommt" and r["params"]]
    for r in rows:
        if r["controller"] == "learned-forces" and hand:
            r["minus_hand_options"] = {h["name"]: paired_difference(r["scores"], h["scores"]) for h in hand}
    result = {"bench": "learning", "scenario": "deploy/scenarios/cmommt-paper.toml", "ticks": 1000, "seeds": seeds,
              "train_seed": TRAIN_SEED, "results": rows, "wall_seconds": round(time.perf_counter() - t0, 1),
              "workers": a.workers}
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    out.with_suffix(".md").write_text(markdown(result))
    print(json.dumps({"results": [{k: r[k] for k in ("name", "mean", "ci95")} for r in rows]}))
    return 0


def markdown(result: dict) -> str:
    s = result["seeds"]
    lines = [f"# Learned CMOMMT controllers (bench/learning.py)", "",
             f"Mean observed fraction (the paper's A / n), 1000 ticks, `{result['scenario']}` (the fixed parameters of "
             f"docs/parameters.md: the seed gives no speeds, motion model or noise; ours are fixed once). "
             f"**Evaluation seeds {s[0]}-{s[-1]}**; every lazy Q and VQQL policy was trained on tuning seed "
             f"{result['train_seed']}, learned-forces on tuning seeds 1000-1099, "
             f"and nothing was trained or tuned on evaluation seeds. Interval: 95 percent, Student t over seeds. "
             f"`vs a-cmommt`: the paired difference against the literal A-CMOMMT on the same seeds.", "",
             "| row | mean | 95% interval | vs a-cmommt (95% interval, seeds won) | paper | what it is |",
             "|---|---|---|---|---|---|"]
    for r in result["results"]:
        d = r.get("minus_a_cmommt")
        vs = f"{d['mean']:+.3f} ({d['ci95'][0]:+.3f} to {d['ci95'][1]:+.3f}, {d['wins']}/{len(s)})" if d else "-"
        lines.append(f"| {r['name']} | {r['mean']:.3f} | {r['ci95'][0]:.3f} - {r['ci95'][1]:.3f} | {vs} | "
                     f"{r['paper']} | {r['about']} |")
    beat = [r for r in result["results"] if r["controller"] in LEARNED and r.get("minus_a_cmommt")
            and r["minus_a_cmommt"]["ci95"][0] > 0]
    lines += [""]
    if beat:
        lines.append("Learned rows whose whole 95% interval of the paired difference lies above the literal "
                     "A-CMOMMT: " + ", ".join(r["name"] for r in beat) + ".")
    else:
        lines.append("No learned row beats the literal A-CMOMMT on these evaluation seeds: no paired-difference "
                     "interval lies wholly above 0.")
    if not any(r["controller"] in ("lazyq", "vqql") for r in beat):
        lines.append("\nNo lazy Q or VQQL row (the seed's learners) beats it. learned-forces is a learned "
                     "parameterisation of the seed's hand-designed A-CMOMMT, not one of the seed's learners.")
    for r in result["results"]:
        if r.get("minus_hand_options"):
            lines.append("")
        for h, d in r.get("minus_hand_options", {}).items():
            lines.append(f"- {r['name']} minus {h} (another point of the same family): {d['mean']:+.3f} "
                         f"({d['ci95'][0]:+.3f} to {d['ci95'][1]:+.3f}, {d['wins']}/{len(s)} seeds won).")
    names = [r["name"] for r in result["results"]]
    left_out = [n for n in ROWS if n not in names]
    if len(s) < 30 or left_out:
        lines += ["", f"Evaluation seeds {s[0]}-{s[-1]} of 1-30" + (f"; rows left out: {', '.join(left_out)}"
                                                                    if left_out else "")
                  + ". The full table (the default) is every row on `--seeds 30`."]
    flags = ("" if len(s) == 30 and s[0] == 1 else f" --seeds {len(s)}") + (f" --rows {','.join(names)}"
                                                                            if left_out else "")
    lines += ["", f"Wall time {result['wall_seconds']} s with {result['workers']} worker(s). Command: "
              f"`.venv/bin/python bench/learning.py --workers {result['workers']}{flags}`", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
