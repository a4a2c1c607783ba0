"""`swarm report RUN`: rebuild a run folder's report.json from its trace.rec.

The trace holds everything the monitor scored (every truth, broadcast, applied fault,
event and gap), so the report follows from it alone: a monitor that died before writing
its report loses no score. What only the launcher knows (processes, launcher, world,
crashes) is kept from the report.json already there.

Exit codes: 0 the run is ok, 1 it has problems (listed; report.json says the same),
2 no trace or no scenario in the folder.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

# sections the launcher adds to report.json
LAUNCHER_FIELDS = ("processes", "launcher", "world", "crashes", "denied", "denied_reasons", "denied_at")


def report_main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="swarm report", description="Rebuild report.json of a run folder from its trace.rec")
    ap.add_argument("run", help="a run folder (holding trace.rec and scenario.json)")
    ap.add_argument("--stdout", action="store_true", help="print the report as JSON instead of writing report.json")
    args = ap.parse_args(argv)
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
            # the launcher's crashes, judged by the scenario's monitor.crashes as the launcher did
            from swarm_bus import load_scenario

            problems, notes = monitor.assess_crashes(report, load_scenario(run / "scenario.json").monitor["crashes"])
            report["problems"] = report["problems"] + problems
            report["notes"] = report.get("notes", []) + notes
            if problems:
                report["outcome"] = "failed"
        except (OSError, json.JSONDecodeError, AttributeError):
            pass
    text = json.dumps(report, indent=2, sort_keys=True, default=str)
    if args.stdout:
        sys.stdout.write(text + "\n")
    else:
        tmp = old.with_suffix(".json.tmp")
        tmp.write_text(text)
        os.replace(tmp, old)
        c = report.get("cmommt", {})
        print(f"report: {old} rebuilt from {res.valid_end} bytes of trace ({len(res.records)} records): "
              f"{report.get('ticks')} ticks scored, A = {c.get('A', 0):.4f}, outcome {report['outcome']}")
    for p in report["problems"]:
        print(f"problem: {p['code']}: {p['message']}", file=sys.stderr)
    return 0 if report["outcome"] == "ok" else 1
