"""`swarm sweep GRID.toml`: a grid of scenario overrides x controllers x seeds, run in-process.

Every cell is one ``deploy.sim.simulate`` run (the same cores and delivery rule
as a lockstep swarm), so a sweep's numbers are the swarm's numbers. Cells run
on a process pool over the local cores, or on an existing dask.distributed
cluster (``--dask ADDRESS``), or in this process (``--workers 1``).

The grid file and its checks: deploy/_grid.py.

The results table (CSV) has one row per (overrides, controller, seed) and is
written one fsync'ed line per finished cell, so a sweep cut short (even by
SIGKILL) resumes: the rows already there are not run again, and a partly
written last line is dropped. A summary per cell (mean and 95 percent interval
over seeds) goes beside it as ``<name>.summary.csv``. Cells run seed by seed
(every setting at the first seed, then the second, ...), so a sweep cut short
has every setting at the same first seeds.
"""

from __future__ import annotations

import csv
import io
import itertools
import os
import time
from pathlib import Path
from typing import Any, Callable

from swarm_bus import disk, runtime

# deploy._figures and bench/sweep.py build grids through these names too
from ._grid import Cell, ControllerChoice, Grid, GridError, apply_controller, cell_text, load_grid, parse_grid  # noqa: F401


class SweepError(RuntimeError):
    """A cell failed (exit 1), or the results file cannot be used (exit 2: nothing ran)."""

    def __init__(self, message: str, code: int = 1):
        super().__init__(message)
        self.code = code


# Constants of a setting (the same for every seed): in the table, not in the summary.
NOT_SUMMARIZED = {"cmommt.ticks", "cmommt.targets", "box.ticks", "wall_seconds"}
PRIMARY = {"cmommt": "cmommt.observed_fraction", "boxpush": "box.progress"}
# Scores bounded by what they are (a fraction): their interval is clipped to the bounds, and flagged.
BOUNDS = {"cmommt.observed_fraction": (0.0, 1.0)}


# --- one cell (runs in a worker) -------------------------------------------
def run_cell(raw: dict, seed: int) -> dict[str, Any]:
    """The scores of one run: the scorer's scalar results under their report names (cmommt.A, ...)."""
    from swarm_bus import parse_scenario

    from .sim import simulate

    t0 = time.perf_counter()
    sc = parse_scenario(raw, "sweep")
    run = simulate(sc, seed, keep_truths=False)
    kind = sc.world["kind"]
    prefix = "box" if kind == "boxpush" else "cmommt"
    scores = {f"{prefix}.{k}": v for k, v in run.score.items() if isinstance(v, (int, float, type(None)))
              and not isinstance(v, bool)}
    scores["wall_seconds"] = round(time.perf_counter() - t0, 3)
    return scores


def _run_payload(payload: tuple[dict, int]) -> dict[str, Any]:
    return run_cell(*payload)


# --- the results table -------------------------------------------------------
class ResultsTable:
    """An append-only CSV: a header, then one line per finished cell, each written whole and fsync'ed."""

    def __init__(self, path: Path, columns: list[str], key_width: int):
        self.path = Path(path)
        self.columns = columns
        self.key_width = key_width
        self.rows: dict[tuple, dict[str, str]] = {}
        self.dropped_partial = False
        self._open()

    def _open(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.path.exists() or self.path.stat().st_size == 0:
            self.path.write_text(self._line(self.columns))
            return
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):
            # killed in the middle of a line: drop that line (its cell runs again)
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(cut)
                f.flush()
                os.fsync(f.fileno())
            data = data[:cut]
            self.dropped_partial = True
        if not data:
            self.path.write_text(self._line(self.columns))
            return
        lines = list(csv.reader(io.StringIO(data.decode("utf-8", errors="replace"))))
        header = lines[0]
        if header != self.columns:
            raise SweepError(f"{self.path} holds another grid's results (columns {header}, this grid's are "
                             f"{self.columns}); give this sweep another --out or delete the file", code=2)
        for n, row in enumerate(lines[1:], start=2):
            if len(row) != len(self.columns):
                raise SweepError(f"{self.path} line {n} has {len(row)} fields, expected {len(self.columns)}: "
                                 "the file was changed by hand; fix or delete it", code=2)
            key = tuple(row[: self.key_width])
            if key in self.rows:
                raise SweepError(f"{self.path} line {n} repeats the row {key}; fix or delete the file", code=2)
            self.rows[key] = dict(zip(self.columns, row))

    def _line(self, values: list[str]) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(values)
        return buf.getvalue()

    def append(self, cell: Cell, scores: dict[str, Any]) -> dict[str, str]:
        key = cell.key()
        if key in self.rows:
            raise SweepError(f"row {key} is already in {self.path}")
        row = dict(zip(self.columns, key))
        for c in self.columns[self.key_width:]:
            v = scores.get(c)
            row[c] = "" if v is None else repr(float(v)) if isinstance(v, float) else str(v)
        line = self._line([row[c] for c in self.columns])
        # one write of the whole line, then fsync: a kill leaves at most one partial last line
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            os.write(fd, line.encode())
            os.fsync(fd)
        finally:
            os.close(fd)
        self.rows[key] = row
        return row


# --- running -----------------------------------------------------------------
def run_grid(grid: Grid, out: Path, *, workers: int | None = None, dask: str | None = None,
             on_row: Callable[[Cell, dict], None] | None = None, on_start: Callable[[int, int], None] | None = None
             ) -> tuple[ResultsTable, int]:
    """Run every cell not yet in `out`; returns the table and how many cells this call ran.

    workers 1 (and no dask): in this process. on_start(total, already_done) before the first run;
    on_row(cell, row) after each row is written."""
    table = ResultsTable(out, grid.columns, grid.key_width)
    cells = grid.cells()
    # Seed by seed: a sweep cut short has every setting at its first seeds, not some settings at all of them.
    order = {s: i for i, s in enumerate(grid.seeds)}
    todo = sorted((c for c in cells if c.key() not in table.rows), key=lambda c: order[c.seed])
    if on_start is not None:
        on_start(len(cells), len(cells) - len(todo))
    if not todo:
        return table, 0
    workers = workers or os.cpu_count() or 1

    def done(cell: Cell, scores: dict) -> None:
        row = table.append(cell, scores)
        if on_row is not None:
            on_row(cell, row)

    def failed(cell: Cell, e: BaseException) -> SweepError:
        where = ", ".join(f"{k}={cell_text(v)}" for k, v in zip(grid.keys, cell.values))
        return SweepError(f"cell ({where + ', ' if where else ''}controller={cell.controller}, seed={cell.seed}) "
                          f"failed: {type(e).__name__}: {e}")

    if dask:
        _run_dask(dask, todo, done, failed)
    elif workers == 1:
        for cell in todo:
            try:
                scores = run_cell(cell.scenario, cell.seed)
            except Exception as e:  # noqa: BLE001 - reported with the cell that failed
                raise failed(cell, e) from e
            done(cell, scores)
    else:
        from concurrent.futures import FIRST_COMPLETED, wait

        with runtime.process_pool(min(workers, len(todo))) as pool:
            pending = {}
            try:
                for cell in todo:
                    pending[pool.submit(_run_payload, (cell.scenario, cell.seed))] = cell
                while pending:
                    finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        cell = pending.pop(fut)
                        e = fut.exception()
                        if e is not None:
                            raise failed(cell, e) from e
                        done(cell, fut.result())
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise
    return table, len(todo)


def _run_dask(address: str, todo: list[Cell], done, failed) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise SweepError("--dask needs dask.distributed: pip install 'alliance-swarm[dask]'", code=2) from None
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as e:
        raise SweepError(f"cannot reach the dask scheduler at {address}: {e}", code=2) from None
    try:
        futures = {client.submit(run_cell, cell.scenario, cell.seed, pure=False): cell for cell in todo}
        try:
            for fut in as_completed(list(futures)):
                cell = futures[fut]
                try:
                    scores = fut.result()
                except Exception as e:  # noqa: BLE001 - reported with the cell that failed
                    raise failed(cell, e) from e
                done(cell, scores)
        except BaseException:
            client.cancel(list(futures))
            raise
    finally:
        client.close()


# --- summary -------------------------------------------------------------------
def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def summarize(grid: Grid, table: ResultsTable) -> list[dict[str, Any]]:
    """One entry per (override values, controller) of the grid: n seeds, and mean and 95 % interval per score
    (none below 3 seeds; a fraction's clipped to [0, 1]: _stats.reported_interval)."""
    from ._stats import reported_interval

    out = []
    scores = [c for c in grid.columns[grid.key_width:] if c not in NOT_SUMMARIZED]
    for values in itertools.product(*grid.axes):
        for choice in grid.controllers:
            prefix = tuple(cell_text(v) for v in values) + (choice.label,)
            rows = [table.rows[prefix + (str(s),)] for s in grid.seeds if prefix + (str(s),) in table.rows]
            entry: dict[str, Any] = {k: v for k, v in zip(grid.keys, values)}
            entry["controller"] = choice.label
            entry["n"] = len(rows)
            for c in scores:
                xs = [x for x in (_number(r[c]) for r in rows) if x is not None]
                if xs:
                    entry[c] = dict(reported_interval(xs, BOUNDS.get(c)), per_seed=xs)
            out.append(entry)
    return out


def write_summary(grid: Grid, summary: list[dict], path: Path) -> None:
    scores = [c for c in grid.columns[grid.key_width:] if c not in NOT_SUMMARIZED]
    cols = list(grid.keys) + ["controller", "n"]
    for c in scores:
        cols += [f"{c}.mean", f"{c}.ci95_low", f"{c}.ci95_high", f"{c}.ci95_note"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for e in summary:
        row = [cell_text(e[k]) for k in grid.keys] + [e["controller"], str(e["n"])]
        for c in scores:
            s = e.get(c)
            if not s:
                row += ["", "", "", ""]
                continue
            lo, hi = s["ci95"] or ("", "")  # blank below 3 seeds: the note says so
            row += [repr(s["mean"]), repr(lo) if s["ci95"] else "", repr(hi) if s["ci95"] else "", s["ci95_note"]]
        w.writerow(row)
    disk.write_atomic(path, buf.getvalue())


def summary_path(out: Path) -> Path:
    return out.with_name(out.stem + ".summary.csv")


# --- the command ---------------------------------------------------------------
def default_out(grid: Grid) -> Path:
    """Fixed per grid (not timestamped), so running the same command again resumes; named by the
    grid's `name` (its file's name when it has none)."""
    from ._runs import safe_name

    return Path("runs") / f"sweep-{safe_name(grid.name)}" / "results.csv"


def sweep_main(grid_file: str, *, workers: int | None, dask: str | None, out: str | None,
               progress: bool = True) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
        TimeRemainingColumn
    from rich.table import Table

    console = Console(stderr=True)
    if workers is not None and workers < 1:
        raise GridError("--workers", f"{workers}: must be 1 or more")
    grid = load_grid(grid_file)  # GridError -> exit 2, nothing ran
    out_path = Path(out) if out else default_out(grid)
    n_workers = workers or os.cpu_count() or 1
    where = f"dask cluster {dask}" if dask else ("this process" if n_workers == 1 else f"{n_workers} local processes")
    cols = [TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
            TimeRemainingColumn()]
    t0 = time.monotonic()
    with Progress(*cols, console=console, disable=not progress) as bar:
        task = bar.add_task("cells", total=None)

        def on_start(total: int, already: int) -> None:
            bar.update(task, total=total, completed=already)
            if already:
                console.print(f"resuming: {already} of {total} rows already in {out_path}")
            console.print(f"sweep {grid.name}: {total} cells ({len(grid.cells()) // len(grid.seeds)} settings x "
                          f"{len(grid.seeds)} seeds) on {where}; results in {out_path}")

        def on_row(cell: Cell, row: dict) -> None:
            bar.advance(task)

        table, ran = run_grid(grid, out_path, workers=n_workers, dask=dask, on_row=on_row, on_start=on_start)
    if table.dropped_partial:
        console.print(f"dropped a partly written last line of {out_path} (its cell ran again)")
    summary = summarize(grid, table)
    write_summary(grid, summary, summary_path(out_path))
    primary = [PRIMARY[k] for k in grid.kinds]
    t = Table(title=f"sweep {grid.name}: mean and 95 % interval over seeds")
    for k in grid.keys:
        t.add_column(k)
    t.add_column("controller")
    t.add_column("n", justify="right")
    for p in primary:
        t.add_column(p, justify="right")
    clipped = False
    for e in summary:
        cells = [cell_text(e[k]) for k in grid.keys] + [e["controller"], str(e["n"])]
        for p in primary:
            s = e.get(p)
            clipped = clipped or bool(s and s["ci95_clipped"])
            cells.append("-" if not s else f"{s['mean']:.3f} ({s['ci95_note']})" if s["ci95"] is None else
                         f"{s['mean']:.3f} [{s['ci95'][0]:.3f}, {s['ci95'][1]:.3f}]{'*' if s['ci95_clipped'] else ''}")
        t.add_row(*cells)
    Console().print(t)
    if clipped:
        console.print("* the interval of a fraction, clipped to [0, 1] (the t interval reaches past it)")
    console.print(f"ran {ran} cells in {time.monotonic() - t0:.1f} s; {len(table.rows)} rows in {out_path}; "
                  f"summary in {summary_path(out_path)}")
    return 0


def _add_sweep(sub) -> None:
    sw = sub.add_parser("sweep")
    sw.add_argument("grid", help="grid file (TOML; see docs/usage.md)")
    sw.add_argument("--workers", type=int, default=None, help="local processes (default: every core; 1 = this process)")
    sw.add_argument("--dask", default=None, metavar="ADDRESS", help="run on this dask.distributed scheduler instead")
    sw.add_argument("--out", default=None, metavar="FILE", help="results table (CSV; default runs/sweep-<grid>/results.csv)")
    sw.add_argument("--no-progress", action="store_true")
    sw.set_defaults(func=_run_sweep)


def _run_sweep(args) -> int:
    import sys

    try:
        return sweep_main(args.grid, workers=args.workers, dask=args.dask, out=args.out, progress=not args.no_progress)
    except GridError as e:
        print(f"swarm sweep: bad grid: {e}", file=sys.stderr)
        return 2
    except SweepError as e:
        print(f"swarm sweep: {e}", file=sys.stderr)
        return e.code


VERBS = {"sweep": _add_sweep}
