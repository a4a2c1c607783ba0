"""The pytest plugin (entry point ``pytest11``): chaos tests of a swarm in a few lines.

    def test_survives_a_kill(swarm):
        run = swarm.up("my-scenario.toml", faults=[{"at": 100, "kind": "kill", "target": "r1"}], seed=3)
        assert run.report.outcome == "ok"
        run.trace.assert_every_kill_detected(within_s=3.5)

- ``swarm`` fixture (a :class:`Swarm`): ``swarm.up(...)`` runs ``swarm up`` (every robot,
  the world and the monitor as real processes over Zenoh) to its end; ``swarm.sim(...)``
  runs the same cores in this process (``swarm sim``). Both return a :class:`Run`: its
  typed :class:`Report` (report.json), its run folder and its trace properties
  (monitor.Trace). Every process a run started is gone when the test ends,
  pass or fail: the launcher's process group is stopped, and whatever still carries the
  run's mark in its environment is killed and named (the test then errors).
- marker ``swarm_long``: a long run, skipped unless ``--swarm-long`` is given (or
  ``SWARM_LONG=1``, or ``SWARM_CHAOS=long`` as ``make chaos`` sets).

Nothing heavy is imported until a test asks for the fixture: this module is loaded by
every pytest session of an environment where alliance-swarm is installed.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import msgspec
import pytest

from swarm_bus.runtime import wait_until

RUN_MARK = "ALLIANCE_SWARM_TEST_RUN"  # in the environment of every process a run starts
LONG_MARK = "swarm_long"


# --- the report -----------------------------------------------------------------------------------
class CmommtScore(msgspec.Struct, kw_only=True):
    A: float = 0.0  # the paper's A: sum over ticks of targets observed / ticks
    observed_fraction: float = 0.0  # A / n: mean fraction of targets observed by at least one robot
    ticks: int = 0
    targets: int = 0
    per_robot: dict[str, dict] = {}


class BoxScore(msgspec.Struct, kw_only=True):
    progress: float = 0.0
    goal_tick: int | None = None
    max_misalignment: float = 0.0


class DetectionRow(msgspec.Struct, kw_only=True):
    robot: str
    fault_kind: str
    fault_tick: int
    detected_tick: int
    detected_by: str
    latency_ticks: int = 0
    latency_seconds: float | None = None


class TakeoverRow(msgspec.Struct, kw_only=True):
    robot: str
    task: str
    fault_tick: int
    taken_tick: int
    taken_by: str
    latency_ticks: int = 0
    latency_seconds: float | None = None


class FaultRow(msgspec.Struct, kw_only=True):
    kind: str
    target: str = ""
    tick: int | None = None
    result: str = ""
    detail: str = ""
    params: dict = {}


class Problem(msgspec.Struct, kw_only=True):
    code: str = ""
    message: str = ""


class Crash(msgspec.Struct, kw_only=True):
    """A process exit no fault, restart or stop explains (report.json `crashes`)."""

    process: str = ""
    incarnation: int = 0
    tick: int = -1  # the run's tick when the launcher saw the exit
    exit_code: int | None = None  # negative: the signal that killed it
    error: str = ""  # its log's last traceback line (else its last line)


class Report(msgspec.Struct, kw_only=True):
    """report.json, typed where a test reads it; ``raw`` holds the whole file."""

    scenario: str = ""
    seed: int = 0
    mode: str = ""
    outcome: str = ""  # "ok", "failed", or "stopped" (by swarm down or Ctrl-C before its end; swarm up); "" for swarm.sim
    problems: list[Problem] = []
    notes: list[Problem] = []
    crashes: list[Crash] = []  # `outcome` is "failed" with any, unless the scenario's monitor.crashes = "note"
    robots: list[str] = []
    ticks: int = 0
    tick_seconds: float = 0.1
    end_tick: int | None = None
    end_reason: str = ""
    cmommt: CmommtScore | None = None
    box: BoxScore | None = None
    faults: list[FaultRow] = []
    detections: list[DetectionRow] = []
    undetected: list[dict] = []
    takeovers: list[TakeoverRow] = []
    not_taken_over: list[dict] = []
    raw: dict = {}

    @classmethod
    def load(cls, path: str | Path) -> "Report":
        data = Path(path).read_bytes()
        report = msgspec.json.decode(data, type=cls)
        report.raw = json.loads(data)
        return report


@dataclass
class Run:
    """One finished run: its folder, exit code, output and typed report."""

    out: Path
    code: int
    output: str
    report: Report
    _records: list | None = field(default=None, repr=False)
    _trace: Any = field(default=None, repr=False)

    @property
    def trace(self):
        """monitor._properties.Trace of the run (its trace.rec; an in-process run's records)."""
        if self._trace is None:
            from monitor import Trace

            if self._records is not None:
                self._trace = Trace(self._records, self.report.tick_seconds)
            else:
                self._trace = Trace.read(self.out, self.report.tick_seconds)
        return self._trace

    def log(self, process: str) -> str:
        """A process's log ('world', 'monitor', 'robot/r3' or 'r3')."""
        logs = self.out / "logs"
        for name in (process, process.replace("/", "-"), f"robot-{process}"):
            p = logs / f"{name}.log"
            if p.exists():
                return p.read_text(errors="replace")
        raise FileNotFoundError(f"no log of {process!r} in {logs} (there are: "
                                f"{', '.join(sorted(p.stem for p in logs.glob('*.log')))})")


class SwarmRunFailed(AssertionError):
    """A run that exited non-zero (when the test did not expect it to)."""


# --- the fixture's object -------------------------------------------------------------------------
def _processes_marked(mark: str) -> list[int]:
    """Pids of this user's processes whose environment carries RUN_MARK=mark (Linux /proc)."""
    needle = f"{RUN_MARK}={mark}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if needle in (entry / "environ").read_bytes().split(b"\0"):
                found.append(int(entry.name))
        except OSError:  # gone, or not ours
            continue
    return found


class Swarm:
    """What the ``swarm`` fixture gives a test. Every run gets a folder under `root`."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self.mark = uuid.uuid4().hex
        self.runs: list[Run] = []
        self._procs: list[subprocess.Popen] = []
        self._n = 0

    # --- scenarios -------------------------------------------------------
    def scenario(self, scenario: str | Path | dict, faults: Iterable[dict] = (), sets: Iterable[str] = ()):
        """The scenario (a file, a shipped name, or a raw table) with `faults` appended and
        `sets` (FIELD=VALUE overrides) applied, validated: swarm_bus.Scenario."""
        import swarm_bus

        sc = swarm_bus.parse_scenario(scenario) if isinstance(scenario, dict) else swarm_bus.load_scenario(scenario)
        faults = [dict(f) for f in faults]
        if faults:
            raw = copy.deepcopy(sc.raw)
            raw["faults"] = list(raw.get("faults", [])) + faults
            sc = swarm_bus.parse_scenario(raw, sc.source)
        sets = list(sets)
        return swarm_bus.apply_sets(sc, sets) if sets else sc

    def _folder(self, name: str) -> Path:
        self._n += 1
        out = self.root / f"{self._n:02d}-{name}"
        out.mkdir(parents=True, exist_ok=True)
        return out

    # --- swarm up --------------------------------------------------------
    def up(self, scenario: str | Path | dict, *, faults: Iterable[dict] = (), seed: int | None = None,
           ticks: int | None = None, mode: str | None = None, scale: dict[str, int] | None = None,
           set: Iterable[str] = (), args: Iterable[str] = (), timeout: float = 600.0, check: bool = True) -> Run:
        """`swarm up` to the end of the run, in real processes. `check`: a non-zero exit
        raises SwarmRunFailed (with the output's tail); else the Run says its code."""
        import swarm_bus

        sc = self.scenario(scenario, faults, set)
        work = self._folder(sc.name)
        scenario_file = work / "scenario-in.json"
        swarm_bus.dump_scenario(sc, scenario_file)
        out = work / "run"
        cmd = [sys.executable, "-m", "deploy.cli", "up", str(scenario_file), "--out", str(out), "--no-progress"]
        if seed is not None:
            cmd += ["--seed", str(seed)]
        if ticks is not None:
            cmd += ["--ticks", str(ticks)]
        if mode is not None:
            cmd += ["--mode", mode]
        for group, count in (scale or {}).items():
            cmd += ["--scale", f"{group}={count}"]
        cmd += list(args)
        env = dict(os.environ, **{RUN_MARK: self.mark, "PYTHONUNBUFFERED": "1"})
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True, env=env)
        self._procs.append(p)
        try:
            text, _ = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self._stop(p)
            raise SwarmRunFailed(f"swarm up {sc.name}: still running after {timeout:g} s; stopped (folder {out})") from None
        output = text.decode(errors="replace")
        report_file = out / "report.json"
        if not report_file.exists():
            raise SwarmRunFailed(f"swarm up {sc.name}: exit code {p.returncode}, no report.json; output:\n{output[-3000:]}")
        run = Run(out, p.returncode, output, Report.load(report_file))
        self.runs.append(run)
        if check and run.report.outcome == "stopped":  # exit 0 after `swarm down`: still not the run asked for
            raise SwarmRunFailed(f"swarm up {sc.name}: stopped before its end by "
                                 f"{run.report.raw.get('launcher', {}).get('stopped_by')} (exit code {p.returncode}); "
                                 f"folder {out}")
        if check and p.returncode != 0:
            raise SwarmRunFailed(f"swarm up {sc.name}: exit code {p.returncode} (outcome {run.report.outcome!r}, "
                                 f"problems {[q.message for q in run.report.problems]}); folder {out}; output tail:\n"
                                 f"{output[-3000:]}")
        return run

    # --- swarm sim -------------------------------------------------------
    def sim(self, scenario: str | Path | dict, *, faults: Iterable[dict] = (), seed: int | None = None,
            ticks: int | None = None, set: Iterable[str] = ()) -> Run:
        """The same cores in this process (`swarm sim`: the lockstep delivery rule, no bus):
        the report `swarm up` would write, and the run's records for the trace properties."""
        from deploy import _scenarios
        from deploy._simcmd import _seed_report
        from deploy.sim import simulate
        from monitor import records_of_sim
        from swarm_bus import dump_scenario

        sc = _scenarios.resolve(self.scenario(scenario, faults, set), seed=seed, ticks=ticks)
        out = self._folder(sc.name) / "run"
        out.mkdir(parents=True, exist_ok=True)
        dump_scenario(sc, out / "scenario.json")
        sim_run = simulate(sc, sc.seed, ticks=ticks)
        report, _observer = _seed_report(sim_run, sc, sc.seed)
        (out / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True, default=float))
        run = Run(out, 0, "", Report.load(out / "report.json"), _records=records_of_sim(sim_run))
        self.runs.append(run)
        return run

    # --- cleanup ---------------------------------------------------------
    def __enter__(self) -> "Swarm":
        return self

    def __exit__(self, *exc) -> None:
        """For a module- or session-scoped fixture of one's own: ``with Swarm(dir) as s:``."""
        left = self.close()
        if left and exc[0] is None:
            raise AssertionError(f"the swarm left {len(left)} process(es) behind (pids {left}); killed")

    def _stop(self, p: subprocess.Popen) -> None:
        """The launcher first (SIGTERM: it stops its children), then its group by force."""
        if p.poll() is None:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait(timeout=10)

    def close(self) -> list[int]:
        """Stop every run's processes; the pids of any left behind (killed now)."""
        for p in self._procs:
            self._stop(p)
        # children exit within a moment of their launcher
        if wait_until(lambda: not _processes_marked(self.mark), 5.0, poll=0.2):
            return []
        left = _processes_marked(self.mark)
        for pid in left:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        return left


# --- pytest hooks -----------------------------------------------------------------------------------
def pytest_addoption(parser) -> None:
    group = parser.getgroup("alliance-swarm")
    group.addoption("--swarm-long", action="store_true", default=False,
                    help=f"run tests marked {LONG_MARK} (long swarm runs)")


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", f"{LONG_MARK}: a long swarm run; skipped unless --swarm-long "
                                       "(or SWARM_LONG=1, or SWARM_CHAOS=long)")


def long_runs_enabled(config) -> bool:
    return bool(config.getoption("--swarm-long", default=False)) or os.environ.get("SWARM_LONG") == "1" \
        or os.environ.get("SWARM_CHAOS") == "long"


def pytest_collection_modifyitems(config, items) -> None:
    if long_runs_enabled(config):
        return
    skip = pytest.mark.skip(reason=f"{LONG_MARK}: give --swarm-long (or SWARM_LONG=1) to run it")
    for item in items:
        if item.get_closest_marker(LONG_MARK) is not None:
            item.add_marker(skip)


@pytest.fixture
def swarm(tmp_path):
    """Runs of a swarm (`swarm.up`, `swarm.sim`), every process gone at teardown."""
    s = Swarm(tmp_path / "swarm")
    try:
        yield s
    finally:
        left = s.close()
        if left:
            pytest.fail(f"the swarm left {len(left)} process(es) behind (pids {left}); killed at teardown",
                        pytrace=False)
