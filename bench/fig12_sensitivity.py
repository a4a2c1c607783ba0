"""Figure 12's verdict against what the seed leaves open: the time unit of the update and the trials (issue 29).

Figure 12's claim: VQQL experiment 2 "rises with the number of states". This trains experiment 2
(6 attributes, 10 robots, one shared table, eq. 4 reward; robot_agent/learning/_train.py's VqqlConfig)
at 256 and 2048 states over the open choices:
  unit    how a macro-action's duration tau is counted: "smdp-10" (the literal default: gamma ** tau,
          10 ticks of 0.1 s = 1 time unit), "smdp-1" (1 tick = 1 time unit), "one-step" (gamma once
          per macro-action, eq. 1 as printed);
  trials  1000 (Figure 12's) and 3000: snapshots of ONE training run to 3000 trials.
The literal setting is smdp-10 after 1000 trials. Per setting the verdict is 2048 against 256:
holds (2048 above), does not hold (2048 below) or undecided; with 3 or more training seeds by the
paired difference over the training-seed means, else by disjoint intervals over the missions.

Seeds: training on tuning seeds 1000 to 1000+K-1; training run i scored on tuning seeds
1050+P*i to 1050+P*i+P-1 (P per run). No evaluation seed (1-100) is used anywhere.

    nice -n 5 .venv/bin/python bench/fig12_sensitivity.py --seeds 2 --per 5 --workers 2

Cost (measured at nice 19 beside loaded runs, CPU time): the 2048-state GLA on 60000 vectors about
60 s, 2048-state learning 0.094 s per trial (283 s to 3000 trials), 256 states 14 s GLA and 0.01 s
per trial, a 1000-tick mission about 2 s. The codebook is designed once per (size, seed) and shared
by the three units (the same generator state the repo's trainer would continue from), so K = 2 is
about 2 x (60 + 14) + 6 x (283 + 30) + 120 missions x 2 s = about 38 CPU-minutes (about 20 minutes
wall on two workers); K = 3 about 57 CPU-minutes. The default K is 2.
``--quick``: 16 and 32 states, 16 and 32 trials, one 50-tick mission per run (seconds; a check, not a result).

Writes bench/results/fig12_sensitivity.{md,json,png} (``--out`` elsewhere); progress to stderr.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from deploy._figures_learning import Job, _map, _unvisited, run_jobs  # noqa: E402
from deploy._stats import MIN_FOR_INTERVAL, interval, paired_difference  # noqa: E402

RESULTS = REPO / "bench" / "results"
TUNING = range(1000, 1100)
MISSION_SEED_BASE = 1050  # training seeds 1000-1049, mission seeds 1050-1099: both tuning, never the same
UNITS = {"smdp-10": {"update": "smdp", "ticks_per_time_unit": 10.0},
         "smdp-1": {"update": "smdp", "ticks_per_time_unit": 1.0},
         "one-step": {"update": "one-step"}}
UNIT_TEXT = {"smdp-10": "10 ticks = 1 time unit (default)", "smdp-1": "1 tick = 1 time unit",
             "one-step": "one-step update (gamma once)"}
LITERAL = ("smdp-10", 1000)
BATCH = 8  # experiment 2's trials side by side: snapshots fall on multiples of it


class Refused(ValueError):
    """Arguments the study may not run with."""


@dataclass(frozen=True)
class Plan:
    levels: tuple[int, int]  # (small, large)
    lengths: tuple[int, ...]
    train_seeds: tuple[int, ...]
    per: int
    ticks: int
    samples: int
    workers: int

    @property
    def mission_seeds(self) -> list[list[int]]:
        return [[MISSION_SEED_BASE + self.per * i + k for k in range(self.per)] for i in range(len(self.train_seeds))]

    @property
    def literal(self) -> tuple[str, int]:
        return (LITERAL[0], LITERAL[1] if LITERAL[1] in self.lengths else self.lengths[0])


def ints(text: str, what: str) -> tuple[int, ...]:
    try:
        out = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise Refused(f"{what} {text!r}: comma-separated whole numbers") from None
    if not out or min(out) < 1:
        raise Refused(f"{what} {text!r}: positive whole numbers")
    return out


def plan_of(a: argparse.Namespace) -> Plan:
    if a.quick:
        a.levels, a.trials, a.ticks, a.samples, a.per = "16,32", "16,32", 50, 2000, 1
    levels, lengths = ints(a.levels, "--levels"), tuple(sorted(set(ints(a.trials, "--trials"))))
    if len(levels) != 2 or levels[0] >= levels[1]:
        raise Refused(f"--levels {a.levels!r}: two sizes, the smaller first (e.g. 256,2048)")
    if any(n % BATCH for n in lengths):
        raise Refused(f"--trials {a.trials!r}: multiples of {BATCH} (experiment 2 runs {BATCH} trials a round)")
    if not 2 <= a.seeds <= 50:
        raise Refused(f"--seeds {a.seeds}: 2 to 50 training runs (tuning seeds 1000-1049)")
    if a.per < 1 or MISSION_SEED_BASE + a.per * a.seeds > TUNING.stop:
        raise Refused(f"--per {a.per}: 1 to {(TUNING.stop - MISSION_SEED_BASE) // a.seeds} with --seeds "
                      f"{a.seeds} (mission seeds are tuning seeds 1050-1099)")
    if a.ticks < 1 or a.samples < levels[1] or a.workers < 1:
        raise Refused("--ticks and --workers must be positive and --samples at least the larger size")
    return Plan(levels, lengths, tuple(range(1000, 1000 + a.seeds)), a.per, a.ticks, a.samples, a.workers)


def config(levels: int, unit: str, trials: int, samples: int):
    from robot_agent.learning import VqqlConfig

    return VqqlConfig.experiment(2, levels=levels, trials=trials, samples=samples, **UNITS[unit])


def design(args: tuple) -> tuple[str, dict, float]:
    """Phase 1 of the repo's trainer for one (size, seed): the codebook, and the generator's state
    that learning continues from."""
    from robot_agent.learning import collect_vq_samples, design_codebook

    folder, levels, samples, seed = args
    cfg = config(levels, "smdp-10", 8, samples)  # the unit does not touch phase 1
    rng = np.random.default_rng(seed)
    gla = design_codebook(collect_vq_samples(cfg, rng), cfg.levels, theta=cfg.theta)
    path = Path(folder) / f"codebook-{levels}-{seed}.npy"
    np.save(path, gla.codebook)
    return str(path), copy.deepcopy(rng.bit_generator.state), float(gla.distortion)


def learn(args: tuple) -> list[str]:
    """Phase 2 for one (size, seed, unit), a policy written at each trial count: deploy/_figures_learning.py's
    _train_vqql_snapshots with the phase-1 result shared between the units."""
    from robot_agent.learning import learn_q, save_policy, training_scenario, vqql_params

    folder, levels, unit, lengths, samples, seed, (codebook_path, state, distortion) = args
    cfg = config(levels, unit, max(lengths), samples)
    codebook = np.load(codebook_path)
    rng = np.random.default_rng(seed)
    rng.bit_generator.state = state
    paths = {}

    def snap(done, q):
        if done in lengths:
            p = Path(folder) / f"vqql-{levels}-{seed}-{unit}-{done}.npz"
            save_policy(p, "vqql", dict(vqql_params(cfg), trials=done, distortion=distortion), seed=seed,
                        scenario=training_scenario(cfg.robots, cfg.targets, cfg.world),
                        codebook=codebook, q_values=q.values.copy(), visits=q.visits.astype(np.int32))
            paths[done] = str(p)

    learn_q(cfg, codebook, rng, None, snap)
    return [paths[n] for n in lengths]


def measure(plan: Plan, say) -> dict:
    """Per (unit, trials, size): the missions' scores, training run by training run, and unvisited states."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        pairs = [(n, s) for n in plan.levels[::-1] for s in plan.train_seeds]  # the large sizes first: the long jobs
        say(f"fig12 sensitivity: {len(pairs)} codebooks on tuning seeds {plan.train_seeds[0]}-{plan.train_seeds[-1]}")
        books = dict(zip(pairs, _map(design, [(tmp, n, plan.samples, s) for n, s in pairs], plan.workers)))
        say(f"fig12 sensitivity: codebooks in {time.perf_counter() - t0:.0f} s; training {len(pairs) * len(UNITS)} "
            f"runs to {max(plan.lengths)} trials")
        runs = [(n, u, s) for n, s in pairs for u in UNITS]
        trained = _map(learn, [(tmp, n, u, plan.lengths, plan.samples, s, books[(n, s)]) for n, u, s in runs],
                       plan.workers)
        say(f"fig12 sensitivity: trained in {time.perf_counter() - t0:.0f} s")
        files = {(u, L, n, s): f for (n, u, s), fs in zip(runs, trained) for L, f in zip(plan.lengths, fs)}
        cells = [(u, L, n) for u in UNITS for L in plan.lengths for n in plan.levels]
        jobs = [Job.of("vqql", m, {}, files[(u, L, n, s)], plan.ticks)
                for u, L, n in cells for s, ms in zip(plan.train_seeds, plan.mission_seeds) for m in ms]
        scores = run_jobs(jobs, plan.workers, say, "fig12 sensitivity: ")
        unvisited = {c: [_unvisited(files[(*c, s)]) for s in plan.train_seeds] for c in cells}
    block = len(plan.train_seeds) * plan.per
    return {c: {"scores": scores[j * block:(j + 1) * block], "unvisited": unvisited[c]} for j, c in enumerate(cells)}


def verdict(plan: Plan, small: list[float], large: list[float]) -> tuple[str, dict, str]:
    """2048 against 256: by the paired difference over training-seed means when there are enough of them,
    else by disjoint intervals over the missions (the repo's "above")."""
    per, k = plan.per, len(plan.train_seeds)
    means = [[float(np.mean(v[i * per:(i + 1) * per])) for i in range(k)] for v in (small, large)]
    if k >= MIN_FOR_INTERVAL:
        d = paired_difference(means[1], means[0])
        lo, hi = d["ci95"]
        how = f"paired over the {k} training-seed means"
    else:
        d = paired_difference(large, small)  # reported beside; the verdict is by the intervals
        _, s_lo, s_hi = interval(small)
        _, l_lo, l_hi = interval(large)
        lo, hi = l_lo - s_hi, l_hi - s_lo  # > 0 when apart with 2048 above, < 0 when apart below
        how = f"disjoint intervals over the {k * per} missions ({k} training seeds are too few to pair)"
    return ("holds" if lo > 0 else "does not hold" if hi < 0 else "undecided"), d, how


def compare(v: str, literal: str) -> str:
    """How a setting's verdict stands to the literal one's, as a phrase after "the rise with states"."""
    if v == literal:
        return f"{'stays undecided' if v == 'undecided' else v}, as in the literal setting"
    if {v, literal} == {"holds", "does not hold"}:
        return f"reverses ({literal} in the literal setting, {v} here)"
    return f"{'becomes undecided' if v == 'undecided' else v} here ({literal} in the literal setting)"


def summarise(plan: Plan, measured: dict) -> dict:
    small, large = plan.levels
    rows = []
    for u in UNITS:
        for L in plan.lengths:
            a, b = measured[(u, L, small)], measured[(u, L, large)]
            v, d, how = verdict(plan, a["scores"], b["scores"])
            rows.append({"unit": u, "trials": L, "literal": (u, L) == plan.literal, "verdict": v, "how": how,
                         "difference": d, **{str(n): _cell(plan, m) for n, m in ((small, a), (large, b))}})
    lit = next(r["verdict"] for r in rows if r["literal"])
    for r in rows:
        r["against_literal"] = "the literal setting" if r["literal"] else compare(r["verdict"], lit)
        r["reverses"] = {r["verdict"], lit} == {"holds", "does not hold"}
    return {"levels": list(plan.levels), "trials": list(plan.lengths), "training_seeds": list(plan.train_seeds),
            "mission_seeds": plan.mission_seeds, "ticks": plan.ticks, "samples": plan.samples,
            "evaluation_seeds_used": [], "literal_verdict": lit, "rows": rows}


def _cell(plan: Plan, m: dict) -> dict:
    per = plan.per
    means = [float(np.mean(m["scores"][i * per:(i + 1) * per])) for i in range(len(plan.train_seeds))]
    mean, lo, hi = interval(m["scores"])
    return {"mean": mean, "ci95": [lo, hi], "training_seed_means": means, "per_mission": m["scores"],
            "unvisited": m["unvisited"]}


def _mission_text(ms: list[list[int]]) -> str:
    p = len(ms[0])
    return (f"tuning seed {ms[0][0]}+i" if p == 1 else
            f"tuning seeds {ms[0][0]}+{p}i to {ms[0][-1]}+{p}i")


def markdown(result: dict) -> list[str]:
    small, large = (str(n) for n in result["levels"])
    ts, ms = result["training_seeds"], result["mission_seeds"]
    lines = [f"# Figure 12 sensitivity: {large} against {small} states over the time unit and the trials", "",
             f"Command: `{result['command']}` ({result['seconds']} s).", "",
             f"Seeds: training on **tuning seeds {ts[0]}-{ts[-1]}** ({len(ts)} runs per size and unit); training "
             f"run {ts[0]}+i scored on **{_mission_text(ms)}** "
             f"({ms[0][0]}-{ms[-1][-1]} in all). No evaluation seed (1-100) is used. VQQL experiment 2 with every "
             f"other default ({result['samples']} GLA vectors); {result['trials'][-1]} trials is a later snapshot of "
             f"the same training run. Missions: cmommt-paper, 10 robots, {result['ticks']} ticks. Intervals 95%, "
             f"Student t. Verdict of \"performance rises with the number of states\": holds ({large} above {small}), "
             "does not hold (below) or undecided; how it was decided is in the last column.", "",
             f"| unit | trials | {small} states | {large} states | {large} - {small} (paired, 95%) | "
             f"unvisited ({large}) | verdict | against the literal | decided by |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        a, b, d = r[small], r[large], r["difference"]
        lines.append(f"| {UNIT_TEXT[r['unit']]} | {r['trials']}{' (literal)' if r['literal'] else ''} | "
                     f"{a['mean']:.3f} ({a['ci95'][0]:.3f} to {a['ci95'][1]:.3f}) | {b['mean']:.3f} "
                     f"({b['ci95'][0]:.3f} to {b['ci95'][1]:.3f}) | {d['mean']:+.3f} ({d['ci95'][0]:+.3f} to "
                     f"{d['ci95'][1]:+.3f}), {d['wins']}/{d['seeds']} | {np.mean(b['unvisited']):.0f}/{large} | "
                     f"{r['verdict']} | {r['against_literal']} | {r['how']} |")
    lines.append("")
    for r in result["rows"]:
        if not r["literal"]:
            lines.append(f"- {UNIT_TEXT[r['unit']]}, {r['trials']} trials: the rise with states "
                         f"{r['against_literal']}.")
    rev = [f"{r['unit']}/{r['trials']}" for r in result["rows"] if r["reverses"]]
    lines += ["", f"Literal verdict: {result['literal_verdict']}. Settings that reverse it: "
              f"{', '.join(rev) or 'none'}.", "", "![plot](fig12_sensitivity.png)", ""]
    return lines


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    x = np.arange(len(rows))
    small, large = (str(n) for n in result["levels"])
    for off, n, colour in ((-0.15, small, "tab:blue"), (0.15, large, "tab:orange")):
        m = [r[n]["mean"] for r in rows]
        err = [[r[n]["mean"] - r[n]["ci95"][0] for r in rows], [r[n]["ci95"][1] - r[n]["mean"] for r in rows]]
        ax.errorbar(x + off, m, yerr=err, fmt="o", capsize=3, color=colour, label=f"{n} states")
    ax.set_xticks(x, [f"{r['unit']}\n{r['trials']}{' (literal)' if r['literal'] else ''}\n{r['verdict']}"
                      for r in rows], fontsize=7)
    ax.set_ylabel("mean observed fraction (95% interval over missions)")
    ax.set_ylim(0, 1)
    ts = result["training_seeds"]
    ax.set_title(f"Figure 12 sensitivity: time unit x trials, training tuning seeds {ts[0]}-{ts[-1]}", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=2, metavar="K", help="training runs: tuning seeds 1000 to 1000+K-1")
    p.add_argument("--per", type=int, default=5, metavar="P", help="mission seeds per training run (from 1050)")
    p.add_argument("--levels", default="256,2048", help="the two codebook sizes, smaller first")
    p.add_argument("--trials", default="1000,3000", help="trial counts: snapshots of one training run")
    p.add_argument("--ticks", type=int, default=1000, help="ticks per scored mission")
    p.add_argument("--samples", type=int, default=60000, help="GLA vectors (experiment 2's default)")
    p.add_argument("--quick", action="store_true", help="tiny sizes, trials and missions: a check, not a result")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default=str(RESULTS))
    args = sys.argv[1:] if argv is None else argv
    try:
        plan = plan_of(p.parse_args(args))
    except Refused as e:
        print(f"fig12_sensitivity: {e}", file=sys.stderr)
        return 2
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    t0 = time.perf_counter()
    result = summarise(plan, measure(plan, say))
    result["seconds"] = round(time.perf_counter() - t0, 1)
    result["command"] = " ".join(["nice -n 5 .venv/bin/python bench/fig12_sensitivity.py", *args])
    out = Path(p.parse_args(args).out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fig12_sensitivity.json").write_text(json.dumps(result, indent=1) + "\n")
    plot(result, out / "fig12_sensitivity.png")
    md = markdown(result)
    (out / "fig12_sensitivity.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
