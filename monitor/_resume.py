"""A restarted monitor takes up its run: the previous trace must be this run's (its swarm id and
scenario), and the service's state is rebuilt from what its predecessor recorded."""

from __future__ import annotations

import os
from pathlib import Path

from swarm_bus import Activity, Event, ProcessReport, Truth

from ._faults import REQUEST_BASE, UNDO
from ._replay import credit_event, message_from_record

ANSWERS_KEPT = 8  # barrier answers kept for a world that repeats a tick (resumed from a checkpoint)


class TraceMismatch(Exception):
    """The run folder's trace was written by another swarm or for another scenario: appending to
    it would mix two runs (issue 18: a second `swarm up` into a used folder)."""


def check_same_run(previous, swarm_id: str, digest: str, trace: Path) -> None:
    """Resume only a trace of this swarm id and scenario (its first open record says whose it is)."""
    opened = next((r for r in previous.records if r.get("rec") == "open"), None)
    if opened is None:
        return
    theirs, their_digest = opened.get("swarm_id"), opened.get("scenario_digest")
    if theirs != swarm_id:
        what = f"swarm {theirs!r}"
    elif their_digest is not None and their_digest != digest:
        what = f"another scenario ({opened.get('scenario')!r}, seed {opened.get('seed')})"
    else:
        return
    raise TraceMismatch(f"{trace} is the trace of {what}, not of swarm {swarm_id!r} with this "
                        f"scenario: give the run another folder (swarm up --out, or --force to replace it)")

# --- restart: rebuild the state from what the predecessor recorded ---------


def resume(self, previous) -> None:
    """The service `self` takes up its predecessor's run: its observer, schedule and barrier
    answers from the previous trace, then a gap record and its own open record."""
    last_wall, last_tick = None, -1
    barrier_ticks: list[int] = []
    applied_at: dict[int, list[dict]] = {}
    for rec in previous.records:
        kind = rec.get("rec")
        last_wall = rec.get("wall", last_wall)
        if kind in ("truth", "activity", "event", "process_report"):
            msg = message_from_record(rec)
            if isinstance(msg, Truth):
                self.observer.on_truth(msg, rec.get("wall"))
                last_tick = max(last_tick, msg.tick)
            elif isinstance(msg, Activity):
                self.observer.on_activity(msg, rec.get("wall"))
            elif isinstance(msg, Event):
                credit_event(self.observer, msg, rec.get("key") or "")
            elif isinstance(msg, ProcessReport):
                self.observer.on_process_report(msg.to_fields())
        elif kind == "fault":
            entry = rec.get("fault", {})
            if entry.get("result") != "ok" and entry.get("result") is not None:
                continue
            self.observer.on_fault(entry)
            self.schedule.note_applied(entry)
            applied_at.setdefault(int(entry.get("tick", -1)), []).append(entry)
            if entry.get("ident", 0) > REQUEST_BASE:
                self.schedule.skip_request_idents_to(entry["ident"])
            if entry.get("duration", 0) > 0 and entry.get("kind") in UNDO:
                self.schedule.plan(entry, int(entry.get("tick", 0)))  # re-schedules the undo
            self.last_barrier = max(self.last_barrier, int(entry.get("tick", -1)))
        elif kind == "alive":
            self.observer.on_liveliness(rec.get("process", ""), bool(rec.get("alive")), rec.get("wall"))
        elif kind == "gap":
            self.observer.on_gap(rec)
        elif kind == "barrier":
            if not rec.get("repeat"):
                barrier_ticks.append(int(rec.get("tick", -1)))
            self.last_barrier = max(self.last_barrier, int(rec.get("tick", -1)))
            self.observer.world_tick = max(self.observer.world_tick, self.last_barrier)
    self.observer.suspicions.new_episodes()  # recorded by the predecessor already
    for t in sorted(set(barrier_ticks))[-ANSWERS_KEPT:]:
        self.answers[t] = applied_at.get(t, [])
    if previous.records:
        self.restarted = True
        gap = {"rec": "gap", "wall": self.wall(), "after_wall": last_wall, "after_tick": last_tick,
               "resumed_wall": self.wall(), "torn_bytes": previous.torn_tail_bytes,
               "records_before": len(previous.records)}
        self.writer.append(gap)
        self.observer.on_gap(gap)
    self.writer.append({"rec": "open", "wall": self.wall(), "pid": os.getpid(), "swarm_id": self.swarm_id,
                        "scenario": self.scenario.name, "seed": self.scenario.seed, "mode": self.scenario.mode,
                        "scenario_digest": self.digest, "restart": self.restarted})
