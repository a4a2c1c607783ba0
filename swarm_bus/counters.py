"""A process's message counters, as they reach report.json (docs/protocol.md, "bus_stats").

Every process publishes them at exit as Event "bus_stats" (source its process name) and
writes the same map to its log as one line ``bus_stats {json}``, every STATS_LOG_SECONDS
and at exit: a process killed with SIGKILL publishes nothing, and the launcher then
recovers its counters from the last such line of each incarnation in its log.

Pure: no Zenoh.
"""

from __future__ import annotations

import json
import logging
import re
import time
from typing import Any, Callable

STATS_EVENT = "bus_stats"
STATS_LOG_SECONDS = 5.0  # wall seconds between the log lines a killed process leaves behind
LOG_MARK = "bus_stats "
# the fields of a bus_stats map that are counts (summed over incarnations in the report)
COUNT_FIELDS = ("sent", "received", "dropped", "dropped_by_impairment", "malformed", "refused",
                "duplicated_by_impairment", "delayed_by_impairment", "handler_errors", "oversize")
_START = re.compile(r"\| --- start incarnation (\d+)")


def counters(stats: dict, incarnation: int = 0, final: bool = False) -> dict:
    """The bus_stats map from ``Bus.stats()``: flat counts only. ``dropped`` is every valid or
    malformed message not handed to the process (impairment, malformed, oversize, refused by its checks);
    ``final``: sent at exit (not a periodic line)."""
    refused = sum(v for v in (stats.get("refused") or {}).values() if isinstance(v, int))
    out: dict[str, Any] = {
        "incarnation": int(incarnation),
        "sent": int(stats.get("sent", 0)),
        "received": int(stats.get("received", 0)),
        "dropped_by_impairment": int(stats.get("dropped_by_impairment", 0)),
        "malformed": int(stats.get("invalid", 0)),
        "oversize": int(stats.get("oversize", 0)),  # over the payload cap, dropped unread
        "refused": int(refused),
        "duplicated_by_impairment": int(stats.get("duplicated_by_impairment", 0)),
        "delayed_by_impairment": int(stats.get("delayed_by_impairment", 0)),
        "handler_errors": int(stats.get("handler_errors", 0)),
        "final": bool(final),
    }
    out["dropped"] = out["dropped_by_impairment"] + out["malformed"] + out["oversize"] + out["refused"]
    return out


class Telemetry:
    """A process's counters over its life, the same for the world, a robot and the monitor: a
    log line every STATS_LOG_SECONDS of `clock` (all a SIGKILLed process leaves behind) and the
    final map at exit, for the caller to publish as Event STATS_EVENT with `final_text`."""

    def __init__(self, stats: Callable[[], dict], incarnation: Callable[[], int], log: logging.Logger,
                 clock: Callable[[], float] = time.monotonic):
        self.stats, self.incarnation, self.log, self.clock = stats, incarnation, log, clock
        self.next_log = 0.0

    def now(self, final: bool = False) -> dict:
        return counters(self.stats(), self.incarnation(), final=final)

    def log_if_due(self) -> None:
        t = self.clock()
        if t >= self.next_log:
            self.next_log = t + STATS_LOG_SECONDS
            self.log.info("%s", log_line(self.now()))

    def final(self, final: bool = True) -> dict:
        """The map at exit, logged (the launcher reads it back if the publication is lost)."""
        c = self.now(final=final)
        self.log.info("%s", log_line(c))
        return c


def final_text(c: dict) -> str:
    return f"received {c['received']}, dropped {c['dropped']} ({c['dropped_by_impairment']} by impairment)"


def log_line(c: dict) -> str:
    return LOG_MARK + json.dumps(c, sort_keys=True, separators=(",", ":"))


def from_log(text: str) -> dict[int, dict]:
    """incarnation -> the last bus_stats map its part of a supervisor log holds (the supervisor
    writes ``--- start incarnation K`` before each start). A line that does not parse is skipped."""
    out: dict[int, dict] = {}
    current = 0
    for line in text.splitlines():
        m = _START.search(line)
        if m:
            current = int(m.group(1))
            continue
        i = line.find(LOG_MARK)
        if i < 0:
            continue
        body = line[i + len(LOG_MARK):].strip()
        if not body.startswith("{"):
            continue
        try:
            c = json.loads(body)
        except json.JSONDecodeError:
            continue
        if isinstance(c, dict):
            c["incarnation"] = current
            out[current] = c
    return out


def total(per_incarnation: dict) -> dict:
    """The counts of a process summed over its incarnations."""
    out = {k: 0 for k in COUNT_FIELDS}
    for c in per_incarnation.values():
        for k in COUNT_FIELDS:
            v = c.get(k, 0)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                out[k] += int(v)
    return out
