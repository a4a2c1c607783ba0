"""Run folders that cannot mix, and the record of a run that `swarm ps/logs/down` read.

A run folder belongs to one run. `--out` on a folder that holds anything is refused unless
`--resume` (continue that same run: its swarm id from run.json, the same scenario) or
`--force` (replace it: only a folder that looks like a run folder, and none still running).

The launcher writes, in the run folder:
- ``run.json``: who runs it (swarm id, scenario name and digest, launcher pid and its start
  time, so a recycled pid is not taken for it), its hub endpoint, state and exit code;
- ``processes.json``: every supervised process (pid and its start time, incarnation, state,
  exits), rewritten as they change.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from pathlib import Path

from swarm_bus import Scenario, load_scenario
from swarm_bus import scenario_digest
from swarm_bus.runtime import write_json_atomic

RUN_FILE = "run.json"
PROCESSES_FILE = "processes.json"
LAUNCHER_LOG = "launcher.log"  # a detached launcher's own output (its summary table included)
DOWN_FILE = "down.requested"  # `swarm down` leaves it before its SIGTERM: the report says who stopped the run
RUNS_ROOT = "runs"
# files whose presence says "a run wrote this folder" (what --force may delete)
RUN_MARKERS = (RUN_FILE, "scenario.json", "trace.rec", "report.json", "world.json")


class RunFolderError(Exception):
    """Bad use of a run folder: exit 2, nothing started, nothing changed."""


def safe_name(name: str) -> str:
    """A scenario name as one path component: the default folder stays under runs/ whatever
    the name ('../x', 'a/b', '.hidden', '')."""
    s = re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip(".-")
    return s[:64] or "run"


def default_out(scenario: Scenario, root: str | Path = RUNS_ROOT) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{safe_name(scenario.name)}-{stamp}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = Path(f"{base}-{n}")
    return out


def _write_json(path: Path, data: dict) -> None:
    write_json_atomic(path, data, default=str)


def read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


# --- is a process (still) the one we started? ---------------------------------------------
def process_start_time(pid: int) -> int | None:
    """The kernel's start time of `pid` (clock ticks since boot), None when it is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    # the command name (field 2) may hold spaces and parentheses: fields restart after the last ')'
    rest = text[text.rfind(")") + 2:].split()
    try:
        if rest[0] == "Z":
            return None  # a zombie has finished
        return int(rest[19])
    except (IndexError, ValueError):
        return None


def child_alive(row: dict) -> bool | None:
    """Whether the process of a processes.json row still runs: its pid with the start time
    recorded for it (a reused pid is another process). None: the row has no start time."""
    pid = row.get("pid")
    if not isinstance(pid, int) or pid <= 0:
        return False
    started = process_start_time(pid)
    if started is None:
        return False
    return None if not isinstance(row.get("start_time"), int) else started == row["start_time"]


def launcher_alive(info: dict | None) -> bool:
    if not info or not isinstance(info.get("launcher_pid"), int):
        return False
    started = process_start_time(info["launcher_pid"])
    return started is not None and started == info.get("launcher_start")


# --- the rules of --out ----------------------------------------------------------------------
def _what_is_there(out: Path) -> str:
    found = [m for m in RUN_MARKERS if (out / m).exists()]
    return ", ".join(found) if found else f"{sum(1 for _ in out.iterdir())} other file(s)"


def same_scenario(out: Path, scenario: Scenario) -> bool:
    """Whether the run in `out` ran this scenario (as its processes read it: scenario.json)."""
    try:
        old = load_scenario(out / "scenario.json")
    except Exception:
        return False
    import json as _json

    from swarm_bus import parse_scenario

    again = parse_scenario(_json.loads(_json.dumps(scenario.raw, sort_keys=True)), scenario.source)
    return scenario_digest(old) == scenario_digest(again)


def prepare_out(out: Path, scenario: Scenario, *, resume: bool = False, force: bool = False,
                command: str = "up") -> dict | None:
    """Check `out` before anything is written; returns the run.json of the run to resume (or None).
    Raises RunFolderError saying what to do instead."""
    if resume and force:
        raise RunFolderError("--resume and --force exclude each other: continue the run, or replace it")
    # `swarm up -d` opens the launcher's own log there before its launcher checks the folder
    used = out.exists() and (not out.is_dir() or any(p.name != LAUNCHER_LOG for p in out.iterdir()))
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out {out}: is a file, not a folder")
    info = read_json(out / RUN_FILE) if out.is_dir() else None
    if used and launcher_alive(info):
        raise RunFolderError(f"{out} is the folder of a run still running (swarm {info.get('swarm_id')}, launcher pid "
                             f"{info.get('launcher_pid')}): stop it first with `swarm down {out}`")
    if not used:
        if resume:
            raise RunFolderError(f"--resume: {out} holds no run to continue")
        return None
    if force:
        if not any((out / m).exists() for m in RUN_MARKERS):
            raise RunFolderError(f"--force: {out} does not look like a run folder ({_what_is_there(out)}): "
                                 f"not deleting it; choose another --out")
        shutil.rmtree(out)
        return None
    if resume:
        if command != "up":
            raise RunFolderError(f"--resume: swarm {command} runs in one process and cannot continue a run; "
                                 f"use --force to replace {out}")
        if info is None or not info.get("swarm_id"):
            raise RunFolderError(f"--resume: {out} has no {RUN_FILE} saying which swarm ran it; "
                                 f"use --force to replace it")
        if not same_scenario(out, scenario):
            raise RunFolderError(f"--resume: {out} ran another scenario (or other overrides) than this one; "
                                 f"give the same scenario and overrides, or --force to replace it")
        world = read_json(out / "world.json") or {}
        if world.get("outcome") == "completed":
            raise RunFolderError(f"--resume: the run in {out} completed (world.json outcome completed): nothing to "
                                 f"continue; its report is {out / 'report.json'}")
        return info
    resume_advice = "add --resume to continue that same run, " if command == "up" else ""  # sim cannot resume
    raise RunFolderError(f"--out {out} already holds a run ({_what_is_there(out)}): {resume_advice}--force to "
                         f"replace it, or choose another folder")


# --- what the launcher writes ------------------------------------------------------------------
def write_run(out: Path, **fields) -> dict:
    """Create or update run.json (the launcher's own pid and start time the first time)."""
    path = out / RUN_FILE
    info = read_json(path) or {}
    if "launcher_pid" not in fields and info.get("launcher_pid") != os.getpid():
        fields.update(launcher_pid=os.getpid(), launcher_start=process_start_time(os.getpid()))
    info.update(fields)
    info["updated"] = time.time()
    _write_json(path, info)
    return info


_START_TIMES: dict[tuple, int | None] = {}  # (name, incarnation, pid) -> its start time: read once, not every second


def _start_time(name: str, child) -> int | None:
    key = (name, child.incarnation, child.pid)
    if key not in _START_TIMES:
        _START_TIMES[key] = process_start_time(child.pid)
    return _START_TIMES[key]


def write_processes(out: Path, sup, tick: int = -1) -> None:
    """processes.json from the supervisor's children (read by `swarm ps`)."""
    rows = {}
    for name, c in list(sup.children.items()):
        last = c.exits[-1] if c.exits else None
        if c.running:
            state = "paused" if c.paused else "running"
        elif c.popen is None:
            state = "not started"
        else:
            state = "exited"
        rows[name] = {"pid": c.pid or None, "incarnation": max(c.incarnation, 0), "incarnations": c.incarnation + 1,
                      "state": state, "exits": len(c.exits), "start_time": _start_time(name, c) if c.running else None,
                      "unexpected_exits": sum(1 for e in c.exits if not e.expected),
                      "last_exit": None if last is None else {"returncode": last.returncode, "reason": last.reason}}
    _write_json(out / PROCESSES_FILE, {"tick": tick, "updated": time.time(), "processes": rows})


# --- finding a run by what the user typed ------------------------------------------------------
def find_run(run: str, root: str | Path = RUNS_ROOT) -> Path:
    """RUN is a run folder, or the swarm id or folder name of a run under runs/."""
    p = Path(run)
    if (p / RUN_FILE).exists():
        return p
    base = Path(root)
    if (base / run / RUN_FILE).exists():
        return base / run
    for d in list_runs(base):
        info = read_json(d / RUN_FILE) or {}
        if info.get("swarm_id") == run:
            return d
    raise RunFolderError(f"no run {run!r}: not a run folder (with {RUN_FILE}), nor a run id or folder name under "
                         f"{base}/ (`swarm ps` lists them)")


def list_runs(root: str | Path = RUNS_ROOT) -> list[Path]:
    base = Path(root)
    if not base.is_dir():
        return []
    runs = [d for d in base.iterdir() if (d / RUN_FILE).exists()]
    return sorted(runs, key=lambda d: (read_json(d / RUN_FILE) or {}).get("started_wall", 0))


def run_state(out: Path) -> str:
    """running (its launcher is alive), or how it ended."""
    info = read_json(out / RUN_FILE) or {}
    if launcher_alive(info):
        return "running"
    if info.get("state") == "ended":
        code = info.get("exit_code")
        if info.get("outcome") == "stopped":  # by `swarm down` (exit 0) or Ctrl-C (130)
            return "stopped" if code == 0 else f"stopped (exited {code})"
        return "ok" if code == 0 else f"exited {code}"
    if info.get("state") == "failed":  # the launcher could not record it (its folder's disk was full)
        return f"disk full (exited {info.get('exit_code')})" if info.get("disk_full") else f"failed (exited {info.get('exit_code')})"
    return "gone (launcher killed)"
