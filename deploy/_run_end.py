"""The launcher's end-of-run decision, pure: what an exit means (a crash, a monitor to restart,
a service gone, a full disk), when the wait for the monitor's report after the end is over,
and the run's verdict and exit code from the exit records, the faults and the monitor's report.

No Zenoh, no processes, no files: `swarm up` (deploy/_up.py) gathers the facts and calls these."""

from __future__ import annotations

import signal
from dataclasses import dataclass
from pathlib import Path

from ._child import CRASH_TICK, log_file_name

STALL_SECONDS = 120.0  # no tick progress for this long (wall) = the run is stuck
END_GRACE_SECONDS = 90.0  # how long the monitor may take for its report and plots after the end
LATE_MONITOR_SECONDS = 15.0  # a monitor (re)started after the end, live this long: SIGTERM makes it write
SERVICE_EXIT_GRACE = 1.0  # a service's exit may be heard this long before the end that explains it
MONITOR_RESTARTS = 3  # unexpected monitor exits restarted by the launcher before the run fails
SERVICES = ("world", "monitor", "router")


def exit_action(name: str, expected: bool, returncode: int, *, disk_full_exit: int, interrupted: bool,
                failed: bool, monitor_restarts: int) -> str:
    """What the launcher does about one exit: "disk_full" (it stopped for a full run folder: no
    restart into it), "restart_monitor" (a monitor that crashed mid-run comes back and appends to
    the same trace), "service_exit" (a service gone by itself: a failure unless the end explains
    it), or "" (nothing)."""
    if returncode == disk_full_exit:
        return "disk_full"
    if expected:
        return ""
    if name == "monitor" and not interrupted and not failed and monitor_restarts < MONITOR_RESTARTS:
        return "restart_monitor"
    return "service_exit" if name in SERVICES else ""


def service_failure(service_exits: list, ended: bool, now: float, log_dir: Path) -> str:
    """The run's failure for a service that went away by itself before the end, once the end
    message has had SERVICE_EXIT_GRACE to arrive after it ("" when none did)."""
    for at, name, record in service_exits:
        if not ended and now - at > SERVICE_EXIT_GRACE:
            return (f"{name} exited unexpectedly with code {record.returncode} "
                    f"(see {log_dir / log_file_name(name)})")
    return ""


@dataclass(frozen=True)
class MonitorView:
    """What the end-of-run wait needs to know of the monitor process."""

    running: bool
    live: bool  # its liveliness token is there
    started_at: float  # monotonic time of its latest start
    restart_pending: bool  # a restart_after timer will start it again


def end_wait_over(monitor: MonitorView, end_seen_at: float, report_ready: bool, now: float) -> bool:
    """After the end: the run is over once the monitor has written its report, is gone (and not
    coming back), was started after the end and has had LATE_MONITOR_SECONDS, or the grace ran out."""
    gone = not monitor.running and not monitor.restart_pending
    late = (monitor.running and monitor.live and monitor.started_at > end_seen_at
            and now - monitor.started_at > LATE_MONITOR_SECONDS)
    return gone or report_ready or late or now - end_seen_at > END_GRACE_SECONDS


def relay_end_due(monitor: MonitorView, end_seen_at: float, relayed_at: float, now: float) -> bool:
    """A monitor (re)started around the end may have missed Clock(end): relay the world's once a
    second, from a second after both the end and its start, until it says it is done."""
    return (monitor.running and monitor.live and now - max(end_seen_at, monitor.started_at) > 1.0
            and now - relayed_at > 1.0)


def stall(last_progress: float, now: float, tick: int) -> str:
    """The failure of a run whose ticks stopped ("" while they go on)."""
    return f"no progress for {STALL_SECONDS:.0f}s at tick {tick}" if now - last_progress > STALL_SECONDS else ""


def crashes(unplanned_exits: list[tuple[float, dict]], end_seen_at: float | None, process_reports: list,
            placed: set[str]) -> list[dict]:
    """report.json's `crashes`: every exit of a process that nobody asked for (no fault, no
    restart, no stop at the end or by `swarm down`), here or on another host's `swarm node`
    (its ProcessReport, which the monitor recorded). An exit with code 0 by itself within a
    second of the end is the end of the run, heard after the exit."""
    rows = [row for at, row in unplanned_exits
            if row["exit_code"] != 0 or end_seen_at is None or at < end_seen_at - 1.0]
    for r in process_reports or []:
        if (isinstance(r, dict) and r.get("event") == "exited" and not r.get("expected")
                and r.get("target") in placed and r.get("returncode") != 0):
            detail = str(r.get("detail", ""))  # "unexpected (crashed at tick N): ERROR" (deploy/_child.exit_detail)
            said = CRASH_TICK.search(detail.encode())
            rows.append({"process": r["target"], "incarnation": r.get("incarnation", 0),
                         "tick": int(said.group(1)) if said else r.get("tick", -1),
                         "exit_code": r.get("returncode"), "error": detail.partition(": ")[2]})
    return rows


def stopped_by(interrupted: bool, down_asked: bool, stop_signal: int) -> str:
    """Who stopped the run before its end ("" when nobody did)."""
    if not interrupted:
        return ""
    if down_asked:
        return "swarm down"
    return "Ctrl-C" if stop_signal == signal.SIGINT else signal.Signals(stop_signal).name


def process_rows(exits: dict[str, list[dict]], incarnations: dict[str, int]) -> dict:
    """report.json's `processes`: each process's incarnations and exit records."""
    return {name: {"incarnations": incarnations[name], "exits": recs,
                   "unexpected_exits": sum(1 for r in recs if not r["expected"])}
            for name, recs in exits.items()}


def add_refusals(report: dict, own: dict) -> None:
    """report.json's `refusals`: the world's (from world.json) merged in, and the launcher's
    own session's (`own`: its bus stats) under "supervisor"."""
    w = report.get("world") or {}
    if isinstance(w, dict) and (w.get("refused") or w.get("forged")):
        r = report.setdefault("refusals", {}).setdefault("world", {})
        for name in ("refused", "forged"):
            merged = dict(r.get(name) or {})
            for k, n in (w.get(name) or {}).items():
                merged[k] = max(n, merged.get(k, 0))
            r[name] = merged
    if own.get("refused") or own.get("forged"):
        report.setdefault("refusals", {})["supervisor"] = {"refused": own["refused"], "forged": own["forged"]}


def launcher_problems(report: dict, *, monitor_wrote: bool, controls_done: list[dict], disk_full: str,
                      failure: str) -> list[dict]:
    """The problems only the launcher knows: a monitor lost with nobody to write its report, a
    process control nobody applied (a forged one), refused logins, a full disk, its own failure."""
    from monitor.report import assess_denials

    extra: list[dict] = []
    if not monitor_wrote:
        mon = report.get("processes", {}).get("monitor", {})
        last = (mon.get("exits") or [{}])[-1]
        extra.append({"code": "monitor_lost", "message": f"the monitor exited ({last.get('returncode')}: "
                      f"{last.get('reason', 'never started')}) with no successor to write the report"
                      + ("; report.json is rebuilt from trace.rec" if "report_source" in report else "")})
    requests = {f.get("request") for f in report.get("faults", []) if isinstance(f, dict) and f.get("request")}
    for c in controls_done:
        if c["request"] not in requests:
            extra.append({"code": "unrequested_process_control",
                          "message": f"the supervisor carried out {c['action']} {c['target']} (request {c['request']}, "
                                     f"src {c['src']!r}) that the monitor never applied: a forged control (only the "
                                     f"transport's access control stops it, docs/security.md)"})
    extra += assess_denials(report)
    if disk_full:
        extra.append({"code": "disk_full", "message": disk_full})
    if failure and failure != f"disk full: {disk_full}":
        extra.append({"code": "launcher_failure", "message": failure})
    return extra


def decide(report: dict, scenario, problems: list[dict], loop_code: int) -> int:
    """report.json's `outcome` and `problems` (the monitor's verdict with the launcher's
    problems), and the run's exit code: a stop asked for by `swarm down` is 0 when it stopped
    cleanly; any problem makes an exit code 0 a 1."""
    from monitor import with_verdict

    launcher = report["launcher"]
    report["launcher_problems"] = problems
    with_verdict(report, problems, max_missed_share=scenario.monitor["max_missed_share"],
                 links_impaired=bool(scenario.bus.get("impairments")),
                 crashes=scenario.monitor.get("crashes", "problem"),
                 lockstep_misses=scenario.monitor.get("lockstep_misses", "problem"),
                 stopped_by=launcher.get("stopped_by", ""))
    code = loop_code
    if launcher.get("stopped_by") == "swarm down":
        code = 0 if report["outcome"] in ("stopped", "ok") else 1
    launcher["exit_code"] = code = 1 if (report["problems"] and code == 0) else code
    return code
