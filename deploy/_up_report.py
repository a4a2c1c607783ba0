"""report.json at the end of `swarm up`: the monitor's report (or one rebuilt from its trace),
with the world's own account, every incarnation's message counters, the refused logins, and
the space held for it from the start so that a run folder that fills up still gets it.

The launcher's verdict on it is deploy/_run_end.py's; this module reads and writes the files."""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path

from swarm_bus.disk import describe_space, reserve, write_atomic

from ._child import log_file_name

# Space held from the start for what the launcher writes last (report.json, run.json, processes.json),
# freed just before: measured, a report takes ~6 kB plus ~3 kB per robot (15 kB with 3 robots, 38 kB
# with 12 and 3 faults); this is twice that, and a page or two for each small file.
RESERVE_FILE = "report.json.reserve"
RESERVE_BASE, RESERVE_PER_ROBOT, RESERVE_PER_FAULT = 64 * 1024, 8 * 1024, 2 * 1024
WORLD_FIELDS = ("outcome", "mode", "ticks_run", "ticks_per_s", "deadline_misses", "deadline_misses_per_robot",
                "deadline_miss_ticks", "robot_ticks", "late_commands_per_robot", "commands_missing_per_robot",
                "ticks_without_sensors_per_robot", "external_bodies", "barrier_timeouts", "faults_applied",
                "resumed_from", "refused", "forged")


def reserve_space(out: Path, scenario) -> None:
    """Hold the space report.json, run.json and processes.json take at the end (RESERVE_FILE)."""
    reserve(out / RESERVE_FILE, RESERVE_BASE + RESERVE_PER_ROBOT * len(scenario.robots)
            + RESERVE_PER_FAULT * len(scenario.faults))


def release_reserve(out: Path) -> None:
    with contextlib.suppress(OSError):
        (out / RESERVE_FILE).unlink()


def monitor_report(out: Path, scenario) -> tuple[dict, bool]:
    """The monitor's report.json, or one rebuilt from trace.rec when it died before writing it,
    or the launcher's own; and whether the monitor wrote it."""
    path = out / "report.json"
    report: dict = {}
    if path.exists():
        try:
            report = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            report = {"report_error": "report.json written by the monitor could not be read"}
    monitor_wrote = bool(report) and "cmommt" in report
    if not monitor_wrote and (out / "trace.rec").exists():
        try:  # the trace holds what it scored
            import monitor as monitor_pkg

            report, _ = monitor_pkg.rebuild_report(out, scenario)
            report["report_source"] = "rebuilt from trace.rec by the launcher (the monitor wrote no report)"
        except Exception as e:  # a broken trace still ends in a report
            report = {"report_error": f"could not rebuild from trace.rec: {type(e).__name__}: {e}"}
    if not report:
        report = {"scenario": scenario.name, "complete": False,
                  "note": "the monitor wrote no report; this one is the launcher's"}
    return report, monitor_wrote


def world_account(out: Path) -> dict | None:
    """The world's own account (world.json): outcome, deadline misses (realtime), barrier timeouts."""
    try:
        w = json.loads((out / "world.json").read_text())
        return {k: w[k] for k in WORLD_FIELDS if k in w}
    except (OSError, json.JSONDecodeError, TypeError):
        return None


def recover_counters(report: dict, out: Path, processes: list[str], own_stats: dict | None) -> None:
    """Every process's message counters in report.messages: an incarnation whose bus_stats
    event the monitor never got (killed, or the monitor was gone) from its log's last
    bus_stats line (swarm_bus.counters); `own_stats`: the launcher's own session's."""
    from monitor.report import messages_summary
    from swarm_bus import counters as _counters

    msgs = report.get("messages") if isinstance(report.get("messages"), dict) else {}
    by = msgs.get("by_process") if isinstance(msgs.get("by_process"), dict) else {}
    per: dict[str, dict] = {}
    sources: dict[str, str] = {}
    for name, row in by.items():
        if isinstance(row, dict):
            per[name] = {-1: {k: row.get(k, 0) for k in _counters.COUNT_FIELDS}}  # already summed
            sources[name] = str(row.get("source", "bus_stats"))
    for name in sorted(processes):
        if not (name == "world" or name.startswith("robot/")):
            continue
        reported = set((by.get(name) or {}).get("incarnations_reported") or [])
        try:
            logged = _counters.from_log((out / "logs" / log_file_name(name)).read_text(errors="replace"))
        except OSError:
            continue
        if name == "world":  # the world counts its incarnations by its resumes; the log by its starts
            logged = {k: dict(v, incarnation=k) for k, v in logged.items()}
        added = {k: v for k, v in logged.items() if k not in reported}
        if not added:
            continue
        per.setdefault(name, {}).update(added)
        sources[name] = "log" if not reported else "bus_stats+log"
    if own_stats is not None:  # the launcher's own session (the supervisor)
        per["supervisor"] = {0: _counters.counters(own_stats, final=True)}
        sources["supervisor"] = "launcher"
    if not per:
        return
    summary = messages_summary(per, sources)
    for name, row in summary["by_process"].items():
        old = by.get(name) or {}
        row["incarnations_reported"] = sorted(set(old.get("incarnations_reported") or [])
                                              | {k for k in per[name] if k >= 0})
    report["messages"] = dict(msgs, **summary)


def add_denials(report: dict, hub_log, router_denied: Path | None, at: str) -> None:
    """report.json's `denied` ({who: count}) and `denied_reasons`: the logins the hub (the
    launcher's own session, `hub_log`) or the router process (its `router_denied` file) refused."""
    from swarm_bus import denials as _denials

    counter = _denials.DenialCounter()
    if hub_log is not None:
        hub_log.sync()
        counter.merge(hub_log.counter.counts())
        if hub_log.copy_error:  # its logins were still counted; only the copy stopped
            report["hub_log_error"] = f"the hub's Zenoh log was cut short: {hub_log.copy_error}"
    if router_denied is not None:
        counter.merge(_denials.read_counts(router_denied))
    counts = counter.counts()
    if counts["denied"]:
        report.update(counts)
        report["denied_at"] = at


def save_report(out: Path, report: dict) -> None:
    """report.json into the space reserved at the start; if even that is short, one with the
    verdict only; if not even that, the verdict on stderr."""
    path = out / "report.json"
    release_reserve(out)
    text = json.dumps(report, indent=2, sort_keys=True, default=str)
    try:
        write_atomic(path, text)
        return
    except OSError as e:
        error = e
    short = {k: report[k] for k in ("scenario", "seed", "mode", "ticks", "ticks_planned", "end_reason", "outcome",
                                    "problems", "notes", "launcher_problems", "launcher", "report_source")
             if k in report}
    short["truncated"] = (f"only the verdict: the whole report ({len(text)} bytes) could not be written "
                          f"({error.strerror}, {describe_space(out)}); `swarm report` rebuilds it from trace.rec")
    try:
        write_atomic(path, json.dumps(short, indent=2, sort_keys=True, default=str))
        return
    except OSError as e:
        error = e
    print(f"swarm up: cannot write {path}: {error}; the verdict: outcome {report.get('outcome')}", file=sys.stderr)
    for p in report.get("problems", []):
        if isinstance(p, dict):
            print(f"problem: {p.get('code')}: {p.get('message')}", file=sys.stderr)
