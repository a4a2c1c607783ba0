"""Liveness as the robots see it: every "presumed dead" episode, true or false.

The monitor learns of suspicions from what it already records: each activity
broadcast lists the sender's robots_present. When observer i's broadcast drops a
teammate j that i's previous broadcast (of the same incarnation of i) listed, i has
begun to presume j dead at that broadcast's tick. The truth is the fault schedule as
applied: j is *down* from a kill, stop or pause of j until the restart, replace or
resume that brings it back (a restart or replace of a running robot swaps the process
within one barrier: it is never down). An observer back from an outage (restart,
resume) starts afresh: its first list after it drops no one. A suspicion of a down robot is a true
detection, its latency the ticks from the fault to the broadcast; a suspicion of a
robot that is not down is false (a partitioned teammate is live, so cutting it off
counts as false too: the detector cannot tell a silent link from a dead robot).

Ticks, not arrival order, decide: a broadcast that arrives late is judged at its
own tick, so a live run and an in-process run count the same.
"""

from __future__ import annotations

import statistics
from typing import Any

DOWN_KINDS = ("kill", "stop", "pause")
UP_KINDS = ("restart", "replace", "resume", "join")


class SuspicionTracker:
    def __init__(self, tick_seconds: float | None = None) -> None:
        self.tick_seconds = tick_seconds
        self._down: dict[str, list[list]] = {}  # robot -> [[from tick, until tick or None], ...]
        self._last: dict[str, tuple[int, list[str]]] = {}  # observer -> (incarnation, robots_present)
        self.episodes: list[dict] = []
        self._unread = 0

    def on_fault(self, entry: dict) -> None:
        kind, target, tick = entry.get("kind"), entry.get("target", ""), int(entry.get("tick", 0))
        if not target or not isinstance(target, str):
            return
        spans = self._down.setdefault(target, [])
        open_span = spans[-1] if spans and spans[-1][1] is None else None
        if kind in DOWN_KINDS and open_span is None:
            spans.append([tick, None])
        elif kind in UP_KINDS and open_span is not None:
            open_span[1] = tick
        if kind in UP_KINDS:
            # back from an outage its own view was frozen through: its first list afterwards is a
            # new start (the teammates it stopped hearing while stopped are not presumed dead by
            # any detector), as for a new incarnation
            self._last.pop(target, None)

    def down_since(self, robot: str, tick: int) -> int | None:
        for start, end in self._down.get(robot, ()):
            if start <= tick and (end is None or tick < end):
                return start
        return None

    def on_activity(self, observer: str, incarnation: int, tick: int, present: list[str]) -> None:
        prev = self._last.get(observer)
        self._last[observer] = (incarnation, list(present))
        if prev is None or prev[0] != incarnation:
            return  # a new process knows nobody yet: its first list drops no one
        now = set(present)
        for mate in prev[1]:
            if mate in now or mate == observer:
                continue
            since = self.down_since(mate, tick)
            ep: dict[str, Any] = {"observer": observer, "teammate": mate, "tick": tick, "true": since is not None}
            if since is not None:
                ep["fault_tick"] = since
                ep["latency_ticks"] = tick - since
                ep["latency_s"] = self._seconds(tick - since)
            self.episodes.append(ep)

    def new_episodes(self) -> list[dict]:
        """Episodes since the previous call (the monitor writes each one to the trace)."""
        out = self.episodes[self._unread:]
        self._unread = len(self.episodes)
        return out

    def _seconds(self, ticks: int) -> float | None:
        return round(ticks * self.tick_seconds, 6) if self.tick_seconds else None

    def summary(self) -> dict:
        by_pair: dict[str, dict[str, dict[str, int]]] = {"false": {}, "true": {}}
        for ep in self.episodes:
            kind = "true" if ep["true"] else "false"
            row = by_pair[kind].setdefault(ep["observer"], {})
            row[ep["teammate"]] = row.get(ep["teammate"], 0) + 1
        lat = sorted(ep["latency_s"] for ep in self.episodes if ep["true"] and ep.get("latency_s") is not None)
        return {
            "false": sum(1 for ep in self.episodes if not ep["true"]),
            "true": sum(1 for ep in self.episodes if ep["true"]),
            "false_by_pair": {o: dict(sorted(r.items())) for o, r in sorted(by_pair["false"].items())},
            "true_by_pair": {o: dict(sorted(r.items())) for o, r in sorted(by_pair["true"].items())},
            "detection_latency_s": {"p50": statistics.median_low(lat) if lat else None,
                                    "max": lat[-1] if lat else None, "n": len(lat)},
        }
