"""A run's trace as the monitor's input again: a recorded message rebuilt and validated, the
records fed to a RunObserver as the live monitor fed it (a restarted monitor takes up its
run so), and `swarm report`'s report.json rebuilt from a run folder's trace alone.

Pure: no bus, no Zenoh.
"""

from __future__ import annotations

from pathlib import Path

import msgpack

import swarm_bus
from swarm_bus import SCHEMA_VERSION, Activity, ClockMessage, Event, Message, ProcessReport, Truth, decode, keys

from ._record import ScanResult
from .report import RunObserver, with_verdict


def msg_record(msg: Message, key: str, wall: float) -> dict:
    m = msg.to_fields()
    m["k"], m["src"], m["seq"] = msg.KIND, msg.src, msg.seq
    return {"rec": msg.KIND, "wall": wall, "key": key, "m": m}


def message_from_record(rec: dict) -> Message | None:
    """Rebuild a recorded message (validated again); None when it does not decode."""
    m = rec.get("m")
    if not isinstance(m, dict):
        return None
    try:
        return decode(msgpack.packb(dict(m, v=SCHEMA_VERSION), use_bin_type=True))
    except swarm_bus.InvalidMessage:
        return None


# The report fields only the live monitor process knows (its own bus, its writer, its schedule):
# a report rebuilt from the trace leaves them out (or, for the record, says what it read).
LIVE_ONLY_FIELDS = ("monitor_bus", "record", "pending_faults", "messages", "invalid_fault_requests")


# Trace records the monitor writes from what it derived itself (one per suspicion episode,
# from the activity records): input to nobody, or a rebuild would count them twice.
DERIVED_EVENTS = frozenset({"suspicion"})


def credit_event(observer: RunObserver, msg: Event, key: str) -> None:
    """An event counts for the process its key names (key "": the monitor's own record), never
    for the one its payload names: one that names another (source or src) is refused and
    counted against the key's owner, the only principal the ACL lets put there."""
    who = keys.event_process(key) if key else "monitor"
    if who is None:
        return  # not an event key (the subscription is event/**): nobody's
    if msg.source != who or msg.src != who:
        observer.on_misnamed(who, msg.KIND, msg.source if msg.source != who else msg.src)
        return
    observer.on_event(who, msg.name, msg.fields)


def _feed_message(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    msg = message_from_record(rec)
    if isinstance(msg, Truth):
        observer.on_truth(msg, rec.get("wall"))
        info["last_tick"] = max(info["last_tick"], msg.tick)
    elif isinstance(msg, Activity):
        observer.on_activity(msg, rec.get("wall"))
    elif isinstance(msg, Event):
        if msg.name in DERIVED_EVENTS and not rec.get("key"):
            return  # the observer derives these again from the records above
        credit_event(observer, msg, rec.get("key") or "")
    elif isinstance(msg, ProcessReport):
        observer.on_process_report(msg.to_fields())


def _feed_clock(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    msg = message_from_record(rec) if clocks else None
    if isinstance(msg, ClockMessage):
        observer.on_clock(msg.tick, msg.phase, rec.get("wall"))


def _feed_fault(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    entry = rec.get("fault", {})
    if entry.get("result") not in ("ok", None):
        return
    observer.on_fault(entry)
    info["faults"].append(entry)
    info["applied_at"].setdefault(int(entry.get("tick", -1)), []).append(entry)


def _feed_alive(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    observer.on_liveliness(rec.get("process", ""), bool(rec.get("alive")), rec.get("wall"))


def _feed_gap(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    observer.on_gap(rec)


def _feed_barrier(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    tick = int(rec.get("tick", -1))
    if rec.get("repeat"):
        info["repeats"] += 1
    else:
        info["barrier_ticks"].append(tick)
    if clocks:
        observer.on_clock(tick, "barrier", rec.get("wall"))
    else:
        observer.world_tick = max(observer.world_tick, tick)


def _feed_open(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    info["open"] = info["open"] or rec


def _feed_close(observer: RunObserver, rec: dict, info: dict, clocks: bool) -> None:
    info["close"] = rec


# One handler per record kind (the trace's "rec" field); a kind not here is nobody's input.
_FEEDERS = {"truth": _feed_message, "activity": _feed_message, "event": _feed_message,
            "process_report": _feed_message, "clock": _feed_clock, "fault": _feed_fault, "alive": _feed_alive,
            "gap": _feed_gap, "barrier": _feed_barrier, "open": _feed_open, "close": _feed_close}


def feed_records(observer: RunObserver, records, *, clocks: bool = True) -> dict:
    """Feed recorded records to `observer` as the live monitor fed it; returns what the records
    say about the monitor itself (last wall and tick, barrier ticks, applied faults per tick,
    the open/close records). `clocks`: replay barrier and end clocks too (a rebuild; a restarted
    monitor takes them from the live world instead)."""
    info: dict = {"last_wall": None, "last_tick": -1, "barrier_ticks": [], "repeats": 0, "applied_at": {},
                  "faults": [], "open": None, "close": None}
    for rec in records:
        info["last_wall"] = rec.get("wall", info["last_wall"])
        kind = rec.get("rec")
        feed = _FEEDERS.get(kind) if isinstance(kind, str) else None  # a torn record's kind may be anything
        if feed is not None:
            feed(observer, rec, info, clocks)
    return info


def rebuild_report(run_dir: str | Path, scenario: swarm_bus.Scenario | None = None) -> tuple[dict, ScanResult]:
    """report.json from a run folder's trace.rec alone (`swarm report`): the same score, faults,
    detections and verdict as the monitor's own report, so a lost monitor loses no score."""
    from ._record import scan

    run = Path(run_dir)
    if scenario is None:
        scenario = swarm_bus.load_scenario(run / "scenario.json")
    res = scan(run / "trace.rec")
    observer = RunObserver(scenario)
    info = feed_records(observer, res.records)
    opened, closed = info["open"] or {}, info["close"] or {}
    extra = {"swarm_id": opened.get("swarm_id", ""), "end_reason": closed.get("reason", "no close record (monitor lost)"),
             "trace": "trace.rec", "barriers_answered": len(info["barrier_ticks"]), "barriers_repeated": info["repeats"],
             "rebuilt_from_trace": {"records": len(res.records), "torn_tail_bytes": res.torn_tail_bytes,
                                    "corrupt": [dict(c) for c in res.corrupt]}}
    report = observer.report(extra=extra)
    trace_problems = [{"code": "trace_corrupt", "message": f"trace.rec: {c['bytes']} bad bytes at offset {c['offset']}"}
                      for c in res.corrupt]
    with_verdict(report, trace_problems)
    return report, res
