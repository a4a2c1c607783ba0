"""`swarm figures`: the seed's figures, each by one command, and Figures 3 and 14 themselves.

The registry maps a figure number to a lazily imported target
("module:function"; the list is in docs/figures/README.md), so a module that is not
there yet only makes its figure "not available". Every target writes
``out/figN.png`` and ``out/figN.md`` and has the signature::

    make_figN(out: Path, *, quick: bool = False, workers: int = 1,
              progress: Callable[[str], None] | None = None) -> None

Figures 3 and 14 run their cells through the sweep engine (deploy/_sweep.py),
so they are ``deploy.sim.simulate`` runs like every other number of the project.
"""

from __future__ import annotations

import importlib
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

REGISTRY: dict[int, str] = {
    3: "deploy._figures:make_fig3",
    5: "deploy._figures_learning:make_fig5",
    8: "deploy._figures_learning:make_fig8",
    10: "deploy._figures_learning:make_fig10",
    12: "deploy._figures_learning:make_fig12",
    14: "deploy._figures_approaches:make_fig14",
    21: "deploy._figures_boxpush:make_fig21",
    23: "deploy._figures_boxpush:make_fig23",
}
TITLES = {
    3: "A-CMOMMT, Local, Random and Fixed over the ratio n/m of targets to robots (random and linear targets)",
    5: "Pessimistic lazy Q-learning against lazy memory size",
    8: "GLA distortion against codebook size (training and test data)",
    10: "VQQL experiment 1: codebook sizes x learning lengths",
    12: "VQQL experiment 2: 64, 256, 1024 and 2048 states",
    14: "Every CMOMMT approach side by side",
    21: "Box pushing, experiment 1: motivation trace (and its learning twin)",
    23: "Box pushing, experiment 2: motivation trace (and its learning twin)",
}
DEFAULT_OUT = Path("docs/figures")
QUICK_OUT = Path("runs/figures-quick")  # --quick without --out: never over the committed figures
EVALUATION_SEEDS = list(range(1, 31))  # docs/parameters.md: report on seeds 1-30, never tuned on
MAX_EVALUATION_SEEDS = 100  # --seeds up to 100: where a paired difference must decide a claim (docs/parameters.md)
BASE_SCENARIO = "cmommt-paper"  # the fixed CMOMMT parameters (docs/parameters.md)

Progress = Callable[[str], None]


class FigureError(ValueError):
    pass


def resolve_target(number: int) -> Callable:
    """The figure's function; FigureError saying why it is not available."""
    module_name, _, attr = REGISTRY[number].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as e:
        if e.name and (module_name == e.name or module_name.startswith(e.name + ".")):
            raise FigureError(f"figure {number} is not available: module {module_name} is not there "
                              f"(not built yet)") from None
        raise FigureError(f"figure {number} is not available: importing {module_name} failed: {e}") from None
    except Exception as e:  # noqa: BLE001 - a broken module makes its figure unavailable, named
        raise FigureError(f"figure {number} is not available: importing {module_name} failed: "
                          f"{type(e).__name__}: {e}") from None
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise FigureError(f"figure {number} is not available: {module_name} has no function {attr}")
    return fn


def availability() -> dict[int, str | None]:
    """Figure -> None when available, else the reason."""
    out = {}
    for n in REGISTRY:
        try:
            resolve_target(n)
            out[n] = None
        except FigureError as e:
            out[n] = str(e)
    return out


def figures_main(numbers: list[str], *, list_only: bool = False, quick: bool = False, out: str | None = None,
                 workers: int | None = None, seeds: int | None = None) -> int:
    from rich.console import Console

    console = Console(stderr=True)
    allowed = ", ".join(str(n) for n in REGISTRY)
    if list_only:
        for n, why in availability().items():
            state = "available" if why is None else f"not available ({why.split(': ', 1)[-1]})"
            print(f"{n:>3}  {REGISTRY[n]:<40} {state}\n     {TITLES[n]}")
        return 0
    wanted: list[int] = []
    for text in numbers:
        try:
            n = int(text)
        except ValueError:
            n = -1
        if n not in REGISTRY:
            print(f"swarm figures: no figure {text!r}; allowed: {allowed}", file=sys.stderr)
            return 2
        if n not in wanted:
            wanted.append(n)
    if workers is not None and workers < 1:
        print(f"swarm figures: --workers {workers}: must be 1 or more", file=sys.stderr)
        return 2
    if seeds is not None and not 1 <= seeds <= MAX_EVALUATION_SEEDS:
        print(f"swarm figures: --seeds {seeds}: must be 1 to {MAX_EVALUATION_SEEDS} (the evaluation seeds)",
              file=sys.stderr)
        return 2
    targets: dict[int, Callable] = {}
    if wanted:
        for n in wanted:
            try:
                targets[n] = resolve_target(n)
            except FigureError as e:
                print(f"swarm figures: {e}", file=sys.stderr)
                return 2
    else:
        for n, why in availability().items():
            if why is None:
                targets[n] = resolve_target(n)
            else:
                console.print(f"skipping: {why}")
    if seeds is not None:
        import inspect

        for n, fn in targets.items():
            if "seeds" not in inspect.signature(fn).parameters:
                print(f"swarm figures: figure {n} does not take --seeds", file=sys.stderr)
                return 2
    out_dir = Path(out) if out else (QUICK_OUT if quick else DEFAULT_OUT)
    out_dir.mkdir(parents=True, exist_ok=True)
    if quick and not out:
        console.print(f"--quick: writing to {out_dir} (docs/figures keeps the full figures; --out DIR to choose)")
    n_workers = workers or os.cpu_count() or 1
    for n, fn in targets.items():
        t0 = time.monotonic()
        console.print(f"[bold]figure {n}[/bold]{' (quick)' if quick else ''}: {TITLES[n]}")
        kw = {} if seeds is None else {"seeds": list(range(1, seeds + 1))}
        fn(out_dir, quick=quick, workers=n_workers, progress=lambda line, _n=n: console.print(f"  fig{_n}: {line}"),
           **kw)
        console.print(f"  wrote {out_dir / f'fig{n}.png'} and {out_dir / f'fig{n}.md'} "
                      f"({time.monotonic() - t0:.0f} s)")
    from ._claims import write_claims

    # from every figure file in the folder, the ones just made and those already there
    console.print(f"  wrote {write_claims(out_dir)} (the seed's claims beside ours)")
    return 0


# --- the sweeps behind Figures 3 and 14 --------------------------------------------
def command(number: int, quick: bool, seeds: list[int] | None = None) -> str:
    default = [1, 2, 3] if quick else EVALUATION_SEEDS
    extra = f" --seeds {len(seeds)}" if seeds is not None and list(seeds) != default else ""
    return f"swarm figures {number}{' --quick' if quick else ''}{extra}"


def _sweep(grid_data: dict, *, workers: int, progress: Progress | None, label: str):
    """Run a grid through the sweep engine in a scratch table; (grid, table)."""
    from . import _scenarios
    from ._sweep import parse_grid, run_grid

    base = _scenarios.resolve(BASE_SCENARIO)
    grid = parse_grid(grid_data, base_scenario=base, name=label)
    state = {"total": 0, "done": 0, "t0": time.monotonic(), "last": 0.0}

    def on_start(total: int, already: int) -> None:
        state["total"] = total
        if progress:
            progress(f"{total} runs ({len(grid.seeds)} seeds x {total // len(grid.seeds)} settings) "
                     f"on {workers} worker(s)")

    def on_row(cell, row) -> None:
        state["done"] += 1
        now = time.monotonic()
        if progress and (now - state["last"] > 10 or state["done"] == state["total"]):
            state["last"] = now
            progress(f"{state['done']}/{state['total']} runs, {now - state['t0']:.0f} s")

    # The table is named by a fingerprint of the grid and of the code that makes the numbers, so an
    # interrupted figure resumes where it stopped but never reuses rows of other code.
    cache = Path(os.environ.get("SWARM_FIGURES_CACHE") or CACHE_DIR)
    path = cache / f"{label}-{fingerprint(grid_data)}.csv"
    try:
        table, _ = run_grid(grid, path, workers=workers, on_row=on_row, on_start=on_start)
    except OSError:  # a read-only checkout: a scratch table
        with tempfile.TemporaryDirectory(prefix=f"swarm-{label}-") as tmp:
            table, _ = run_grid(grid, Path(tmp) / "results.csv", workers=workers, on_row=on_row, on_start=on_start)
    return grid, table


CACHE_DIR = Path(__file__).resolve().parent.parent / "runs" / "figures"  # SWARM_FIGURES_CACHE overrides
# What a CMOMMT run's numbers depend on: the cores, the controllers and their shipped policies, the
# scoring, the in-process runner and the sweep engine.
CODE_ROOTS = ("swarm_bus", "robot_agent", "world_service", "monitor")
CODE_FILES = ("deploy/sim.py", "deploy/_sweep.py", "deploy/_scenarios.py")


def fingerprint(grid_data: dict) -> str:
    import hashlib
    import json

    root = Path(__file__).resolve().parent.parent
    # the seeds are not in it: rows are keyed by seed, so a run over fewer seeds reuses (and extends) them
    h = hashlib.sha256(json.dumps({k: v for k, v in grid_data.items() if k != "seeds"}, sort_keys=True).encode())
    files = [root / f for f in CODE_FILES] + sorted(root.glob("deploy/scenarios/*.toml"))
    for d in CODE_ROOTS:
        files += sorted(p for p in (root / d).rglob("*") if p.suffix in (".py", ".npz", ".json", ".toml"))
    for f in files:
        if f.is_file():
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _fmt(s: dict | None) -> str:
    if not s:
        return "-"
    if s.get("ci95") is None:  # below 3 seeds: no interval (_stats.reported_interval)
        return f"{s['mean']:.3f} ({s.get('ci95_note', 'n < 3')})"
    return f"{s['mean']:.3f} [{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}]"


def _seeds_line(seeds: list[int]) -> str:
    kind = "evaluation seeds" if seeds[-1] <= MAX_EVALUATION_SEEDS else "seeds"
    span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ", ".join(map(str, seeds))
    return (f"{kind} {span} ({len(seeds)} per point; docs/parameters.md reserves seeds 1-100 for evaluation)"
            f"{_tuning_caveat()}")


def _tuning_caveat() -> str:
    """Said where A-CMOMMT's defaults still carry the additions issue 12 found tuned on seeds 1-8."""
    try:
        from robot_agent.controllers import FORCE_PARAMS

        rule = FORCE_PARAMS["weight_rule"].default
        covered = FORCE_PARAMS["covered_search"].default if "covered_search" in FORCE_PARAMS else 0.0
    except Exception:  # noqa: BLE001 - another parameter layout: nothing to say
        return ""
    if rule == "closer" or covered:
        return (f". Caveat: in this tree A-CMOMMT's defaults (weight_rule = {rule}, covered_search = {covered}) "
                "are additions that were tuned on seeds 1-8 (bench/cmommt_eval.py), so for `a-cmommt` these "
                "are not clean evaluation seeds")
    return ""


def _header(number: int, quick: bool, seeds: list[int]) -> list[str]:
    lines = []
    if quick:
        lines += ["> **quick** version (few seeds, short runs): a smoke check, not the figure. "
                  f"The full one: `{command(number, False)}`.", ""]
    elif len(seeds) > len(EVALUATION_SEEDS):
        spent = (f"the four approaches on the first {len(EVALUATION_SEEDS)}, A-CMOMMT and Local on all "
                 f"{len(seeds)} for the paired difference that decides their order" if number == 3 else
                 "for the differences to decide")
        lines += [f"> Made with evaluation seeds 1-{len(seeds)} (`--seeds {len(seeds)}`), beyond the default "
                  f"{len(EVALUATION_SEEDS)}: {spent}.", ""]
    elif seeds != EVALUATION_SEEDS:
        lines += [f"> Made with {len(seeds)} of the {len(EVALUATION_SEEDS)} evaluation seeds (`--seeds "
                  f"{len(seeds)}`); the full figure is `{command(number, False)}`.", ""]
    return lines


# --- Figure 3 ------------------------------------------------------------------
FIG3_CONTROLLERS = ["a-cmommt", "local", "random", "fixed"]
FIG3_LABELS = {"a-cmommt": "A-CMOMMT", "local": "Local (unweighted force vectors)", "random": "Random",
               "fixed": "Fixed"}
FIG3_ROBOTS = 10  # m: the comparison team of docs/parameters.md; n varies
FIG3_TARGETS = [2, 5, 10, 20]  # n/m = 0.2 to 2: below and above the seed's 1/2 (more points cost an hour each here)
FIG3_TARGETS_QUICK = [5, 10, 20]
FIG3_MOTIONS = ["random", "linear"]
FIG3_PAIR = ["a-cmommt", "local"]  # the order in question; Random and Fixed lie 0.3 and more below at 30 seeds


def make_fig3(out: Path, *, quick: bool = False, workers: int = 1, progress: Progress | None = None,
              seeds: list[int] | None = None) -> None:
    """The seed's Figure 3: four approaches over n/m, for random and linear target motion.

    seeds: the evaluation seeds (default 1-30; quick 1-3). Beyond the first 30, only A-CMOMMT and
    Local run on the further seeds, for the paired difference that decides their order; the main
    table and the plot stay on the first 30."""
    targets = FIG3_TARGETS_QUICK if quick else FIG3_TARGETS
    paired_seeds = list(seeds) if seeds else [1, 2, 3] if quick else EVALUATION_SEEDS
    seeds = paired_seeds[:len(EVALUATION_SEEDS)]
    ticks = 200 if quick else 1000
    world = {"world": {"target_motion": FIG3_MOTIONS, "targets": targets}}
    grid, table = _sweep({"controllers": FIG3_CONTROLLERS, "seeds": seeds, "ticks": ticks, "overrides": world},
                         workers=workers, progress=progress, label="fig3-quick" if quick else "fig3")
    from ._sweep import summarize

    summary = summarize(grid, table)
    val = {(e["world.target_motion"], e["world.targets"], e["controller"]): e.get("cmommt.observed_fraction")
           for e in summary}
    pairs = {k: list(v["per_seed"]) for k, v in val.items() if v and k[2] in FIG3_PAIR}
    if len(paired_seeds) > len(seeds):
        grid2, table2 = _sweep({"controllers": FIG3_PAIR, "seeds": paired_seeds[len(seeds):], "ticks": ticks,
                                "overrides": world}, workers=workers, progress=progress, label="fig3-paired")
        for e in summarize(grid2, table2):
            more = e.get("cmommt.observed_fraction")
            key = (e["world.target_motion"], e["world.targets"], e["controller"])
            if more and key in pairs:
                pairs[key] += list(more["per_seed"])
    _plot_fig3(out / "fig3.png", val, targets, quick, len(seeds), ticks)

    lines = ["# Figure 3: " + TITLES[3], ""] + _header(3, quick, paired_seeds)
    lines += [
        f"Mean fraction of targets observed by at least one robot (the seed's A / n) with its 95 % interval "
        f"(Student t over seeds), for m = {FIG3_ROBOTS} robots and n targets, {ticks} ticks per run. Every other "
        "parameter is the fixed CMOMMT set of docs/parameters.md (`deploy/scenarios/cmommt-paper.toml`: "
        "disc of radius 5000, "
        "sensing range 1000, robots 40 and targets 20 per tick); the seed gives none of them, so the values are "
        "ours, fixed once. Controllers by name with their default parameters.", "",
        "| target motion | n/m | " + " | ".join(FIG3_LABELS[c] for c in FIG3_CONTROLLERS) + " | best (ours) | paper |",
        "|---|---|" + "---|" * len(FIG3_CONTROLLERS) + "---|---|",
    ]
    wins_above_half = [0, 0]
    for motion in FIG3_MOTIONS:
        for n in targets:
            cells = [val.get((motion, n, c)) for c in FIG3_CONTROLLERS]
            means = {c: s["mean"] for c, s in zip(FIG3_CONTROLLERS, cells) if s}
            best = max(means, key=means.get) if means else "-"
            ratio = n / FIG3_ROBOTS
            paper = "A-CMOMMT best" if ratio > 0.5 else "-"
            if ratio > 0.5:
                wins_above_half[1] += 1
                wins_above_half[0] += best == "a-cmommt"
            lines.append(f"| {motion} | {ratio:g} | " + " | ".join(_fmt(s) for s in cells)
                         + f" | {FIG3_LABELS.get(best, best)} | {paper} |")
    lines += [
        "", "The seed prints Figure 3 as a plot without numbers; its text says A-CMOMMT \"performed best for a "
        "ratio of targets to robots greater than 1/2\", so the `paper` column gives that claim where it applies "
        "and \"-\" elsewhere.", "",
        f"Command: `{command(3, quick, paired_seeds)}` (runs through the sweep engine, `deploy/_sweep.py`).", "",
        f"Seeds: {_seeds_line(seeds)}"
        + (f"; A-CMOMMT and Local also on the further seeds, for the paired difference: evaluation seeds "
           f"{paired_seeds[0]}-{paired_seeds[-1]}" if len(paired_seeds) > len(seeds) else "") + ".", "",
        "Where we match the seed and where not:", "",
    ]
    lines += _fig3_notes(val, targets, wins_above_half)
    lines += _fig3_paired(pairs, targets)
    (out / "fig3.md").write_text("\n".join(lines) + "\n")
    _write_per_seed(out / "fig3.json", seeds, val, paired_seeds, pairs)


def _fig3_paired(pairs: dict, targets: list[int]) -> list[str]:
    """A-CMOMMT - Local seed by seed (same seeds, same starts): what decides Figure 3's order
    where the two intervals overlap (deploy/_claims.py reads this table). pairs: (motion, n,
    controller) -> per-seed scores, on the paired seeds."""
    from ._stats import interval, paired_difference

    lines = ["", "A-CMOMMT minus Local, paired seed by seed (mean difference, its 95 % interval, seeds on which "
             "A-CMOMMT is ahead), with each one's mean on the same seeds:", "",
             "| target motion | n/m | A-CMOMMT on these seeds | Local on these seeds | A-CMOMMT - Local | "
             "A-CMOMMT ahead |", "|---|---|---|---|---|---|"]
    for motion in FIG3_MOTIONS:
        for n in targets:
            a, b = pairs.get((motion, n, "a-cmommt")), pairs.get((motion, n, "local"))
            if not a or not b or len(a) != len(b) or len(a) < 3:
                continue
            d = paired_difference(a, b)
            ia, ib = interval(a), interval(b)
            lines.append(f"| {motion} | {n / FIG3_ROBOTS:g} | {ia[0]:.3f} [{ia[1]:.3f}, {ia[2]:.3f}] | {ib[0]:.3f} "
                         f"[{ib[1]:.3f}, {ib[2]:.3f}] | {d['mean']:+.3f} [{d['ci95'][0]:+.3f}, "
                         f"{d['ci95'][1]:+.3f}] | {d['wins']} of {d['seeds']} |")
    return lines


def _write_per_seed(path: Path, seeds: list[int], val: dict, paired_seeds: list[int] | None = None,
                    pairs: dict | None = None) -> None:
    """Every run's observed fraction, by setting and controller, in seed order: the data behind
    the figure's table, so any other paired difference can be formed from the committed files
    (with more paired seeds than `seeds`, A-CMOMMT's and Local's on them under "paired")."""
    import json

    data: dict = {"seeds": list(seeds), "score": "cmommt.observed_fraction", "per_seed": {}}
    for (motion, n, controller), s in sorted(val.items(), key=lambda kv: tuple(map(str, kv[0]))):
        if s:
            data["per_seed"].setdefault(motion, {}).setdefault(str(n), {})[controller] = [round(x, 6) for x in s["per_seed"]]
    if paired_seeds and len(paired_seeds) > len(seeds):
        data["paired"] = {"seeds": list(paired_seeds), "per_seed": {}}
        for (motion, n, controller), v in sorted(pairs.items(), key=lambda kv: tuple(map(str, kv[0]))):
            data["paired"]["per_seed"].setdefault(motion, {}).setdefault(str(n), {})[controller] = [round(x, 6) for x in v]
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def _fig3_notes(val: dict, targets: list[int], wins: list[int]) -> list[str]:
    def mean(motion, n, c):
        s = val.get((motion, n, c))
        return s["mean"] if s else float("nan")

    notes = [f"- A-CMOMMT is the best of the four in {wins[0]} of the {wins[1]} settings with n/m > 1/2 "
             "(the seed: best in all of them)."]
    gaps = [mean(m, n, "a-cmommt") - mean(m, n, "local") for m in FIG3_MOTIONS for n in targets]
    notes.append(f"- A-CMOMMT minus Local ranges from {min(gaps):+.3f} to {max(gaps):+.3f} in observed fraction "
                 "over these settings: what A-CMOMMT's weights add to the same force vectors.")
    margins = [mean(m, n, c) - max(mean(m, n, "random"), mean(m, n, "fixed")) for m in FIG3_MOTIONS
               for n in targets for c in ("a-cmommt", "local")]
    above = sum(x > 0 for x in margins)
    notes.append(f"- The force-vector approaches are above both control cases (Random, Fixed) in {above} of "
                 f"{len(margins)} (approach, setting) pairs; smallest margin {min(margins):+.3f}.")
    for motion in FIG3_MOTIONS:
        first, last = mean(motion, targets[0], "a-cmommt"), mean(motion, targets[-1], "a-cmommt")
        notes.append(f"- {motion} targets: A-CMOMMT observes {first:.3f} of the targets at n/m = "
                     f"{targets[0] / FIG3_ROBOTS:g} and {last:.3f} at n/m = {targets[-1] / FIG3_ROBOTS:g}.")
    return notes


def _plot_fig3(path: Path, val: dict, targets: list[int], quick: bool, n_seeds: int, ticks: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    x = [n / FIG3_ROBOTS for n in targets]
    for ax, motion in zip(axes, FIG3_MOTIONS):
        for c, marker in zip(FIG3_CONTROLLERS, "osD^"):
            s = [val.get((motion, n, c)) for n in targets]
            y = [v["mean"] if v else float("nan") for v in s]
            err = [[v["mean"] - v["ci95"][0] if v and v["ci95"] else 0 for v in s],
                   [v["ci95"][1] - v["mean"] if v and v["ci95"] else 0 for v in s]]
            ax.errorbar(x, y, yerr=err, marker=marker, capsize=3, label=FIG3_LABELS[c].split(" (")[0])
        ax.axvline(0.5, color="grey", lw=0.8, ls=":")
        ax.set_title(f"{motion} target motion")
        ax.set_xlabel("n/m (targets per robot)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("observed fraction (A / n)")
    axes[0].set_ylim(0, 1)
    axes[0].legend()
    fig.suptitle(f"Figure 3{' (quick)' if quick else ''}: m = {FIG3_ROBOTS} robots, {n_seeds} seeds per point, "
                 f"{ticks} ticks; bars: 95 % interval")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _add_figures(sub) -> None:
    fig = sub.add_parser("figures")
    fig.add_argument("numbers", nargs="*", metavar="N", help="figure numbers (default: every available one)")
    fig.add_argument("--list", action="store_true", help="list the figures and whether each is available")
    fig.add_argument("--quick", action="store_true", help="a small version: few seeds, short runs")
    fig.add_argument("--out", default=None, metavar="DIR", help="folder (default docs/figures; with --quick, runs/figures-quick)")
    fig.add_argument("--workers", type=int, default=None, help="processes a figure may use (default: every core)")
    fig.add_argument("--seeds", type=int, default=None, metavar="K",
                     help="evaluation seeds 1 to K, K at most 100 (figures 3 and 14; default 30)")
    fig.set_defaults(func=lambda args: figures_main(args.numbers, list_only=args.list, quick=args.quick, out=args.out,
                                                    workers=args.workers, seeds=args.seeds))


VERBS = {"figures": _add_figures}
