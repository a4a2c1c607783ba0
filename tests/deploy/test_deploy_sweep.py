"""`swarm sweep`: the grid's rows, resuming after a SIGKILL, a dask LocalCluster, bad grid files."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

from deploy import _sweep
from deploy.cli import main as swarm
from deploy.sim import simulate
from swarm_bus import parse_scenario
from tests.helpers import kill_tree, restore_environ

REPO = Path(__file__).resolve().parents[2]

# Small: 3 robots, short runs. 2 x 2 x 2 = 8 cells.
SMALL = """
scenario = "cmommt-paper"
controllers = ["a-cmommt", "random"]
seeds = [1, 2]
ticks = 40
[overrides]
world.targets = [2, 4]
robots.0.count = 3
"""


def write(tmp: Path, text: str, name: str = "grid.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    return lines[0], lines[1:]


def without_wall(header: list[str], rows: list[list[str]]) -> list[tuple]:
    i = header.index("wall_seconds")
    return sorted(tuple(r[:i] + r[i + 1:]) for r in rows)


def test_grid_runs_one_row_per_cell_with_the_sims_scores(tmp_path):
    grid = _sweep.load_grid(write(tmp_path, SMALL))
    table, ran = _sweep.run_grid(grid, tmp_path / "r.csv", workers=1)
    assert ran == 8
    header, rows = read_rows(tmp_path / "r.csv")
    assert header[:4] == ["world.targets", "robots.0.count", "controller", "seed"]
    assert {"cmommt.A", "cmommt.observed_fraction", "wall_seconds"} <= set(header)
    keys = sorted(tuple(r[:4]) for r in rows)
    assert keys == sorted((t, "3", c, s) for t in ("2", "4") for c in ("a-cmommt", "random") for s in ("1", "2"))
    # a row's scores are deploy.sim's for that scenario and seed
    raw = parse_scenario(grid.base.raw).with_overrides(**{"world.targets": 4}).raw
    raw["robots"] = [dict(raw["robots"][0], count=3, controller="random", policy="", controller_params={})]
    run = simulate(parse_scenario(raw), 2, ticks=40, keep_truths=False)
    row = next(r for r in rows if tuple(r[:4]) == ("4", "3", "random", "2"))
    assert float(row[header.index("cmommt.observed_fraction")]) == pytest.approx(run.observed_fraction, abs=1e-12)
    assert float(row[header.index("cmommt.A")]) == pytest.approx(run.score["A"], abs=1e-12)
    # the summary: one entry per (overrides, controller), over both seeds
    summary = _sweep.summarize(grid, table)
    assert len(summary) == 4 and all(e["n"] == 2 for e in summary)
    e = next(e for e in summary if e["world.targets"] == 4 and e["controller"] == "random")
    per_seed = sorted(e["cmommt.observed_fraction"]["per_seed"])
    assert per_seed == sorted(float(r[header.index("cmommt.observed_fraction")]) for r in rows
                              if tuple(r[:3]) == ("4", "3", "random"))
    # run again: nothing left to do, nothing duplicated
    _, ran = _sweep.run_grid(grid, tmp_path / "r.csv", workers=1)
    assert ran == 0 and len(read_rows(tmp_path / "r.csv")[1]) == 8


def test_cells_run_seed_by_seed_so_a_cut_sweep_has_every_setting_at_its_first_seeds(tmp_path):
    grid = _sweep.load_grid(write(tmp_path, SMALL))
    order: list[int] = []
    _sweep.run_grid(grid, tmp_path / "r.csv", workers=1, on_row=lambda cell, row: order.append(cell.seed))
    assert order == [1] * 4 + [2] * 4


def test_a_partly_written_last_line_is_dropped_and_its_cell_runs_again(tmp_path):
    grid = _sweep.load_grid(write(tmp_path, SMALL))
    out = tmp_path / "r.csv"
    _sweep.run_grid(grid, out, workers=1)
    header, rows = read_rows(out)
    text = out.read_text().splitlines(keepends=True)
    # the state a kill in the middle of the last write leaves: the last line cut short, no newline
    out.write_text("".join(text[:-1]) + text[-1][: len(text[-1]) // 2])
    table, ran = _sweep.run_grid(grid, out, workers=1)
    assert table.dropped_partial and ran == 1
    header2, rows2 = read_rows(out)
    assert header2 == header and without_wall(header, rows2) == without_wall(header, rows)


def test_a_results_file_of_another_grid_is_refused(tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("a,b,c\n1,2,3\n")
    assert swarm(["sweep", str(write(tmp_path, SMALL)), "--workers", "1", "--out", str(out), "--no-progress"]) == 2
    assert "another grid" in capsys.readouterr().err
    assert out.read_text() == "a,b,c\n1,2,3\n"


def test_fewer_than_3_seeds_print_no_interval_and_the_folder_is_the_grids_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    grid = write(tmp_path, 'name = "tiny"\n' + SMALL.replace("[2, 4]", "[2]").replace('"a-cmommt", ', ""))
    assert swarm(["sweep", str(grid), "--workers", "1", "--no-progress"]) == 0
    got = capsys.readouterr()
    assert (tmp_path / "runs" / "sweep-tiny" / "results.csv").exists() and not (tmp_path / "runs" / "sweep-grid").exists()
    row = next(ln for ln in got.out.splitlines() if " random " in ln)
    assert "(n < 3)" in row and "[" not in row, got.out
    header, rows = read_rows(tmp_path / "runs" / "sweep-tiny" / "results.summary.csv")
    e = dict(zip(header, rows[0]))
    assert e["cmommt.observed_fraction.ci95_low"] == e["cmommt.observed_fraction.ci95_high"] == ""
    assert e["cmommt.observed_fraction.ci95_note"] == "n < 3" and float(e["cmommt.observed_fraction.mean"]) >= 0


def test_the_interval_of_a_fraction_is_clipped_to_0_1_and_flagged(tmp_path):
    grid = _sweep.load_grid(write(tmp_path, SMALL.replace("[1, 2]", "[1, 2, 3]")))

    class Table:  # three seeds whose t interval reaches past 1
        rows = {(cell_text, "3", c, str(s)): {"cmommt.observed_fraction": f, "cmommt.A": "1.0"}
                for cell_text in ("2", "4") for c in ("a-cmommt", "random") for s, f in ((1, "1.0"), (2, "1.0"), (3, "0.9"))}

    summary = _sweep.summarize(grid, Table())
    s = summary[0]["cmommt.observed_fraction"]
    assert s["ci95_clipped"] and s["ci95"][1] == 1.0 and 0.0 < s["ci95"][0] < s["mean"] < 1.0
    a = summary[0]["cmommt.A"]  # not a fraction: left alone
    assert not a["ci95_clipped"]
    _sweep.write_summary(grid, summary, tmp_path / "s.csv")
    header, rows = read_rows(tmp_path / "s.csv")
    e = dict(zip(header, rows[0]))
    assert float(e["cmommt.observed_fraction.ci95_high"]) == 1.0
    assert e["cmommt.observed_fraction.ci95_note"] == "clipped to [0, 1]"


def _sweep_proc(grid: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "deploy.cli", "sweep", str(grid), "--out", str(out),
                             "--no-progress", *extra], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)


@pytest.mark.integration
@pytest.mark.slow
def test_a_sweep_killed_by_sigkill_resumes_with_every_row_once(tmp_path):
    import psutil

    # 24 cells of about a tenth of a second each on two worker processes
    grid = write(tmp_path, SMALL.replace("seeds = [1, 2]", "seeds = {first = 1, count = 6}").replace("ticks = 40", "ticks = 120"))
    out = tmp_path / "r.csv"
    p = _sweep_proc(grid, out, "--workers", "2")
    try:
        deadline = time.monotonic() + 120
        workers: list = []
        while time.monotonic() < deadline and p.poll() is None:
            try:
                workers = psutil.Process(p.pid).children(recursive=True) or workers
            except psutil.NoSuchProcess:
                break
            if out.exists() and len(out.read_text().splitlines()) >= 4:  # header + 3 rows
                break
            time.sleep(0.02)
        assert p.poll() is None, "the sweep ended before it could be killed: make the grid longer"
        os.kill(p.pid, signal.SIGKILL)  # the sweep itself, not its group: its workers must die with it
        p.wait(10)
        gone, alive = psutil.wait_procs(workers, timeout=15)
        assert not alive, f"workers outlived the killed sweep: {alive}"
    finally:
        kill_tree(p)
    data = out.read_text()
    complete = data[: data.rfind("\n") + 1]  # a line cut short by the kill is not a finished row
    before = list(csv.reader(complete.splitlines()))[1:]
    assert 3 <= len(before) < 24
    p2 = _sweep_proc(grid, out, "--workers", "2")
    try:
        text, _ = p2.communicate(timeout=240)
    finally:
        kill_tree(p2)
    text = text.decode(errors="replace")
    assert p2.returncode == 0, text
    assert f"resuming: {len(before)} of 24 rows" in text, text
    header, rows = read_rows(out)
    keys = [tuple(r[:4]) for r in rows]
    assert len(keys) == 24 and len(set(keys)) == 24
    assert [tuple(r) for r in rows[: len(before)]] == [tuple(r) for r in before]  # finished rows kept, not re-run
    # the same numbers as one uninterrupted run in this process
    ref = tmp_path / "ref.csv"
    _sweep.run_grid(_sweep.load_grid(grid), ref, workers=1)
    assert without_wall(header, rows) == without_wall(*read_rows(ref))
    summary = tmp_path / "r.summary.csv"
    assert summary.exists() and len(read_rows(summary)[1]) == 4


def _is_resource_tracker(p) -> bool:
    """multiprocessing's one helper per interpreter (started by the cluster's first process, ends with
    this interpreter): not a process the cluster leaves running."""
    try:
        return "multiprocessing.resource_tracker" in " ".join(p.cmdline())
    except Exception:  # noqa: BLE001 - gone meanwhile
        return True


@pytest.mark.integration
@pytest.mark.slow
def test_a_sweep_runs_on_a_dask_local_cluster(tmp_path):
    psutil = pytest.importorskip("psutil")
    # dask writes into this process's environment for good (its Nanny's OPENBLAS_NUM_THREADS=1 ...,
    # PYTHONHASHSEED, __DASK_PARENT_PID): every process a later test of this worker started had them
    saved = dict(os.environ)
    distributed = pytest.importorskip("distributed")
    before = {c.pid for c in psutil.Process().children(recursive=True)}
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None)
    try:
        grid = write(tmp_path, SMALL)
        out = tmp_path / "r.csv"
        # the real command in its own process, a client of the cluster like on another machine
        p = _sweep_proc(grid, out, "--dask", cluster.scheduler_address)
        try:
            text, _ = p.communicate(timeout=240)
        finally:
            kill_tree(p)
        assert p.returncode == 0, text.decode(errors="replace")
        assert b"dask cluster" in text
        header, rows = read_rows(out)
        ref = tmp_path / "ref.csv"
        _sweep.run_grid(_sweep.load_grid(grid), ref, workers=1)
        assert without_wall(header, rows) == without_wall(*read_rows(ref))
    finally:
        cluster.close()
        restore_environ(saved)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        left = [c for c in psutil.Process().children(recursive=True) if c.pid not in before and c.is_running()
                and c.status() != psutil.STATUS_ZOMBIE and not _is_resource_tracker(c)]
        if not left:
            break
        time.sleep(0.2)
    assert not left, f"the cluster left processes: {left}"


BAD = [
    ('scenario = "cmommt-paper"\nseedz = [1]\n', "seedz"),
    ('controllers = ["a-cmommt"]\n', "scenario"),
    ('scenario = "no-such-scenario"\n', "scenario"),
    ('scenario = "cmommt-paper"\ncontrollers = ["a-cmommt", "nope"]\n', "controllers[1]"),
    ('scenario = "cmommt-paper"\ncontrollers = [{controller = "random", parms = {}}]\n', "controllers[0].parms"),
    ('scenario = "cmommt-paper"\nseeds = [1, "x"]\n', "seeds[1]"),
    ('scenario = "cmommt-paper"\nseeds = {first = 1, count = 0}\n', "seeds.count"),
    ('scenario = "cmommt-paper"\nticks = -5\n', "ticks"),
    ('scenario = "cmommt-paper"\n[overrides]\nworld.targets = [5, -1]\n', "overrides.world.targets"),
    ('scenario = "cmommt-paper"\n[overrides]\nworld.bogus = [1]\n', "overrides.world.bogus"),
    ('scenario = "cmommt-paper"\n[overrides]\nworld.targets = []\n', "overrides.world.targets"),
    ('scenario = "cmommt-paper"\n[overrides]\nrobots.7.count = [1]\n', "overrides.robots.7.count"),
    ('scenario = "cmommt-paper"\n[overrides\n', "(file)"),
    # one path syntax (swarm_bus.parse_path): either spelling names the override as written
    ('scenario = "cmommt-paper"\n[overrides]\nrobots.0.count = [-1]\n', "overrides.robots.0.count"),
    ('scenario = "cmommt-paper"\n[overrides]\n"robots[0].count" = [-1]\n', "overrides.robots[0].count"),
    ('scenario = "cmommt-paper"\n[overrides]\n"robots[x].count" = [1]\n', "overrides.robots[x].count"),
    ('scenario = "cmommt-paper"\n[overrides]\nrobots.0.count = [1]\n"robots[0].count" = [2]\n',
     "overrides.robots[0].count"),
]


@pytest.mark.parametrize("text, field, message", [
    ('ticks = "ten"', "ticks", "expected an integer, got str 'ten'"),
    ('name = ""', "name", "must not be empty"),
    ('seeds = {first = 1, count = 0}', "seeds.count", "0 is below the minimum 1 (allowed: 1 to 1e+06)"),
    ('seeds = []', "seeds", "expected a list of at least 1 items, got 0"),
    ('controllers = [{controller = "random", label = 3}]', "controllers[0].label", "expected a string, got int 3"),
    ('controllers = [{label = "x"}]', "controllers[0].controller", "is required"),
    ('seedz = [1]', "seedz", "unknown key; allowed keys here are: controllers, name, overrides, scenario, seeds, ticks"),
    ('[overrides]\n"robots[x].count" = [1]', "overrides.robots[x].count",
     "'[x].count' is not a list index [N] after a field name; expected a field path like world.targets or "
     "robots[0].count (robots.0.count works too)"),
    ('[overrides]\nrobots.0.count = [1]\n"robots[0].count" = [2]', "overrides.robots[0].count",
     "the same field as overrides.robots.0.count (robots[0].count)"),
])
def test_the_grid_is_a_struct_and_says_what_is_allowed_in_the_scenarios_words(text, field, message):
    with pytest.raises(_sweep.GridError) as err:
        _sweep.parse_grid(tomllib.loads(f'scenario = "cmommt-paper"\n{text}\n'))
    assert err.value.field == field
    assert str(err.value) == f"grid field {field!r}: {message}"


def test_an_override_takes_either_path_spelling():
    base = 'scenario = "cmommt-paper"\nticks = 10\n[overrides]\n'
    dotted = _sweep.parse_grid(tomllib.loads(base + "robots.0.count = [2, 3]\n"))
    brackets = _sweep.parse_grid(tomllib.loads(base + '"robots[0].count" = [2, 3]\n'))
    assert dotted.keys == ["robots.0.count"] and brackets.keys == ["robots[0].count"]  # the column as written
    assert list(dotted.scenarios.values()) == list(brackets.scenarios.values())
    assert [parse_scenario(raw).robot_ids for raw in brackets.scenarios.values()] == [["r0", "r1"], ["r0", "r1", "r2"]]


@pytest.mark.parametrize("text,field", BAD, ids=[f for _, f in BAD])
def test_a_bad_grid_file_exits_2_naming_the_field_and_runs_nothing(tmp_path, capsys, text, field):
    out = tmp_path / "r.csv"
    assert swarm(["sweep", str(write(tmp_path, text)), "--workers", "1", "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert f"grid field {field!r}" in err, err
    assert not out.exists()


def test_a_worker_whose_sweep_died_while_it_started_exits():
    """The death signal is asked for in the worker's initializer; a sweep killed before that ran
    is already gone, and the signal never comes: the worker must see it and exit (CI found an
    orphaned worker, and its resource tracker, after the SIGKILL test)."""
    code = "import os, sys; from swarm_bus.runtime import die_with_parent; die_with_parent(int(sys.argv[1])); print('ran')"
    gone = subprocess.run([sys.executable, "-c", code, "1"], cwd=REPO, capture_output=True, text=True, timeout=60)
    assert gone.returncode == 1 and "ran" not in gone.stdout
    here = subprocess.run([sys.executable, "-c", code, str(os.getpid())], cwd=REPO, capture_output=True, text=True,
                          timeout=60)
    assert here.returncode == 0 and "ran" in here.stdout
