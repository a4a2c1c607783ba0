"""The compose verbs around a run: `swarm up -d`, `swarm config`, `swarm ps`, `swarm logs`, `swarm down`,
and `swarm fault RUN ...` (the run's bus address and cli credential, for monitor.fault_main).

A run is known by its folder (run.json, processes.json, logs/: deploy/_runs.py), so these
commands need no bus and no daemon: `ps` reads the files the launcher keeps current,
`logs` reads the logs its supervisor writes, `down` signals the launcher (SIGTERM: it stops
robots and world, lets the monitor write its report, and writes report.json).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from swarm_bus.runtime import wait_until

from . import _runs
from .supervisor import log_file_name

PY = sys.executable
DETACH_START_SECONDS = 60.0  # how long `up -d` waits for its launcher to write run.json
LAUNCHER_LOG = _runs.LAUNCHER_LOG
FOLLOW_POLL = 0.2
_STAMP = re.compile(r"^(\d\d:\d\d:\d\d\.\d\d\d) ")


# --- up -d ---------------------------------------------------------------------------------------
def child_argv(args, out: Path, swarm_id: str, resume: bool) -> list[str]:
    """The `swarm up` command line of a detached run's launcher (the checks of --out are done)."""
    argv = [PY, "-m", "deploy.cli", "up", args.scenario, "--out", str(out), "--run-id", swarm_id, "--no-progress"]
    for g in args.scale:
        argv += ["--scale", g]
    for item in args.set:
        argv += ["--set", item]
    for flag in ("seed", "ticks"):
        if getattr(args, flag) is not None:
            argv += [f"--{flag}", str(getattr(args, flag))]
    if args.mode is not None:
        argv += ["--time-mode", args.mode]
    for flag in ("router", "mesh", "insecure", "no_fork_server"):
        if getattr(args, flag):
            argv.append(f"--{flag.replace('_', '-')}")
    argv += ["--start-timeout", str(args.start_timeout)]
    if args.live is not None:
        argv += ["--live", str(args.live)]
    for flag in ("connect", "swarm_id", "credentials"):  # joining a router of several hosts
        if getattr(args, flag) is not None:
            argv += [f"--{flag.replace('_', '-')}", str(getattr(args, flag))]
    if resume:
        argv.append("--resume")
    return argv


def detach(args, scenario, out: Path, previous: dict | None) -> int:
    """Start the launcher in a session of its own (it outlives this command and any terminal),
    wait until it has written run.json, print the run id and return."""
    from ._up import make_swarm_id

    swarm_id = (previous or {}).get("swarm_id") or args.swarm_id or make_swarm_id(scenario)
    out.mkdir(parents=True, exist_ok=True)
    log = open(out / LAUNCHER_LOG, "ab")
    try:
        p = subprocess.Popen(child_argv(args, out, swarm_id, previous is not None), stdin=subprocess.DEVNULL,
                             stdout=log, stderr=subprocess.STDOUT, start_new_session=True, close_fds=True,
                             env=dict(os.environ, PYTHONUNBUFFERED="1", COLUMNS="160"))
    finally:
        log.close()
    deadline = time.monotonic() + DETACH_START_SECONDS
    while time.monotonic() < deadline:
        info = _runs.read_json(out / _runs.RUN_FILE) or {}
        if info.get("launcher_pid") == p.pid and info.get("swarm_id") == swarm_id:
            try:
                print(f"{swarm_id}\nstarted run {swarm_id} in the background (launcher pid {p.pid}), folder {out}\n"
                      f"  swarm ps {swarm_id}    swarm logs -f {swarm_id}    swarm down {swarm_id}", flush=True)
            except BrokenPipeError:  # `swarm up -d | head -1`: the run goes on all the same
                pass
            return 0
        if p.poll() is not None:
            break
        time.sleep(0.05)
    code = p.poll()
    tail = (out / LAUNCHER_LOG).read_text(errors="replace")[-3000:]
    if code is None:
        os.killpg(p.pid, signal.SIGTERM)
        print(f"swarm up -d: the launcher wrote no {_runs.RUN_FILE} within {DETACH_START_SECONDS:.0f}s; stopped it. "
              f"Its output:\n{tail}", file=sys.stderr)
        return 1
    print(f"swarm up -d: the launcher exited with code {code} before the run started. Its output:\n{tail}",
          file=sys.stderr)
    return code or 1


# --- config ----------------------------------------------------------------------------------------
def config_main(args) -> int:
    from . import _scenarios

    sc = _scenarios.resolve(args.scenario, scale=args.scale, seed=args.seed, ticks=args.ticks, mode=args.mode,
                            sets=args.set)
    sys.stdout.write(json.dumps(sc.raw, indent=2, sort_keys=True) + "\n")
    return 0


# --- ps --------------------------------------------------------------------------------------------
def _table(rows: list[list[str]], head: list[str]) -> str:
    widths = [max(len(str(r[i])) for r in [head, *rows]) for i in range(len(head))]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(r, widths)).rstrip() for r in [head, *rows]]
    return "\n".join(lines) + "\n"


def _run_folder(verb: str, run: str | None) -> Path | None:
    """The run folder `run` names (or the newest), or None after saying why on stderr."""
    try:
        return _runs.find_run(run)
    except _runs.RunFolderError as e:
        print(f"swarm {verb}: {e}", file=sys.stderr)
        return None


def ps_main(args) -> int:
    if args.run is None:
        runs = _runs.list_runs()
        if not runs:
            print(f"no runs under {_runs.RUNS_ROOT}/")
            return 0
        rows = []
        for d in runs:
            info = _runs.read_json(d / _runs.RUN_FILE) or {}
            started = info.get("started_wall")
            rows.append([info.get("swarm_id", "?"), info.get("scenario", "?"), _runs.run_state(d),
                         time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(started)) if started else "?", str(d)])
        sys.stdout.write(_table(rows, ["RUN", "SCENARIO", "STATE", "STARTED", "FOLDER"]))
        return 0
    d = _run_folder("ps", args.run)
    if d is None:
        return 2
    info = _runs.read_json(d / _runs.RUN_FILE) or {}
    procs = _runs.read_json(d / _runs.PROCESSES_FILE) or {}
    state = _runs.run_state(d)
    print(f"run {info.get('swarm_id')} ({info.get('scenario')}): {state}, tick {procs.get('tick', -1)}, folder {d}")
    rows = []
    gone = state != "running"
    for name, r in sorted((procs.get("processes") or {}).items(), key=lambda kv: _natural(kv[0])):
        st = r.get("state", "?")
        if gone and st in ("running", "paused"):
            # as last written by a launcher that is gone: its children die with it, as a rule
            alive = _runs.child_alive(r)
            st = "gone" if alive is False else (st if alive else f"{st}?")
        last = r.get("last_exit") or {}
        rows.append([name, str(r.get("pid") or ""), str(r.get("incarnations", "")), st, str(r.get("exits", 0)),
                     f"{last.get('returncode')}: {last.get('reason')}" if last else ""])
    sys.stdout.write(_table(rows, ["PROCESS", "PID", "INCARNATIONS", "STATE", "EXITS", "LAST EXIT"]))
    return 0


def _natural(name: str) -> tuple:
    return (name.startswith("robot/"), [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)])


# --- logs ------------------------------------------------------------------------------------------
def _log_files(d: Path, process: str | None) -> list[Path]:
    logs = d / "logs"
    if process is None:
        return sorted(logs.glob("*.log")) if logs.is_dir() else []
    if process == "launcher":
        return [d / LAUNCHER_LOG]
    candidates = [process, f"robot/{process}"]
    for c in candidates:
        f = logs / log_file_name(c)
        if f.exists():
            return [f]
    known = sorted(p.name[:-4] for p in logs.glob("*.log")) if logs.is_dir() else []
    raise _runs.RunFolderError(f"no log of {process!r} in {logs} (there are: {', '.join(known) or 'none'}"
                               f"{', launcher' if (d / LAUNCHER_LOG).exists() else ''})")


def _merged(lines_by_file: list[list[str]]) -> list[str]:
    """Lines of several logs in the order of their time stamps (a stable merge: lines of one
    file without a stamp stay after the line before them)."""
    keyed = []
    for fi, lines in enumerate(lines_by_file):
        last = ""
        for li, line in enumerate(lines):
            m = _STAMP.match(line)
            last = m.group(1) if m else last
            keyed.append((last, fi, li, line))
    keyed.sort()
    return [k[3] for k in keyed]


def logs_main(args) -> int:
    d = _run_folder("logs", args.run)
    if d is None:
        return 2
    try:
        files = _log_files(d, args.process)
    except _runs.RunFolderError as e:
        print(f"swarm logs: {e}", file=sys.stderr)
        return 2
    offsets: dict[Path, int] = {}

    def read_new() -> list[list[str]]:
        out = []
        for f in (files if args.process is not None else _log_files(d, None)):
            try:
                with open(f, "rb") as fh:
                    fh.seek(offsets.get(f, 0))
                    data = fh.read()
            except OSError:
                continue
            # only whole lines: a line being written is printed once it is complete
            cut = data.rfind(b"\n") + 1
            offsets[f] = offsets.get(f, 0) + cut
            out.append(data[:cut].decode(errors="replace").splitlines())
        return out

    from swarm_bus.counters import LOG_MARK

    counters = LOG_MARK + "{"  # each process's counters every few seconds: most of a log, for the report

    def emit() -> None:
        for line in _merged(read_new()):
            if args.bus_stats or counters not in line:
                sys.stdout.write(line + "\n")
        sys.stdout.flush()

    emit()
    if not args.follow:
        return 0
    info = _runs.read_json(d / _runs.RUN_FILE) or {}
    try:
        while _runs.launcher_alive(info):
            time.sleep(FOLLOW_POLL)
            emit()
        time.sleep(FOLLOW_POLL)
        emit()  # what the last processes wrote as they stopped
    except KeyboardInterrupt:
        return 0
    return 0


# --- down ------------------------------------------------------------------------------------------
def down_main(args) -> int:
    d = _run_folder("down", args.run)
    if d is None:
        return 2
    info = _runs.read_json(d / _runs.RUN_FILE) or {}
    sid = info.get("swarm_id", d.name)
    if not _runs.launcher_alive(info):
        print(f"run {sid} is not running ({_runs.run_state(d)}); report: {d / 'report.json'}")
        return 0
    pid = info["launcher_pid"]
    (d / _runs.DOWN_FILE).write_text(f"{time.time()}\n")
    print(f"stopping run {sid} (launcher pid {pid}) ...", flush=True)
    os.kill(pid, signal.SIGTERM)
    gone = lambda: not _runs.launcher_alive(info)  # noqa: E731
    if not wait_until(gone, args.timeout, poll=0.1):
        # a second signal makes the launcher stop every process at once (deploy/_up.py)
        os.kill(pid, signal.SIGTERM)
        wait_until(gone, 10, poll=0.1)
    if _runs.launcher_alive(info):
        print(f"swarm down: the launcher of {sid} (pid {pid}) did not stop within {args.timeout + 10:.0f}s",
              file=sys.stderr)
        return 1
    rep = _runs.read_json(d / "report.json")
    if rep is None:
        print(f"swarm down: run {sid} stopped, but it wrote no report.json (see {d / LAUNCHER_LOG})", file=sys.stderr)
        return 1
    print(f"stopped run {sid} at tick {(rep.get('launcher') or {}).get('last_tick')}; outcome {rep.get('outcome')}; "
          f"report: {d / 'report.json'}")
    if rep.get("outcome") in ("stopped", "ok"):  # ok: it reached its end as it was asked to stop
        return 0
    for p in rep.get("problems", []):
        if isinstance(p, dict):
            print(f"problem: {p.get('code')}: {p.get('message')}", file=sys.stderr)
    return 1


# --- fault RUN ---------------------------------------------------------------------------------------
def fault_argv(argv: list[str]) -> list[str] | None:
    """`swarm fault RUN KIND [TARGET] ...` as monitor.fault_main's own form (`KIND [TARGET] ...
    --swarm-id SID --connect ENDPOINT [--zenoh-mode client] [the cli credential]`), from the run
    folder's run.json and credentials/; argv unchanged when it starts with a fault kind or a flag.
    None after saying why on stderr (exit 2)."""
    from swarm_bus import FAULT_KINDS, security

    if not argv or argv[0] in FAULT_KINDS or argv[0].startswith("-"):
        return argv
    run, rest = argv[0], argv[1:]
    d = _run_folder("fault", run)
    if d is None:
        return None
    given = [a for a in rest if a.split("=")[0] in ("--swarm-id", "--connect")]
    if given:
        print(f"swarm fault: {given[0].split('=')[0]} goes with the form without a run; {run} says the run "
              f"(its swarm id and endpoint come from {d / _runs.RUN_FILE})", file=sys.stderr)
        return None
    info = _runs.read_json(d / _runs.RUN_FILE) or {}
    sid = info.get("swarm_id")
    if not _runs.launcher_alive(info):
        print(f"swarm fault: run {sid or run} is not running ({_runs.run_state(d)})", file=sys.stderr)
        return None
    endpoint = info.get("endpoint")
    if not sid or not endpoint:
        print(f"swarm fault: run {sid or run} has no endpoint in {d / _runs.RUN_FILE} yet (still starting?)",
              file=sys.stderr)
        return None
    out = [*rest, "--swarm-id", sid, "--connect", endpoint]
    if info.get("topology") != "peer mesh":  # every other topology has a router for its clients
        out += ["--zenoh-mode", "client"]
    folder = info.get("credentials")
    folder = Path(folder) if folder else (d / "credentials")
    if (folder / "acl.json").is_file():  # none: an --insecure run
        try:
            out += security.load_credentials(folder).session_flags("cli")
        except (ValueError, OSError) as e:
            print(f"swarm fault: the credentials of run {sid}: {e}", file=sys.stderr)
            return None
    elif info.get("credentials"):
        print(f"swarm fault: run {sid} uses the credentials in {folder}, which are not there", file=sys.stderr)
        return None
    return out


# --- the verbs' arguments ----------------------------------------------------------------------------
def _add_config(sub) -> None:
    from ._verbs import add_scenario_flags

    cfg = sub.add_parser("config")
    cfg.add_argument("scenario")
    cfg.add_argument("--scale", action="append", default=[], metavar="GROUP=N")
    add_scenario_flags(cfg)
    cfg.set_defaults(func=config_main)


def _add_ps(sub) -> None:
    ps = sub.add_parser("ps")
    ps.add_argument("run", nargs="?", default=None, metavar="RUN", help="run folder, run id (swarm id) or folder name")
    ps.set_defaults(func=ps_main)


def _add_logs(sub) -> None:
    lg = sub.add_parser("logs")
    lg.add_argument("run", metavar="RUN")
    lg.add_argument("process", nargs="?", default=None, metavar="PROCESS",
                    help="robot/r3 (or r3), world, monitor, supervisor-launched router/live, or launcher")
    lg.add_argument("-f", "--follow", action="store_true", help="keep printing new lines until the run ends")
    lg.add_argument("--bus-stats", action="store_true",
                    help="also the processes' message-counter lines (bus_stats {...}, every 5 s), hidden by default")
    lg.set_defaults(func=logs_main)


def _add_down(sub) -> None:
    dn = sub.add_parser("down")
    dn.add_argument("run", metavar="RUN")
    dn.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the run to stop (default 60)")
    dn.set_defaults(func=down_main)


VERBS = {"config": _add_config, "ps": _add_ps, "logs": _add_logs, "down": _add_down}
