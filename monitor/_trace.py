"""`swarm trace FILE`: print or export a recorded trace (monitor.trace_main)."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from typing import Any, Sequence, TextIO

from ._record import scan


# What the monitor writes (its own records and the messages it records by their KIND)
RECORD_KINDS = ("activity", "alive", "barrier", "clock", "close", "command", "event", "fault", "fault_request", "gap",
                "open", "process_report", "sensors", "truth")


def record_kind(rec: dict) -> str:
    return str(rec.get("rec", "?"))


def _flat(rec: dict) -> dict[str, Any]:
    """One level of keys: the message's fields are lifted next to rec/wall; nested values become JSON."""
    out: dict[str, Any] = {}
    for k, v in rec.items():
        if k == "m" and isinstance(v, dict):
            for mk, mv in v.items():
                out.setdefault(mk, mv)
        else:
            out[k] = v
    return {k: (json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else v) for k, v in out.items()}


def _summary(rec: dict, start_wall: float | None = None) -> str:
    """One line: wall seconds since the run's first record, then the kind and the fields
    that say what happened (the tick among them)."""
    kind = record_kind(rec)
    m = rec.get("m") if isinstance(rec.get("m"), dict) else {}
    wall = rec.get("wall", 0)
    when = f"+{wall - start_wall:.3f}s" if start_wall is not None and isinstance(wall, (int, float)) else f"{wall:.3f}"
    parts = [when, kind]
    if m:
        parts.append(str(m.get("src", "")))
        for f in ("tick", "phase", "robot", "task", "name", "event", "target", "op", "kind"):
            if f in m and m[f] not in ("", None):
                parts.append(f"{f}={m[f]}")
    else:
        for k, v in rec.items():
            if k not in ("rec", "wall"):
                text = json.dumps(v, sort_keys=True) if isinstance(v, (dict, list)) else str(v)
                parts.append(f"{k}={text}")  # whole: a value cut mid-JSON is unreadable
    return " ".join(parts)


def _arena_radius(folder) -> float:
    """The run's arena radius from its scenario.json, for /scene's rim (swarm live's default, 5000, else)."""
    try:
        r = json.loads((folder / "scenario.json").read_text()).get("world", {}).get("arena_radius")
    except (OSError, ValueError, AttributeError):
        r = None
    return float(r) if isinstance(r, (int, float)) and not isinstance(r, bool) and r > 0 else 5000.0


def trace_main(argv: Sequence[str] | None = None, out: TextIO | None = None) -> int:
    out = out or sys.stdout
    ap = argparse.ArgumentParser(prog="swarm trace", description="Print or export a run's trace.rec")
    ap.add_argument("file", help="a trace.rec file (or a run folder holding one)")
    ap.add_argument("--kind", action="append", default=[], help="only records of this kind (truth, activity, fault, gap, event, alive, ...); repeatable")
    fmt = ap.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="one JSON object per line")
    fmt.add_argument("--csv", action="store_true", help="CSV with one column per field (nested values as JSON)")
    fmt.add_argument("--mcap", default=None, metavar="FILE",
                     help="write the trace as MCAP (one channel per kind, JSON schemas, run-clock times) for Foxglove")
    ap.add_argument("--tail", type=int, default=None, metavar="N", help="only the last N records (after --kind)")
    args = ap.parse_args(argv)
    from pathlib import Path

    path = Path(args.file)
    if path.is_dir():
        path = path / "trace.rec"
    if not path.exists():
        print(f"swarm trace: {path}: no such file", file=sys.stderr)
        return 2
    res = scan(path)
    if not res.records and res.size > 0:
        print(f"swarm trace: {path}: not a trace (no record frames in its {res.size} bytes; a trace.rec "
              "starts with b'SWR1')", file=sys.stderr)
        return 2
    known = set(RECORD_KINDS) | {record_kind(r) for r in res.records}
    unknown = [k for k in args.kind if k not in known]
    if unknown:
        print(f"swarm trace: --kind {unknown[0]!r}: no such record kind; the kinds are {', '.join(sorted(known))}",
              file=sys.stderr)
        return 2
    start_wall = next((r["wall"] for r in res.records if isinstance(r.get("wall"), (int, float))), None)
    recs = [r for r in res.records if not args.kind or record_kind(r) in args.kind]
    if args.tail is not None:
        recs = recs[-args.tail:] if args.tail > 0 else []
    if args.mcap:
        from ._mcap import McapMissing, scene_available, to_mcap

        try:
            counts = to_mcap(recs, args.mcap, metadata={"trace": str(path)}, arena_radius=_arena_radius(path.parent))
        except McapMissing as e:
            print(f"swarm trace: {e}", file=sys.stderr)
            return 2
        out.write(f"wrote {args.mcap}: {sum(counts.values())} messages on {len(counts)} channels "
                  f"({', '.join(f'/{k} {n}' for k, n in sorted(counts.items()))})\n")
        if not scene_available():
            out.write("no /scene: it needs foxglove-sdk (pip install 'alliance-swarm[mcap]')\n")
    elif args.json:
        for r in recs:
            out.write(json.dumps(r, sort_keys=True, default=str) + "\n")
    elif args.csv:
        rows = [_flat(r) for r in recs]
        cols: list[str] = []
        for r in rows:
            for k in r:
                if k not in cols:
                    cols.append(k)
        w = csv.DictWriter(out, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    else:
        for r in recs:
            out.write(_summary(r, start_wall) + "\n")
    for line in damage_lines(res):
        print(f"swarm trace: {path}: {line}", file=sys.stderr)
    return 1 if res.corrupt else 0


def damage_lines(res) -> list[str]:
    """What is wrong with a scanned trace, one line each: corruption in the middle (with its
    offset; records may be missing there) and a torn tail (a write cut by a crash: tolerated)."""
    out = [f"corrupt: {c['bytes']} bytes at offset {c['offset']} are not a record (skipped; records may be lost there)"
           for c in res.corrupt]
    if res.torn_tail_bytes:
        out.append(f"torn tail: the last {res.torn_tail_bytes} bytes (from offset {res.valid_end}) are a cut write, "
                   f"as a crash leaves; tolerated")
    return out
