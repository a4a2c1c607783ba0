"""`swarm report RUN`: rebuild a run folder's report.json from its trace.rec.

The trace holds everything the monitor scored (every truth, broadcast, applied fault,
event and gap), so the report follows from it alone: a monitor that died before writing
its report loses no score. What only the launcher knows (processes, launcher, world,
crashes) is kept from the report.json already there.

The report.json it replaces is kept as report.json.prev (a rebuild may know less than
the monitor did), unless that report.json is itself a rebuild from the trace and a
report.json.prev is there already: rebuilding twice keeps the original. `--out FILE`
writes the rebuild there instead and leaves report.json alone.

Exit codes: 0 the run is ok, 1 it has problems (listed; report.json says the same),
2 no trace or no scenario in the folder, or the report could not be written (nothing changed).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
from pathlib import Path

# sections the launcher adds to report.json
LAUNCHER_FIELDS = ("processes", "launcher", "world", "crashes", "denied", "denied_reasons", "denied_at")


def _add_report(sub) -> None:
    ap = sub.add_parser("report", description="Rebuild report.json of a run folder from its trace.rec")
    ap.add_argument("run", help="a run folder (holding trace.rec and scenario.json)")
    ap.add_argument("--stdout", action="store_true", help="print the report as JSON instead of writing report.json")
    ap.add_argument("--out", default=None, metavar="FILE",
                    help="write the rebuilt report to FILE and leave report.json as it is (default: replace "
                         "report.json, keeping the old one as report.json.prev)")
    ap.set_defaults(func=report_main)


VERBS = {"report": _add_report}


def report_main(args) -> int:
    import monitor
    from swarm_bus import ScenarioError

    run = Path(args.run)
    for need in ("trace.rec", "scenario.json"):
        if not (run / need).exists():
            print(f"swarm report: {run / need}: no such file", file=sys.stderr)
            return 2
    try:
        report, res = monitor.rebuild_report(run)
    except ScenarioError as e:
        print(f"swarm report: {run / 'scenario.json'}: {e}", file=sys.stderr)
        return 2
    for line in monitor.damage_lines(res):
        print(f"swarm report: {run / 'trace.rec'}: {line}", file=sys.stderr)
    old = run / "report.json"
    if old.exists():
        try:
            previous = json.loads(old.read_text())
            for k in LAUNCHER_FIELDS:
                if k in previous and k not in report:
                    report[k] = previous[k]
            # the launcher's own verdict (a lost monitor, a forged process control) still holds
            launcher = [p for p in previous.get("launcher_problems", []) if isinstance(p, dict)]
            if "launcher_problems" in previous:
                report["launcher_problems"] = launcher
            if launcher:
                report["problems"] = launcher + report["problems"]
                report["outcome"] = "failed"
            # what the launcher judged from its own sections (crashes, the world's deadline misses),
            # judged again by the scenario's monitor settings as the launcher did
            from swarm_bus import load_scenario

            sc = load_scenario(run / "scenario.json")
            problems, notes = monitor.assess_crashes(report, sc.monitor["crashes"])
            for more in (monitor.assess_deadlines(report, sc.monitor["max_missed_share"], bool(sc.bus.get("impairments"))),
                         monitor.assess_lockstep_misses(report, sc.monitor["lockstep_misses"])):
                problems, notes = problems + more[0], notes + more[1]
            report["problems"] = report["problems"] + problems
            report["notes"] = report.get("notes", []) + notes
            if problems:
                report["outcome"] = "failed"
            stopped_by = (previous.get("launcher") or {}).get("stopped_by")
            if stopped_by:  # stopped on purpose, as the launcher judged it
                monitor.report.as_stopped(report, stopped_by)
                if previous.get("outcome") == "stopped" and report["outcome"] == "ok":
                    report["outcome"] = "stopped"  # cut short, as the launcher saw: the trace's end may not say so
        except (OSError, json.JSONDecodeError, AttributeError):
            pass
    text = json.dumps(report, indent=2, sort_keys=True, default=str)
    if args.stdout:
        sys.stdout.write(text + "\n")
    else:
        target = Path(args.out) if args.out else old
        try:
            kept = _replace_keeping_previous(target, text, keep=args.out is None)
        except OSError as e:
            from swarm_bus.disk import describe_space

            print(f"swarm report: cannot write {target}: {e.strerror} ({describe_space(target.parent)}); nothing "
                  f"changed (--out FILE writes it elsewhere, --stdout prints it)", file=sys.stderr)
            return 2
        c = report.get("cmommt", {})
        print(f"report: {target} rebuilt from {res.valid_end} bytes of trace ({len(res.records)} records): "
              f"{report.get('ticks')} ticks scored, A = {c.get('A', 0):.4f}, outcome {report['outcome']}"
              + (f"; {kept}" if kept else ""))
    for p in report["problems"]:
        print(f"problem: {p['code']}: {p['message']}", file=sys.stderr)
    return 0 if report["outcome"] in ("ok", "stopped") else 1


def _replace_keeping_previous(path: Path, text: str, keep: bool) -> str:
    """Write `text` to `path` atomically; with `keep`, the report it replaces goes to
    report.json.prev first (see the module's doc). Returns where the previous report is
    kept, said for the user ("" when none was). A failure leaves every file as it was."""
    from swarm_bus.disk import write_atomic

    prev = path.with_name(path.name + ".prev")
    link = prev.with_name(prev.name + ".tmp")
    kept = ""

    def keep_previous() -> None:  # once the new text is safely written, before it replaces the old
        nonlocal kept
        if not (keep and path.exists()):
            return
        try:
            rebuilt = "rebuilt_from_trace" in (json.loads(path.read_text()) or {})
        except (OSError, json.JSONDecodeError, TypeError):
            rebuilt = False
        if rebuilt and prev.exists():
            kept = f"{prev} still holds the report from before the first rebuild"
            return
        with contextlib.suppress(FileNotFoundError):
            link.unlink()
        try:
            os.link(path, link)  # a second name: no space needed
        except OSError:
            shutil.copyfile(path, link)
        os.replace(link, prev)
        kept = f"the report it replaced is {prev}"

    try:
        write_atomic(path, text, before_replace=keep_previous)
    except BaseException:
        with contextlib.suppress(OSError):
            link.unlink()
        raise
    return kept
