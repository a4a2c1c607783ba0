"""Figures 5, 8, 10 and 12 of the seed (the learning results of sections 2.3-2.4).

Each ``make_figN(out, quick=, workers=, progress=)`` writes ``out/figN.png`` and
``out/figN.md`` (docs/FIGURES_INTERFACE: a table of ours beside the paper's,
the command, the seeds, and where we match). Everything is scored in-process
(deploy.sim.simulate: the world core and one RobotBrain per robot, the lockstep
delivery rule) on the fixed CMOMMT scenario of docs/parameters.md, cmommt-paper.toml.

Seeds: every policy is trained on tuning seeds (1000-1099); every score is on
evaluation seeds 1-30 (fewer with ``quick``), which nothing is trained or tuned on.
Runs of one figure go to a process pool when ``workers`` > 1.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from swarm_bus.runtime import process_pool

from ._figures_text import fig5_match, fig8_body, fig12_body, fmt
from ._stats import interval

REPO = Path(__file__).resolve().parent.parent
SCENARIO = REPO / "deploy" / "scenarios" / "cmommt-paper.toml"
EVAL_SEEDS = tuple(range(1, 31))
TUNING_SEEDS = tuple(range(1000, 1100))
Progress = Callable[[str], None]


# --- running many scored missions ------------------------------------------------
@dataclass(frozen=True)
class Job:
    """One scored mission: every robot of cmommt-paper runs ``controller``."""
    controller: str
    seed: int
    params: tuple = ()  # sorted (name, value) pairs of controller_params
    policy: str = ""
    ticks: int = 1000

    @staticmethod
    def of(controller: str, seed: int, params: dict | None = None, policy: str | Path = "", ticks: int = 1000):
        return Job(controller, int(seed), tuple(sorted((params or {}).items())), str(policy), int(ticks))


def paper_scenario(controller: str, params: dict | None = None, policy: str = "", ticks: int = 1000):
    from swarm_bus import parse_scenario

    raw = tomllib.loads(SCENARIO.read_text())
    raw["ticks"] = int(ticks)
    raw["name"] = f"cmommt-paper-{controller}"
    raw.setdefault("monitor", {})["plots"] = False
    for group in raw["robots"]:
        group["controller"] = controller
        group["policy"] = str(policy)
        group["controller_params"] = dict(params or {})
    return parse_scenario(raw, str(SCENARIO))


def score(job: Job) -> float:
    """The mission's mean observed fraction (the paper's A / n)."""
    from deploy.sim import simulate

    sc = paper_scenario(job.controller, dict(job.params), job.policy, job.ticks)
    return float(simulate(sc, job.seed, keep_truths=False).observed_fraction)


def _cache_key(job: Job) -> str:
    """The job with its policy file's content hash: a retrained file is a different job."""
    import hashlib

    digest = hashlib.sha256(Path(job.policy).read_bytes()).hexdigest()[:16] if job.policy else ""
    return json.dumps([job.controller, job.seed, list(map(list, job.params)), digest, job.ticks])


def _load_cache() -> tuple[Path | None, dict]:
    """SWARM_SCORE_CACHE=FILE: scores already measured (JSON lines), so one figure or bench
    reuses the identical missions of another (same controller, params, policy bytes, seed, ticks)."""
    name = os.environ.get("SWARM_SCORE_CACHE")
    if not name:
        return None, {}
    path = Path(name)
    cache = {}
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                k, v = json.loads(line)
                cache[k] = float(v)
            except (ValueError, TypeError):
                continue  # a line cut short by a kill: measured again
    return path, cache


def run_jobs(jobs: list[Job], workers: int = 1, progress: Progress | None = None, label: str = "") -> list[float]:
    """Scores of ``jobs`` in order; a process pool of ``workers`` when > 1."""
    path, cache = _load_cache()
    if path is None:
        return _run_jobs(jobs, workers, progress, label)
    keys = [_cache_key(j) for j in jobs]
    todo = [(j, k) for j, k in zip(jobs, keys) if k not in cache]
    with open(path, "a") as f:
        def record(i: int, v: float) -> None:  # appended as each finishes: a killed run loses little
            cache[todo[i][1]] = v
            f.write(json.dumps([todo[i][1], v]) + "\n")
            f.flush()

        _run_jobs([j for j, _ in todo], workers, progress, label, record)
    return [cache[k] for k in keys]


def _run_jobs(jobs: list[Job], workers: int, progress: Progress | None, label: str,
              record: Callable[[int, float], None] | None = None) -> list[float]:
    out: list[float] = []
    t0 = last = time.perf_counter()

    def tick(i: int) -> None:
        nonlocal last
        if progress and (time.perf_counter() - last > 5.0 or i == len(jobs)):
            last = time.perf_counter()
            progress(f"{label}{i}/{len(jobs)} runs ({time.perf_counter() - t0:.0f} s)")

    with process_pool(workers) as pool:
        for i, v in enumerate(pool.map(score, jobs, chunksize=1), 1):
            out.append(v)
            if record:
                record(i - 1, v)
            tick(i)
    return out


def _seeds(quick: bool, full: int = 30, small: int = 3) -> list[int]:
    return list(EVAL_SEEDS[: small if quick else full])


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _command(n: int, quick: bool) -> str:
    return f"swarm figures {n}" + (" --quick" if quick else "")


def _write_md(out: Path, n: int, title: str, quick: bool, body: list[str]) -> None:
    head = [f"# Figure {n}: {title}" + (" (quick)" if quick else ""), ""]
    if quick:
        head += ["**quick**: a small version (few seeds, short training); the committed full figure is "
                 "docs/figures/fig%d.md." % n, ""]
    (out / f"fig{n}.md").write_text("\n".join(head + body + ["", f"Command: `{_command(n, quick)}`", ""]))


def _map(fn, args: list, workers: int) -> list:
    """fn over args, in a process pool when workers > 1 (used for training jobs)."""
    with process_pool(min(workers, len(args))) as pool:
        return list(pool.map(fn, args, chunksize=1))


# --- Figure 5: pessimistic lazy Q against memory size ------------------------------
FIG5_SIZES = (100, 300, 500, 700, 900)


def _train_lazy(args: tuple) -> str:
    from robot_agent.learning import train_lazyq

    path, size, seed = args
    train_lazyq(path, memory_size=size, seed=seed, progress=None)
    return path


def make_fig5(out: Path, *, quick: bool = False, workers: int = 1, progress: Progress | None = None) -> None:
    """Lazy Q (seed defaults) for memories of 100-900 pairs beside random, local-blind and a-cmommt.

    Experiment i (10 per point, as in the seed): a memory explored with tuning seed 1000+i,
    scored on evaluation seeds 3i+1..3i+3, so the ten experiments cover seeds 1-30; a point's
    interval is over its ten experiment means. The three fixed policies: evaluation seeds 1-30."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sizes = (100, 500, 900) if quick else FIG5_SIZES
    experiments = 2 if quick else 10
    per_experiment = 1 if quick else 3
    ticks = 300 if quick else 1000
    base_seeds = _seeds(quick, 30, 2)
    say = progress or (lambda m: None)
    with tempfile.TemporaryDirectory() as tmp:
        train = [(str(Path(tmp) / f"m{size}-{i}.npz"), size, 1000 + i) for size in sizes for i in range(experiments)]
        say(f"fig5: exploring {len(train)} lazy memories (tuning seeds 1000-{999 + experiments})")
        _map(_train_lazy, train, workers)
        # experiment i = tuning seed 1000+i, scored on evaluation seeds i*per_experiment+1 onwards
        jobs = [Job.of("lazyq", (seed - 1000) * per_experiment + k + 1, {}, path, ticks)
                for path, size, seed in train for k in range(per_experiment)]
        refs = ("random", "local-blind", "a-cmommt")
        jobs += [Job.of(c, s, {}, "", ticks) for c in refs for s in base_seeds]
        scores = run_jobs(jobs, workers, say, "fig5: ")
    runs = experiments * per_experiment
    lazy = {size: [float(np.mean(scores[k * runs + e * per_experiment:k * runs + (e + 1) * per_experiment]))
                   for e in range(experiments)] for k, size in enumerate(sizes)}
    off = len(sizes) * runs
    ref = {c: scores[off + k * len(base_seeds): off + (k + 1) * len(base_seeds)] for k, c in enumerate(refs)}
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    m = [interval(lazy[s]) for s in sizes]
    ax.errorbar(sizes, [x[0] for x in m], yerr=[[x[0] - x[1] for x in m], [x[2] - x[0] for x in m]], marker="o",
                capsize=3, label="pessimistic lazy Q (ours)")
    for c, style in zip(refs, ("k:", "g--", "r-")):
        ax.axhline(interval(ref[c])[0], linestyle=style[1:], color=style[0], label=f"{c} (ours)")
    ax.axhline(0.50, color="tab:blue", alpha=0.3, linewidth=6, label="paper: lazy Q about 50%")
    ax.axhline(0.71, color="r", alpha=0.2, linewidth=6, label="paper: A-CMOMMT about 71%")
    ax.set_xlabel("lazy memory size (situation-action pairs)")
    ax.set_ylabel("mean fraction of targets observed")
    ax.set_ylim(0, 1)
    ax.set_title("Figure 5: pessimistic lazy Q-learning" + (" (quick)" if quick else ""))
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "fig5.png", dpi=110)
    plt.close(fig)
    rows = ["| policy | memory | ours: mean (95% interval) | runs | paper |", "|---|---|---|---|---|"]
    for s in sizes:
        rows.append(f"| lazy Q (seed defaults, n = 8) | {s} | {fmt(lazy[s])} | {experiments} x {per_experiment} | "
                    "about 50% |")
    paper_ref = {"random": "lowest (-)", "local-blind": "below lazy Q (-)", "a-cmommt": "about 71%"}
    for c in refs:
        rows.append(f"| {c} | - | {fmt(ref[c])} | {len(ref[c])} | {paper_ref[c]} |")
    body = [
        "Pessimistic lazy Q-learning against lazy memory size, 10 robots and 10 randomly moving targets, "
        f"{ticks} ticks, deploy/scenarios/cmommt-paper.toml (the fixed parameters of docs/parameters.md; "
        "the seed gives no speeds "
        "or motion model, ours are fixed once).", "",
        f"Seeds: {experiments} experiments per point (the seed: 10). The lazy memory of experiment i is explored "
        f"on **tuning seed 1000+i** (i = 0..{experiments - 1}), the "
        f"first N steps of one exploration run of one robot among 15-25 fixed targets; experiment i is scored on "
        + (f"**evaluation seeds {per_experiment}i+1 to {per_experiment}i+{per_experiment}**, so the "
           f"{experiments} experiments cover evaluation seeds 1-{runs} (`runs`: experiments x seeds each; "
           "a point's interval is over its experiment means)" if per_experiment > 1 else "**evaluation seed i+1**")
        + f". random, local-blind and a-cmommt: evaluation seeds {base_seeds[0]}-{base_seeds[-1]}. "
        "Intervals: 95%, Student t.", "", *rows, "",
        "Lazy Q here is the seed's algorithm with nothing added: one exploration run, U = +1/-1/0, the "
        "Pessimistic choice over the matcher's n = 8 nearest situations (the seed gives no n; 8 was fixed before "
        "measuring), ties to the nearest source situation, and the memory probed also when no target is in view. "
        "The options (pooled memory, wander when blind, mean-utility tie-break) are measured in "
        "bench/results/learning_eval.md.",
        fig5_match({size: interval(lazy[size])[0] for size in sizes}, {c: interval(ref[c])[0] for c in refs}),
    ]
    _write_md(out, 5, "pessimistic lazy Q-learning vs memory size", quick, body)


# --- Figure 8: GLA distortion against codebook size ---------------------------------
def make_fig8(out: Path, *, quick: bool = False, workers: int = 1, progress: Progress | None = None) -> None:
    """GLA with splitting on experiment 1's input (x, y of the furthest target in view),
    distortion on the training vectors and on test vectors from another seed."""
    from robot_agent.learning import VqqlConfig, design_codebook, nearest_code
    from robot_agent.learning import collect_vq_samples

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda m: None)
    levels = 256 if quick else 2048
    samples = 5000 if quick else 30000
    cfg = VqqlConfig.experiment(1, samples=samples)
    train = collect_vq_samples(cfg, np.random.default_rng(1000))
    test = collect_vq_samples(cfg, np.random.default_rng(1001))
    curve: list[tuple[int, float, float, float, float]] = []

    def stage(codebook):
        _, d_train = nearest_code(codebook, train)
        _, d_test = nearest_code(codebook, test)
        curve.append((len(codebook), float(d_train.mean()), float(d_test.mean()),
                      float(np.sqrt(d_train).mean()), float(np.sqrt(d_test).mean())))
        say(f"fig8: {len(codebook)} levels, distortion {curve[-1][1]:.0f}")

    design_codebook(train, levels, on_stage=stage)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    n = [c[0] for c in curve]
    ax.loglog(n, [c[1] for c in curve], "o-", label="training data: mean squared distance")
    ax.loglog(n, [c[2] for c in curve], "s--", label="test data: mean squared distance")
    ax.loglog(n, [c[3] for c in curve], "o-", alpha=0.6, label="training data: mean distance")
    ax.loglog(n, [c[4] for c in curve], "s--", alpha=0.6, label="test data: mean distance")
    ax.axhline(1000, color="grey", linestyle=":", label="paper: below 1000 from 256 states")
    ax.set_xscale("log", base=2)
    ax.set_xlabel("codebook size (states)")
    ax.set_ylabel("average distortion")
    ax.set_title("Figure 8: GLA distortion vs codebook size" + (" (quick)" if quick else ""))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig8.png", dpi=110)
    plt.close(fig)
    _write_md(out, 8, "GLA distortion vs codebook size", quick, fig8_body(curve, samples))


# --- VQQL training jobs (figures 10 and 12) ------------------------------------------
def _train_vqql_snapshots(args: tuple) -> list[str]:
    """Train one VQQL policy; write a policy file at each of ``lengths`` trials."""
    from robot_agent.learning import VqqlConfig, design_codebook, save_policy
    from robot_agent.learning import collect_vq_samples, learn_q, training_scenario, vqql_params

    folder, experiment, levels, lengths, overrides, seed = args
    cfg = VqqlConfig.experiment(experiment, levels=levels, trials=max(lengths), **overrides)
    rng = np.random.default_rng(seed)
    gla = design_codebook(collect_vq_samples(cfg, rng), cfg.levels, theta=cfg.theta)
    paths = {}

    def snap(done, q):
        if done in lengths:
            p = Path(folder) / f"vqql-e{experiment}-{levels}-{done}.npz"
            save_policy(p, "vqql", dict(vqql_params(cfg), trials=done, distortion=gla.distortion), seed=seed,
                        scenario=training_scenario(cfg.robots, cfg.targets, cfg.world),
                        codebook=gla.codebook, q_values=q.values.copy(), visits=q.visits.astype(np.int32))
            paths[done] = str(p)

    learn_q(cfg, gla.codebook, rng, None, snap)
    return [paths[n] for n in lengths]


def _unvisited(path: str) -> int:
    from robot_agent.learning import load_policy

    _, arrays = load_policy(path, "vqql")
    return int((arrays["visits"].sum(axis=1) == 0).sum())


FIG10_LEVELS = (16, 64, 256, 1024)
FIG10_LENGTHS = (100, 300, 1000)


def make_fig10(out: Path, *, quick: bool = False, workers: int = 1, progress: Progress | None = None) -> None:
    """VQQL experiment 1 (2 attributes, 1 learning robot, 10 targets) for codebook sizes x learning lengths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda m: None)
    levels = (16, 64) if quick else FIG10_LEVELS
    lengths = (100, 500) if quick else FIG10_LENGTHS
    seeds = _seeds(quick, 30, 2)
    ticks = 300 if quick else 1000
    overrides = {"batch": 20} | ({"samples": 5000} if quick else {})
    with tempfile.TemporaryDirectory() as tmp:
        say(f"fig10: training {len(levels)} codebooks on tuning seed 1000")
        files = _map(_train_vqql_snapshots, [(tmp, 1, n, lengths, overrides, 1000) for n in levels], workers)
        unvisited = {(n, L): _unvisited(f) for n, fs in zip(levels, files) for L, f in zip(lengths, fs)}
        jobs = [Job.of("vqql", s, {}, f, ticks) for fs in files for f in fs for s in seeds]
        scores = run_jobs(jobs, workers, say, "fig10: ")
    k = len(seeds)
    table = {}
    i = 0
    for n in levels:
        for L in lengths:
            table[(n, L)] = scores[i * k:(i + 1) * k]
            i += 1
    _plot_fig10(out / "fig10.png", table, levels, lengths, quick)
    rows = ["| states | trials | ours: mean (95% interval) | unvisited states | paper |", "|---|---|---|---|---|"]
    for (n, L), v in table.items():
        rows.append(f"| {n} | {L} | {fmt(v)} | {unvisited[(n, L)]}/{n} | {_fig10_paper(n, L)} |")
    best = max(table, key=lambda key: interval(table[key])[0])
    last = {n: interval(table[(n, lengths[-1])])[0] for n in levels}
    first = {n: interval(table[(n, lengths[0])])[0] for n in levels}
    small = [n for n in levels if n <= 64]
    big = [n for n in levels if n >= 1024]
    trend = ", ".join(f"{n}: {first[n]:.3f} -> {last[n]:.3f}" for n in levels)
    half = float(np.median([(interval(v)[2] - interval(v)[1]) / 2 for v in table.values()]))
    match = []
    if small and big:
        if max(last[n] for n in big) < min(last[n] for n in small):
            match.append(f"as in the seed, {big[0]} states end below the small codebooks after {lengths[-1]} trials")
        else:
            match.append(f"unlike the seed, {big[0]} states are not behind the small codebooks after "
                         f"{lengths[-1]} trials")
    near = [n for n in levels if abs(last[n] - 0.59) <= 0.05]
    match.append(("within 5 points of the seed's 59% after the longest learning: " + ", ".join(map(str, near))
                  + " states") if near else "no codebook reaches within 5 points of the seed's 59%")
    body = [
        "VQQL experiment 1: state = (x, y) of the furthest target in view (mask (1000, 1000)), eight compass "
        "macro-actions, one learning robot among 10 targets, trials of 100 ticks, delayed reward = targets in "
        "view at the trial's end, -1 and motionless when all are lost, alpha 0.05, gamma 0.6, epsilon 0.1, "
        "the semi-Markov update (gamma ** duration, duration in run-clock seconds: 10 ticks of 0.1 s = 1). "
        f"Tested with 10 robots, {ticks} ticks, deploy/scenarios/cmommt-paper.toml. Unvisited states act "
        "randomly (docs/controllers.md).", "",
        f"Seeds: every codebook and Q table trained on **tuning seed 1000** (20 trials side by side per round); "
        f"each cell scored on **evaluation seeds {seeds[0]}-{seeds[-1]}** ({len(seeds)} runs per cell). "
        "Intervals: 95%, Student t.", "",
        *rows, "",
        f"From the shortest to the longest learning: {trend}. Best cell: {best[0]} states after {best[1]} trials, "
        f"{interval(table[best])[0]:.3f}.",
        "Where we match and where not: " + "; ".join(match) + f". The median half-width of a cell's 95% "
        f"interval is {half:.3f}: differences smaller than that are within the noise.",
    ]
    _write_md(out, 10, "VQQL experiment 1, codebook sizes x learning lengths", quick, body)


def _plot_fig10(path: Path, table: dict, levels, lengths, quick: bool) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for n in levels:
        m = [interval(table[(n, L)]) for L in lengths]
        ax.errorbar(lengths, [x[0] for x in m], yerr=[[x[0] - x[1] for x in m], [x[2] - x[0] for x in m]],
                    marker="o", capsize=3, label=f"{n} states (ours)")
    ax.axhline(0.59, color="grey", alpha=0.3, linewidth=6, label="paper: about 59%")
    ax.set_xlabel("learning trials (100 ticks each)")
    ax.set_ylabel("mean fraction of targets observed")
    ax.set_ylim(0, 1)
    ax.set_title("Figure 10: VQQL experiment 1" + (" (quick)" if quick else ""))
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig10_paper(n: int, L: int) -> str:
    """The seed's figure 10 read at n states after L trials."""
    if n <= 64:
        return "about 59%" if L >= 150 else "-"
    if n == 256:
        return "about 59%" if L >= 200 else "-"
    return "below 59%"


# --- Figure 12: VQQL experiment 2 ----------------------------------------------------
FIG12_LEVELS = (64, 256, 1024, 2048)
FIG12_PAPER = {64: "about 40%", 256: "about 50%", 1024: "about 60%", 2048: "about 65%"}


FIG12_TRAINING_SEEDS = tuple(range(1000, 1005))  # five training runs per size: their spread is in the interval
FIG12_LENGTHS = (1000, 3000, 10000)  # trials; the longer lengths are snapshots of the same training runs


def make_fig12(out: Path, *, quick: bool = False, workers: int = 1, progress: Progress | None = None) -> None:
    """VQQL experiment 2 (6 attributes, 10 robots, one table, eq. 4 reward) for 64-2048 states, each size
    trained on FIG12_TRAINING_SEEDS; training run i is scored on its share of seeds 1-30 (6 each), and a
    row's interval is over the per-run means (training and evaluation noise). FIG12_LENGTHS: trial counts."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda m: None)
    levels = (64, 256) if quick else FIG12_LEVELS
    train_seeds = (1000, 1001) if quick else tuple(FIG12_TRAINING_SEEDS)
    if not set(train_seeds) <= set(TUNING_SEEDS):
        raise ValueError(f"training seeds {train_seeds}: must be tuning seeds 1000-1099")
    lengths = (48,) if quick else tuple(sorted(FIG12_LENGTHS))
    seeds = _seeds(quick, 30, 2 * len(train_seeds))
    per = len(seeds) // len(train_seeds)  # evaluation seeds per training run
    ticks = 200 if quick else 1000
    overrides = {"samples": 4000} if quick else {}
    shipped = REPO / "robot_agent" / "learning" / "policies" / "vqql-6attr-2048.npz"
    reuse = lengths == (1000,) and _is_default_exp2(shipped)  # the shipped policy is training seed 1000's
    with tempfile.TemporaryDirectory() as tmp:
        todo = [(n, t) for n in levels for t in train_seeds if not (reuse and n == 2048 and t == 1000)]
        say(f"fig12: training {len(todo)} codebooks on tuning seeds {train_seeds[0]}-{train_seeds[-1]}"
            + (" (the shipped 2048-state policy is seed 1000's)" if reuse else ""))
        args = [(str(Path(tmp) / f"t{t}"), 2, n, lengths, overrides, t) for n, t in todo]
        for a in args:
            Path(a[0]).mkdir(exist_ok=True)
        trained = _map(_train_vqql_snapshots, args, workers)
        files = {(n, t, L): f for (n, t), fs in zip(todo, trained) for L, f in zip(lengths, fs)}
        if reuse and 2048 in levels:
            files[(2048, 1000, 1000)] = str(shipped)
        unvisited = {k: _unvisited(f) for k, f in files.items()}
        cells = [(n, L) for L in lengths for n in levels]
        jobs = [Job.of("vqql", seeds[i * per + k], {}, files[(n, t, L)], ticks)
                for n, L in cells for i, t in enumerate(train_seeds) for k in range(per)]
        exp1 = REPO / "robot_agent" / "learning" / "policies" / "vqql-2attr-16.npz"
        jobs += [Job.of("vqql", s, {}, exp1, ticks) for s in seeds]  # experiment 1's shipped 16 states
        scores = run_jobs(jobs, workers, say, "fig12: ")
    block = len(train_seeds) * per
    # a cell's values: one mean per training seed (each over its `per` evaluation seeds)
    runs = {c: scores[j * block:(j + 1) * block] for j, c in enumerate(cells)}
    cell_means = {c: [float(np.mean(v[i * per:(i + 1) * per])) for i in range(len(train_seeds))] for c, v in runs.items()}
    exp1 = scores[len(cells) * block:]
    unv = {c: float(np.mean([unvisited[(c[0], t, c[1])] for t in train_seeds])) for c in cells}
    data = dict(levels=list(levels), lengths=list(lengths), exp1=exp1, train_seeds=list(train_seeds),
                seeds=list(seeds), per=per, ticks=ticks,
                cell_means={f"{n}/{L}": v for (n, L), v in cell_means.items()},
                unvisited={f"{n}/{L}": v for (n, L), v in unv.items()})
    # what the writer reads, so fig12.md and fig12.png can be redrawn without training again
    (out / "fig12.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    _write_fig12(out, quick, **fig12_inputs(data))


def fig12_inputs(data: dict) -> dict:
    """_write_fig12's keyword arguments from fig12.json's content."""
    def cell(key: str) -> tuple[int, int]:
        n, L = key.split("/")
        return int(n), int(L)

    return dict(levels=tuple(data["levels"]), lengths=tuple(data["lengths"]), exp1=list(data["exp1"]),
                cell_means={cell(k): list(v) for k, v in data["cell_means"].items()},
                unv={cell(k): float(v) for k, v in data["unvisited"].items()},
                train_seeds=tuple(data["train_seeds"]), seeds=list(data["seeds"]), per=int(data["per"]),
                ticks=int(data["ticks"]))


def _write_fig12(out: Path, quick: bool, *, levels, lengths, cell_means: dict, unv: dict, exp1: list,
                 train_seeds, seeds: list[int], per: int, ticks: int) -> None:
    """fig12.md (deploy/_figures_text.fig12_body) and its plot, from the per-training-run means."""
    _plot_fig12(out / "fig12.png", cell_means, exp1, levels, lengths, quick)
    body = fig12_body(levels=levels, lengths=lengths, cell_means=cell_means, unv=unv, exp1=exp1,
                      train_seeds=train_seeds, seeds=seeds, per=per, ticks=ticks, paper=FIG12_PAPER)
    _write_md(out, 12, "VQQL experiment 2, 64-2048 states", quick, body)


def _plot_fig12(path: Path, cell_means: dict, exp1: list, levels, lengths, quick: bool) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    x = np.arange(len(levels))
    width = 0.8 / (len(lengths) + 1)
    for k, L in enumerate(lengths):
        m = [interval(cell_means[(n, L)]) for n in levels]
        ax.bar(x + (k - len(lengths) / 2) * width, [v[0] for v in m], width,
               yerr=[[v[0] - v[1] for v in m], [v[2] - v[0] for v in m]], capsize=2, label=f"ours, {L} trials")
    ax.bar(x + (len(lengths) / 2) * width, [float(FIG12_PAPER[n].split()[1].rstrip("%")) / 100 for n in levels],
           width, color="tab:red", alpha=0.5, label="paper (read from the text)")
    ax.axhline(interval(exp1)[0], color="k", linestyle="--", label="ours: experiment 1, 16 states")
    ax.set_xticks(x, [str(n) for n in levels])
    ax.set_xlabel("codebook size (states)")
    ax.set_ylabel("mean fraction of targets observed")
    ax.set_ylim(0, 1)
    ax.set_title("Figure 12: VQQL experiment 2, 95 % intervals over the training runs' means"
                 + (" (quick)" if quick else ""), fontsize=10)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _is_default_exp2(path: Path) -> bool:
    """True when ``path`` holds experiment 2 trained with every default on seed 1000 (it can stand in)."""
    from robot_agent.learning import VqqlConfig
    from robot_agent.learning import read_header
    from robot_agent.learning import vqql_params

    if not path.is_file():
        return False
    h = read_header(path)
    want = vqql_params(VqqlConfig.experiment(2))
    return h.get("seed") == 1000 and all(h.get("params", {}).get(k) == v for k, v in want.items())
