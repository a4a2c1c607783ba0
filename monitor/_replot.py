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


def feed(observer: RunObserver, rec: dict) -> None:
    """One trace record into the observer (the records that carry what the plots and
    the report show; bookkeeping records are skipped)."""
    from ._service import message_from_record

    kind = rec.get("rec")
    wall = rec.get("wall")
    if kind in ("truth", "activity", "event", "process_report"):
        msg = message_from_record(rec)
        if isinstance(msg, swarm_bus.Truth):
            observer.on_truth(msg, wall)
        elif isinstance(msg, swarm_bus.Activity):
            observer.on_activity(msg, wall)
        elif isinstance(msg, swarm_bus.Event):
            observer.on_event(msg.source, msg.name, msg.fields)
        elif isinstance(msg, swarm_bus.ProcessReport):
            observer.on_process_report(msg.to_fields())
    elif kind == "fault":
        entry = rec.get("fault", {})
        if entry.get("result") in ("ok", None):
            observer.on_fault(entry)
    elif kind == "alive":
        observer.on_liveliness(rec.get("process", ""), bool(rec.get("alive")), wall)
    elif kind == "gap":
        observer.on_gap(rec)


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
    observer = RunObserver(scenario)
    for rec in res.records:
        feed(observer, rec)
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
