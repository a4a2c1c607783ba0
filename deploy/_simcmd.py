"""`swarm sim`: the same cores in one process (deploy/sim.py), over several seeds.

Per seed: the report `swarm up` would write (monitor.build_report when it exists).
Over seeds: cmommt.observed_fraction_mean and cmommt.observed_fraction_ci95
(a 95 percent Student-t interval of the mean, [low, high]), nested under
report["cmommt"] like cmommt.A."""

from __future__ import annotations

import time
from pathlib import Path

from swarm_bus import Scenario, dump_scenario
from swarm_bus.runtime import write_json_atomic

from ._stats import mean_ci95


def observed_fraction(report: dict) -> float | None:
    """The paper's A / n from a report, under its dotted or nested name."""
    c = report.get("cmommt")
    if isinstance(c, dict):
        for k in ("observed_fraction",):
            if isinstance(c.get(k), (int, float)):
                return float(c[k])
    return None


def _seed_report(run, scenario: Scenario, seed: int) -> tuple[dict, object]:
    """The per-seed report built by the monitor's own code (the same fields as `swarm up`'s)."""
    from monitor import build_report

    observers: list = []
    acts = [a for per_tick in run.activities for a in per_tick]
    rep = build_report(scenario, run.truths, acts, run.faults, seed=seed, mode=scenario.mode, observer_out=observers)
    return rep, observers[0]


def run_sim(scenario: Scenario, out: Path, *, seed: int, seeds: int = 1, ticks: int | None = None, progress: bool = True,
            faults_dropped: list | None = None) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from .sim import simulate

    console = Console()
    out.mkdir(parents=True, exist_ok=True)
    dump_scenario(scenario, out / "scenario.json")
    total_ticks = ticks or scenario.ticks
    per_seed: list[dict] = []
    last_observer = None
    t0 = time.monotonic()
    cols = [TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()]
    with Progress(*cols, console=console, disable=not progress) as bar:
        seeds_task = bar.add_task("seeds", total=seeds)
        ticks_task = bar.add_task("ticks", total=total_ticks)
        for k in range(seeds):
            s = seed + k
            bar.reset(ticks_task, total=total_ticks, description=f"seed {s}")

            def on_tick(t, *rest, _task=ticks_task):
                bar.update(_task, completed=int(t))  # simulate reports ticks done

            run = simulate(scenario, s, ticks=ticks, progress=on_tick)
            rep, observer = _seed_report(run, scenario, s)
            # one seed: the report swarm up would write, plots included; several: the scores per seed
            per_seed.append({"seed": s, "report": rep if seeds == 1 else {"seed": s, "cmommt": rep.get("cmommt"), "box": rep.get("box")}})
            last_observer = observer
            bar.advance(seeds_task)
    fractions = [observed_fraction(p["report"]) for p in per_seed]
    if seeds == 1:
        report = dict(per_seed[0]["report"])
    else:
        report = {"scenario": scenario.name, "seeds": [p["seed"] for p in per_seed], "per_seed": per_seed}
    if all(f is not None for f in fractions):
        m, ci = mean_ci95(fractions)  # type: ignore[arg-type]
        c = report.setdefault("cmommt", {})  # nested like every other cmommt.* field of the report
        c["observed_fraction_mean"] = m
        c["observed_fraction_ci95"] = ci
        c["observed_fraction_per_seed"] = fractions
    report["sim"] = {"seeds": seeds, "first_seed": seed, "ticks": total_ticks, "wall_seconds": round(time.monotonic() - t0, 2),
                     "faults_dropped": list(faults_dropped or [])}
    if seeds == 1:
        from monitor import write_report_and_plots

        report = write_report_and_plots(out, last_observer, report, plots=bool(scenario.monitor["plots"]))
    else:
        write_json_atomic(out / "report.json", report, default=float)
    from ._up import print_summary

    print_summary(console, {k: v for k, v in report.items() if k != "per_seed"}, out, 0,
                  plots_note="" if seeds == 1 else "none for a multi-seed sim (one seed writes them)")
    box_run = scenario.world.get("kind") == "boxpush"  # no targets: no observed fraction to speak of
    if "observed_fraction_ci95" in report.get("cmommt", {}) and not box_run:
        from ._stats import reported_interval

        # as the sweep prints it: no interval below 3 seeds, a fraction's within [0, 1]
        shown = reported_interval(report["cmommt"]["observed_fraction_per_seed"], (0.0, 1.0))
        said = (f"{shown['ci95_note']}: no interval" if shown["ci95"] is None else
                f"95% interval {shown['ci95'][0]:.3f} to {shown['ci95'][1]:.3f}"
                + (f", {shown['ci95_note']}" if shown["ci95_clipped"] else ""))
        console.print(f"observed fraction over {seeds} seed(s): {shown['mean']:.3f} ({said})")
    return 0


def add_sim(sub) -> None:
    from ._verbs import add_run_flags

    sim = sub.add_parser("sim")
    sim.add_argument("scenario")
    sim.add_argument("--seeds", type=int, default=1, help="how many consecutive seeds (default 1)")
    sim.add_argument("--scale", action="append", default=[], metavar="GROUP=N", help="number of robots of a group (repeatable)")
    add_run_flags(sim)  # --time-mode as up's; realtime is refused (one process on a simulated clock)
    sim.add_argument("--no-progress", action="store_true")
    sim.set_defaults(func=sim_main)


VERBS = {"sim": add_sim}


def sim_main(args) -> int:
    import sys

    from swarm_bus import ScenarioError

    from . import _scenarios
    from ._runs import prepare_out

    if args.mode == "realtime":
        print("swarm sim: --time-mode realtime: sim runs every robot in this one process on a simulated clock, "
              "so always lockstep; run it in real time with swarm up --time-mode realtime", file=sys.stderr)
        return 2
    dropped: list = []
    sc = _scenarios.resolve(args.scenario, scale=args.scale, seed=args.seed, ticks=args.ticks, mode=args.mode,
                            sets=args.set, dropped=dropped)
    if args.seeds < 1:
        raise ScenarioError("--seeds", f"{args.seeds}: must be 1 or more")
    out = Path(args.out) if args.out else _scenarios.default_out(sc)
    prepare_out(out, sc, resume=args.resume, force=args.force, command="sim")
    if dropped:
        print(_scenarios.dropped_line(args.ticks, dropped), flush=True)
    return run_sim(sc, out, seed=sc.seed, seeds=args.seeds, ticks=args.ticks, progress=not args.no_progress,
                   faults_dropped=_scenarios.dropped_rows(dropped))
