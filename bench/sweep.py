"""The sweep's speed-up over one worker, measured in the same run on this machine.

One grid (cmommt-paper, two controllers x SEEDS seeds, short runs) is run three
ways through deploy/_sweep.py: in this process (--workers 1, the baseline), on
a process pool over every core, and on a dask LocalCluster with as many worker
processes (when dask is installed). Each writes its own scratch table; the rows
must be the same numbers every way. Prints JSON and writes bench/results/sweep.json.

    nice .venv/bin/python bench/sweep.py [--seeds 8] [--ticks 1000] [--workers N] [--repeat 2]

The machine is shared, so the three ways take turns (one, pool, dask, one, ...)
--repeat times and each keeps its fastest time; the load average before and
after is in the result, because a speed-up measured beside other work is smaller
than the core count.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from deploy import _scenarios  # noqa: E402
from deploy._sweep import parse_grid, run_grid  # noqa: E402

RESULTS = REPO / "bench" / "results"


def _rows(path: Path) -> list[tuple]:
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    wall = lines[0].index("wall_seconds")
    return sorted(tuple(r[:wall] + r[wall + 1:]) for r in lines[1:])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--ticks", type=int, default=1000)  # a figure's cell: pool start-up is part of it
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=str(RESULTS / "sweep.json"), help="'' = do not write")
    a = ap.parse_args(argv)
    data = {"controllers": ["a-cmommt", "random"], "seeds": {"first": 1, "count": a.seeds}, "ticks": a.ticks}
    grid = parse_grid(data, base_scenario=_scenarios.resolve("cmommt-paper"), name="bench-sweep")
    cells = len(grid.cells())
    load_before = os.getloadavg()
    seconds: dict[str, float] = {}
    every: dict[str, list[float]] = {}
    rows: dict[str, list] = {}
    try:
        from distributed import LocalCluster
    except ImportError:
        LocalCluster = None
    cluster = None
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        def timed(name: str, rep: int, **kw) -> None:
            out = Path(tmp) / f"{name}-{rep}.csv"  # a fresh table: every cell runs
            t0 = time.perf_counter()
            run_grid(grid, out, **kw)
            every.setdefault(name, []).append(round(time.perf_counter() - t0, 2))
            seconds[name] = min(every[name])
            rows[name] = _rows(out)
            print(f"{name} #{rep + 1}: {every[name][-1]} s", file=sys.stderr)

        try:
            if LocalCluster is not None:
                # started once, before: a cluster serves many sweeps, its start is not a sweep's time
                cluster = LocalCluster(n_workers=a.workers, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None, silence_logs=40)
            for rep in range(a.repeat):
                timed("one_worker", rep, workers=1)
                timed(f"pool_{a.workers}", rep, workers=a.workers)
                if cluster is not None:
                    timed(f"dask_{a.workers}", rep, dask=cluster.scheduler_address)
        finally:
            if cluster is not None:
                cluster.close()
    base = seconds["one_worker"]
    result = {
        "bench": "sweep",
        "grid": {"scenario": "cmommt-paper", **data, "cells": cells},
        "cpu_count": os.cpu_count(),
        "workers": a.workers,
        "seconds": seconds,
        "seconds_every_repeat": every,
        "speedup_vs_one_worker": {k: round(base / v, 2) for k, v in seconds.items() if k != "one_worker"},
        "same_rows_every_way": all(r == rows["one_worker"] for r in rows.values()),
        "load_average_before": [round(x, 2) for x in load_before],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
        "command": "nice .venv/bin/python bench/sweep.py",
    }
    text = json.dumps(result, indent=2)
    if a.out:
        Path(a.out).write_text(text + "\n")
    print(text)
    return 0 if result["same_rows_every_way"] else 1


if __name__ == "__main__":
    sys.exit(main())
