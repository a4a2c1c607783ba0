"""`swarm plot RUN`: the run's plots drawn again from its trace alone.

A RunObserver is fed the trace's records in file order, as the monitor fed it
live, then `write_plots` draws. The scenario comes from the run folder's
scenario.json (what `swarm up` ran), so arena, tick seconds and names are the
run's own.
"""

from __future__ import annotations

from pathlib import Path

import swarm_bus

from ._record import scan
from .report import RunObserver


def observer_from_run(run: str | Path) -> RunObserver:
    """A RunObserver rebuilt from RUN/trace.rec (and RUN/scenario.json when present)."""
    run = Path(run)
    trace = run / "trace.rec" if run.is_dir() else run
    folder = trace.parent
    if not trace.exists():
        raise FileNotFoundError(f"{trace}: no such file")
    res = scan(trace)
    if not res.records:
        raise ValueError(f"{trace}: not a trace (no record frames)")
    scen = folder / "scenario.json"
    scenario = swarm_bus.load_scenario(scen) if scen.exists() else None
    from ._replay import feed_records

    observer = RunObserver(scenario)
    # the same feed as `swarm report`'s rebuild (derived records skipped, clocks replayed)
    feed_records(observer, res.records)
    return observer


def plot_main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    from ._plots import write_plots

    ap = argparse.ArgumentParser(prog="swarm plot", description="Redraw a run's plots from its trace.rec")
    ap.add_argument("run", help="a run folder (or its trace.rec)")
    ap.add_argument("--out", default=None, help="folder to write plots/ into (default: the run folder)")
    args = ap.parse_args(argv)
    try:
        observer = observer_from_run(args.run)
    except (FileNotFoundError, ValueError, swarm_bus.ScenarioError) as e:
        print(f"swarm plot: {e}", file=sys.stderr)
        return 2
    run = Path(args.run)
    out = Path(args.out) if args.out else (run if run.is_dir() else run.parent)
    for p in write_plots(out, observer):
        print(p)
    return 0
