"""`swarm train lazyq|vqql|forces ...` and `swarm train show FILE`: the one training CLI.

`swarm train` (deploy/_train.py) and `python -m robot_agent.learning` are both this
module, so the learning package can be trained without the deploy tools.

    swarm train lazyq --out lazyq.npz [--seed 1000] [--memory-size 900] [--neighbours 8] ...
    swarm train vqql --out v.npz [--experiment 1|2] [--levels N] [--trials N] [--seed 1000] ...
    swarm train forces --out f.npz [--generations 16] [--population 16] [--workers 2] [--seed 1000] ...
    swarm train show FILE          # the policy's header; exit 2 if it is not a readable policy

The defaults are the seed's (docs/controllers.md); every addition beyond it
is a flag, off by default. Training seeds should be tuning seeds (1000-1099):
evaluation seeds 1-30 are for scoring only (``forces`` refuses them: its fitness
and validation seeds must lie in 1000-1099). The policy file's header names the
method, every parameter, the seed and the training world.

``forces`` is not one of the seed's learners: a cross-entropy policy search over
A-CMOMMT's own force-field parameters (deploy/_policy_search.py),
run by the ``learned-forces`` controller. Each candidate is scored by the real
in-process mission (deploy.sim), so it needs the deploy package and takes minutes.

Exit codes: 0 written, 2 bad arguments or a bad policy file (nothing written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="swarm train", description="Train a learned CMOMMT policy (seed 2.3, 2.4).")
    sub = p.add_subparsers(dest="method", metavar="METHOD", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--out", required=True, help="policy file to write (.npz)")
    common.add_argument("--seed", type=int, default=1000, help="training seed (default 1000, a tuning seed)")
    common.add_argument("--no-progress", action="store_true", help="no progress bar")

    lz = sub.add_parser("lazyq", parents=[common], help="pessimistic lazy Q-learning: one exploration run")
    lz.add_argument("--memory-size", type=int, default=900, help="situation-action pairs (seed: 100-900)")
    lz.add_argument("--neighbours", type=int, default=None, help="n, the matcher's similar situations (default 8)")
    lz.add_argument("--bound-neighbours", type=int, help="size of the set a lower bound is taken over (default n)")
    lz.add_argument("--targets", default="15-25", help="fixed targets during exploration, LO-HI (seed: 15-25)")
    lz.add_argument("--change-probability", type=float, default=0.05, help="chance per tick of a new random action")
    lz.add_argument("--tie-break", choices=("nearest", "mean"), default="nearest",
                    help="equal lower bounds: nearest source situation (default) or the mean-utility option")
    lz.add_argument("--utility", choices=("reinforcement", "return"), default="reinforcement",
                    help="U = the seed's +1/-1/0 (default), or the discounted-utility option")
    lz.add_argument("--runs", type=int, default=1, help="option: pool this many exploration runs (default 1)")
    lz.add_argument("--run-ticks", type=int, default=None, help="option: ticks per pooled run")
    lz.add_argument("--event-share", type=float, default=None,
                    help="option: oversample gains and losses, up to this share of the memory each")

    vq = sub.add_parser("vqql", parents=[common], help="VQQL: GLA codebook, then semi-Markov Q-learning")
    vq.add_argument("--experiment", type=int, choices=(1, 2), default=1,
                    help="1 = 2 attributes, 1 robot; 2 = 6 attributes, 10 robots, eq. 4 reward")
    vq.add_argument("--levels", type=int, help="codebook size (default 16 / 2048)")
    vq.add_argument("--trials", type=int, help="learning trials of 100 ticks (default 1000)")
    vq.add_argument("--batch", type=int, help="worlds run side by side on one table")
    vq.add_argument("--samples", type=int, help="GLA training vectors")
    vq.add_argument("--epsilon", type=float, help="exploration probability (default 0.1)")
    vq.add_argument("--alpha", type=float, help="learning rate (seed: 0.05)")
    vq.add_argument("--gamma", type=float, help="discount (seed: 0.6)")
    vq.add_argument("--update", choices=("smdp", "one-step"), help="smdp (default): gamma**duration; one-step: option")
    vq.add_argument("--ticks-per-time-unit", type=float, help="ticks per unit of macro-action duration (default 10 = 1 s)")
    vq.add_argument("--start-in-view", action="store_true", help="option: a 1-robot trial starts with a target in view")

    fo = sub.add_parser("forces", parents=[common],
                        help="cross-entropy search over A-CMOMMT's force-field parameters (learned-forces)")
    fo.add_argument("--generations", type=int, default=16, help="generations (default 16)")
    fo.add_argument("--population", type=int, default=16, help="candidates per generation, the mean included")
    fo.add_argument("--elite", type=int, default=4, help="best candidates that move the distribution (default 4)")
    fo.add_argument("--seeds-per-generation", type=int, default=6,
                    help="fresh fitness seeds per generation, shared by its candidates (default 6)")
    fo.add_argument("--fitness-seeds", default="1000-1079", help="tuning seeds fitness is drawn from, LO-HI")
    fo.add_argument("--validation-seeds", default="1080-1099", help="held-out tuning seeds of the final check")
    fo.add_argument("--sigma", type=float, default=0.15, help="initial spread in unit-cube coordinates")
    fo.add_argument("--ticks", type=int, default=1000, help="ticks per scored mission (default 1000)")
    fo.add_argument("--workers", type=int, default=2, help="process pool size for the scored missions")

    sh = sub.add_parser("show", help="print a policy file's header (exit 2 if it is not a valid policy)")
    sh.add_argument("file")
    sh.add_argument("--method", dest="require", choices=("lazyq", "vqql", "forces"), help="also require this method")
    return p


class _Bar:
    """A rich progress bar, or nothing with --no-progress."""

    def __init__(self, enabled: bool, description: str, total: int):
        self.progress = None
        if enabled:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), TextColumn("{task.fields[note]}"), transient=False)
            self.progress.start()
            self.task = self.progress.add_task(description, total=total, note="")

    def update(self, completed: int | None = None, note: str | None = None) -> None:
        if self.progress is not None:
            kw = {} if completed is None else {"completed": completed}
            self.progress.update(self.task, **kw, **({} if note is None else {"note": note}))

    def close(self) -> None:
        if self.progress is not None:
            self.progress.stop()


def _targets(text: str, flag: str = "--targets", example: str = "15-25") -> tuple[int, int]:
    lo, _, hi = text.partition("-")
    try:
        a, b = int(lo), int(hi or lo)
    except ValueError:
        raise ValueError(f"{flag} {text!r}: expected LO-HI, e.g. {example}") from None
    if not 1 <= a <= b:
        raise ValueError(f"{flag} {text!r}: expected 1 <= LO <= HI")
    return a, b


def _train_forces(a, out: Path, search) -> dict:
    """`search`: deploy/_policy_search.py (it scores candidates with the in-process swarm, deploy.sim,
    which sits above this package); None when called as ``python -m robot_agent.learning``."""
    if search is None:
        raise ValueError("forces: run it as `swarm train forces` (its candidates are scored by the in-process "
                         "swarm, which is deploy's)")
    SearchConfig, train_forces = search.SearchConfig, search.train_forces
    cfg = SearchConfig(generations=a.generations, population=a.population, elite=a.elite,
                       seeds_per_generation=a.seeds_per_generation,
                       fitness_seeds=_targets(a.fitness_seeds, "--fitness-seeds", "1000-1079"),
                       validation_seeds=_targets(a.validation_seeds, "--validation-seeds", "1080-1099"),
                       sigma=a.sigma, ticks=a.ticks, workers=a.workers)
    cfg.check()  # bad arguments before any run
    bar = _Bar(not a.no_progress, "forces generations", cfg.generations)
    done = 0

    def progress(line: str) -> None:
        nonlocal done
        if a.no_progress:
            print(line, file=sys.stderr, flush=True)
            return
        done += line.startswith("forces: generation")
        bar.update(done, note=line.split(": ", 1)[-1][:90])

    try:
        return train_forces(out, cfg, a.seed, progress=progress)
    finally:
        bar.close()


def run(argv: list[str], forces_search=None) -> int:
    a = build_parser().parse_args(argv)
    from ._policy import PolicyError, load_policy, read_header
    from ._train import VqqlConfig, train_lazyq, train_vqql

    try:
        if a.method == "show":
            header = read_header(a.file)
            load_policy(a.file, a.require or str(header.get("kind")))
            print(json.dumps(header, indent=1, sort_keys=True))
            return 0
        out = Path(a.out)
        if a.method == "lazyq":
            if a.memory_size < 1:
                raise ValueError(f"--memory-size {a.memory_size}: must be 1 or more")
            bar = _Bar(not a.no_progress, "lazyq exploration", 1)
            try:
                kw = {} if a.neighbours is None else {"neighbours": a.neighbours}
                info = train_lazyq(out, a.memory_size, a.seed, runs=a.runs, run_ticks=a.run_ticks,
                                   event_share=a.event_share, utility=a.utility, bound_neighbours=a.bound_neighbours,
                                   tie_break=a.tie_break, targets=_targets(a.targets),
                                   change_probability=a.change_probability,
                                   progress=lambda m: bar.update(note=m), **kw)
                bar.update(1)
            finally:
                bar.close()
        elif a.method == "forces":
            info = _train_forces(a, out, forces_search)
        else:
            cfg = VqqlConfig.experiment(a.experiment, levels=a.levels, trials=a.trials, batch=a.batch,
                                        samples=a.samples, epsilon=a.epsilon, alpha=a.alpha, gamma=a.gamma,
                                        update=a.update, ticks_per_time_unit=a.ticks_per_time_unit,
                                        start_in_view=a.start_in_view or None)
            total = -(-cfg.trials // cfg.batch) * cfg.batch
            bar = _Bar(not a.no_progress, f"vqql experiment {a.experiment} trials", total)
            try:
                bar.update(note="collecting vectors and designing the codebook (GLA)")
                info = train_vqql(out, cfg, a.seed, progress=lambda m: bar.update(note=m[:70]),
                                  after_round=lambda done, q: bar.update(done))
            finally:
                bar.close()
    except PolicyError as e:
        print(f"swarm train: bad policy file: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"swarm train: {e}", file=sys.stderr)
        return 2
    print(json.dumps(info))
    return 0


def main(argv: list[str] | None = None, forces_search=None) -> int:
    """deploy/_train.py calls main(argv, its policy search); ``python -m robot_agent.learning`` calls
    it with sys.argv, where a leading ``train`` (the older spelling) is accepted."""
    argv = sys.argv[1:] if argv is None else list(argv)
    return run(argv[1:] if argv[:1] == ["train"] else argv, forces_search)
