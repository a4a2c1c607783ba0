"""The end-of-run summary `swarm up` (and `swarm sim`) prints: the report's scores, faults,
detections, takeovers, processes, security and verdict as rich tables; it reads the report only."""

from __future__ import annotations

from pathlib import Path


def _seconds(v) -> str:
    """A latency cell: 9.2, not 9.200000000000001; blank when unknown."""
    if isinstance(v, bool) or v is None:
        return ""
    if isinstance(v, (int, float)):
        return f"{v:.2f}".rstrip("0").rstrip(".") if v == v else str(v)
    return str(v)


def _natural(name: str) -> tuple:
    """robot/r2 before robot/r10; services first."""
    import re

    return (name.startswith("robot/"), [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", name)])


def flatten(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _undo_words(f: dict, by_ident: dict) -> str:
    """An undo the schedule made (a heal, resume, restart, restore at the end of a fault's
    duration) in words: "end of loss from tick 300", not its internal rule id (fault2)."""
    orig = by_ident.get(f.get("undoes"))
    if orig is None:
        return ""
    target = "" if f.get("kind") == "heal" else str(orig.get("target") or "")
    return f"end of {orig.get('kind')}{' ' + target if target else ''} from tick {orig.get('tick', orig.get('at'))}"


def took_part(report: dict) -> int | None:
    """The robots that ran at all: a broadcast heard, or a process started (a robot whose join
    the run never reached did not); None when the report says neither."""
    robots = [r for r in report.get("robots", []) if isinstance(r, str)]
    heard = report.get("broadcasts") if isinstance(report.get("broadcasts"), dict) else {}
    procs = report.get("processes") if isinstance(report.get("processes"), dict) else {}
    if not heard and not procs:
        return None
    started = {n.partition("/")[2] for n, p in procs.items()
               if n.startswith("robot/") and isinstance(p, dict) and p.get("incarnations", 0) >= 1}
    return sum(1 for r in robots if r in heard or r in started)


def print_summary(console, report: dict, out: Path, code: int, failure: str = "", plots_note: str = "") -> None:
    from rich.table import Table

    console.print(_scores_table(Table, report, out))
    faults = [f for f in report.get("faults", []) if isinstance(f, dict)]
    for table in (_faults_table(Table, faults), _detections_table(Table, report)):
        if table is not None:
            console.print(table)
    takeovers = _takeovers_table(Table, report)
    if takeovers is not None:
        console.print(takeovers)
    elif report.get("takeovers_note"):
        console.print(f"takeovers: {report['takeovers_note']}")
    for line in _recovered_lines(report, faults):
        console.print(line)
    if report.get("processes", {}):
        console.print(_processes_table(Table, report["processes"]))
    _print_security(console, report)
    if failure:
        console.print(f"[red]failed:[/red] {failure}")
    _print_verdict(console, report, out, code, plots_note)


def _scores_table(Table, report: dict, out: Path):
    """The run's scores and counts, one level deep."""
    body = {k: v for k, v in report.items() if k not in ("processes", "launcher")}
    # a box-pushing run has no targets: its cmommt.* rows (A = 0) and `targets 0` would only mislead
    box_run = isinstance(body.get("box"), dict)
    # one level deep (cmommt.A, box.progress): the per-robot and per-target detail stays in the file
    top = ("scenario", "seed", "mode", "ticks", "complete") + (() if box_run else ("targets",))
    scores = ("box.",) if box_run else ("cmommt.", "box.")
    flat = {k: v for k, v in flatten(body).items()
            if (k in top or (k.startswith(scores) and k.count(".") == 1)
                or k in ("world.outcome", "world.deadline_misses", "world.barrier_timeouts", "unrecorded_ticks"))
            and (isinstance(v, (int, float, bool)) or (isinstance(v, str) and len(v) < 60))}
    if isinstance(body.get("robots"), list):
        ran = took_part(report)
        n = len(body["robots"])
        # the robots that took part: one whose join the run never reached is in the scenario only
        flat["robots (count)"] = n if ran is None or ran == n else f"{ran} of {n}"
    for name in ("faults", "detections", "undetected", "takeovers"):
        if isinstance(body.get(name), list):
            flat[f"{name} (count)"] = len(body[name])
    keys_sorted = sorted(flat, key=lambda k: (not k.startswith(("cmommt.", "box.")), k))[:40]
    t = Table(title=f"run {report.get('scenario', out.name)}", show_lines=False)
    t.add_column("field")
    t.add_column("value", justify="right")
    for k in keys_sorted:
        v = flat[k]
        t.add_row(k, f"{v:.4g}" if isinstance(v, float) else str(v))
    return t


def _faults_table(Table, faults: list[dict]):
    if not faults:
        return None
    ft = Table(title="faults")
    for c in ("tick", "kind", "target", "result"):
        ft.add_column(c)
    by_ident = {f.get("ident"): f for f in faults if f.get("ident") is not None}
    for f in faults[:20]:
        undo = _undo_words(f, by_ident) if "undoes" in f else ""
        kind, target = str(f.get("kind", "")), str(f.get("target", ""))
        if not undo and kind == "heal" and target.startswith("fault") and target[5:].isdigit():
            undo = _undo_words({"kind": "heal", "undoes": int(target[5:])}, by_ident)  # a heal by hand
        if undo:  # its target is the rule id (fault2) for a heal: say what it ends instead
            kind, target = f"{kind} ({undo})", "" if f.get("kind") == "heal" else target
        ft.add_row(str(f.get("tick", f.get("at", ""))), kind, target, str(f.get("result", "")))
    return ft


def _detections_table(Table, report: dict):
    detections = [d for d in report.get("detections", []) if isinstance(d, dict)]
    if not detections:
        return None
    dt = Table(title="failures noticed by teammates")
    for c in ("robot", "fault tick", "noticed by", "at tick", "latency (s)"):
        dt.add_column(c)
    for d in detections[:20]:
        dt.add_row(str(d.get("robot", "")), str(d.get("fault_tick", "")), str(d.get("detected_by", "")),
                   str(d.get("detected_tick", "")), _seconds(d.get("latency_seconds")))
    return dt


def _takeovers_table(Table, report: dict):
    takeovers = [d for d in report.get("takeovers", []) if isinstance(d, dict)]
    if not takeovers:
        return None
    tt = Table(title="tasks taken over by teammates")
    for c in ("robot", "task", "fault tick", "taken by", "at tick", "latency (s)"):
        tt.add_column(c)
    for d in takeovers[:20]:
        tt.add_row(str(d.get("robot", "")), str(d.get("task", "")), str(d.get("fault_tick", "")),
                   str(d.get("taken_by", "")), str(d.get("taken_tick", "")), _seconds(d.get("latency_seconds")))
    return tt


def _recovered_lines(report: dict, faults: list[dict]) -> list[str]:
    """The recovery: a restarted robot that is broadcasting again as its new incarnation."""
    lines = []
    for f in faults:
        if f.get("kind") in ("restart", "replace") and f.get("result", "ok") == "ok":
            b = report.get("broadcasts", {}).get(str(f.get("target")), {})
            inc = b.get("incarnations") or []
            if len(inc) > 1:
                how = "restarted"
                if f.get("kind") == "replace":  # the seed's GREEN-to-GENGHIS swap: say what it became
                    body_name = (f.get("params") or {}).get("body") or b.get("body")
                    how = f"replaced (body {body_name})" if body_name else "replaced"
                lines.append(f"recovered: {f['target']} {how} at tick {f.get('tick', f.get('at'))} and broadcasting "
                             f"again as incarnation {max(inc)} (last broadcast at tick {b.get('last_tick')})")
    return lines


def _processes_table(Table, procs: dict):
    pt = Table(title="processes")
    for c in ("process", "incarnations", "exits (code: reason)", "unexpected"):
        pt.add_column(c)
    plain = []  # robots with one life that ended with the run: one row for all of them
    listed_robots = False
    for name in sorted(procs, key=_natural):
        p = procs[name]
        if name.startswith("robot/") and p["incarnations"] == 1 and not p["unexpected_exits"]:
            plain.append(name)
            continue
        listed_robots = listed_robots or name.startswith("robot/")
        exits = ", ".join(f"{e['returncode']}: {e['reason']}" for e in p["exits"])
        if len(exits) > 70:
            exits = exits[:67] + "..."
        pt.add_row(name, str(p["incarnations"]), exits, str(p["unexpected_exits"]))
    if plain:
        reasons = sorted({e["reason"] for n in plain for e in procs[n]["exits"]})
        label = plain[0] if len(plain) == 1 else f"{len(plain)} {'other ' if listed_robots else ''}robots"
        pt.add_row(label, "1", ", ".join(reasons)[:70], "0")
    return pt


def _print_security(console, report: dict) -> None:
    sec = (report.get("launcher") or {}).get("security") or {}
    if sec:
        console.print("security: " + (f"{sec.get('authentication')}, ACL enforced by {sec.get('acl_enforced_by')}"
                                      if sec.get("enabled") else f"[yellow]off[/yellow] ({sec.get('reason')})"))
    denied = report.get("denied") if isinstance(report.get("denied"), dict) else {}
    if denied:
        reasons = report.get("denied_reasons") if isinstance(report.get("denied_reasons"), dict) else {}
        console.print(f"[red]denied:[/red] the {report.get('denied_at', 'hub')} refused {sum(denied.values())} login(s): "
                      + ", ".join(f"{k} {n}" for k, n in sorted(denied.items()))
                      + (f" ({', '.join(f'{r} {n}' for r, n in sorted(reasons.items()))})" if reasons else ""),
                      soft_wrap=True)


def _print_verdict(console, report: dict, out: Path, code: int, plots_note: str) -> None:
    """Problems, notes and outcome, where the run's files are, and the exit code."""
    for p in report.get("problems", []):
        if isinstance(p, dict):
            console.print(f"[red]problem:[/red] {p.get('code')}: {p.get('message')}")
    for n in report.get("notes", []):
        if isinstance(n, dict):
            console.print(f"note: {n.get('code')}: {n.get('message')}")
    if report.get("outcome"):
        console.print(f"outcome: {report['outcome']}")
    console.print(f"report: {out / 'report.json'}")
    plots = out / "plots"
    if plots_note:
        console.print(f"plots:  {plots_note}")
    else:
        console.print(f"plots:  {plots}" + ("" if plots.exists() else " (none written)"))
    if (out / "logs").exists():
        console.print(f"logs:   {out / 'logs'}")
    console.print("[green]ok[/green]" if code == 0 else f"[red]exit code {code}[/red]")
