"""A lockstep link that carries one message per tick: the world's sensors to a robot, a
robot's commands to the world.

The receiver takes every message at its physical arrival, so nobody waits for one that
the impairment rules lose or delay: `arrive` asks the engine (ImpairmentEngine.decide_tick,
the same seeded draw deploy/sim.py makes) whether and how many ticks later the message is
delivered, and `deliver(t)` hands over what is due at tick t. The message that is due and
newest by its own tick wins; one no newer than what was delivered before is stale (a
receiver with timestamps discards it), and none means the receiver has nothing this tick:
a robot without sensors does not act, a world without a command applies the body's
on_missing_command rule.

Pure: no Zenoh.
"""

from __future__ import annotations

import heapq
import itertools
from collections import Counter
from typing import Any

import msgspec

from ._impairment import ImpairmentEngine

MAX_IN_FLIGHT = 4096  # messages a link holds at most (a latency rule of 1e6 ticks must not grow it forever)


class TickLink:
    """One (src, key) stream into one receiver's ImpairmentEngine, decided per message tick.

    `tally`: an object with Counters ``dropped``, ``delayed_count`` and ``duplicated`` (a
    Bus has them) that the link's decisions are counted in, under `kind`; None: only the
    link's own ``stats``."""

    def __init__(self, engine: ImpairmentEngine, src: str, key: str, kind: str = "", tally: Any = None):
        self.engine = engine
        self.src = src
        self.key = key
        self.kind = kind
        self.tally = tally
        self._in_flight: list = []  # (due tick, order, message)
        self._order = itertools.count()
        self._newest_arrived = -1  # a message of a tick already taken is a repeat of it
        self._newest_delivered = -1
        self.counts: Counter[str] = Counter()

    def arrive(self, msg) -> None:
        """Take the message of tick `msg.tick` as it physically arrives (once per tick)."""
        tick = msg.tick
        if tick <= self._newest_arrived:
            self.counts["repeated"] += 1
            return
        self._newest_arrived = tick
        engine = self.engine
        delays = engine.decide_tick(self.src, self.key, tick) if engine.active else [0.0]
        if not delays:
            self._count("dropped", "dropped")
            return
        if len(delays) > 1:
            self._count("duplicated", "duplicated", len(delays) - 1)
        for d in delays:
            if d > 0:
                self._count("delayed", "delayed_count")
            heapq.heappush(self._in_flight, (tick + int(d), next(self._order), msg))
        while len(self._in_flight) > MAX_IN_FLIGHT:
            self._in_flight.remove(max(self._in_flight))
            heapq.heapify(self._in_flight)
            self.counts["overflow"] += 1

    def deliver(self, tick: int):
        """The newest message due at or before `tick` that is newer than any delivered
        before; None when there is none (lost, still in flight, or only stale copies)."""
        best = None
        flight = self._in_flight
        while flight and flight[0][0] <= tick:
            msg = heapq.heappop(flight)[2]
            if msg.tick <= self._newest_delivered or (best is not None and msg.tick <= best.tick):
                self.counts["stale"] += 1
                continue
            best = msg
        if best is None:
            return None
        self._newest_delivered = best.tick
        self.counts["delivered"] += 1
        return best

    def _count(self, name: str, tally_attr: str, n: int = 1) -> None:
        self.counts[name] += n
        if self.tally is not None:
            getattr(self.tally, tally_attr)[self.kind] += n

    @property
    def in_flight(self) -> int:
        return len(self._in_flight)


def deliver_all(links: dict, tick: int) -> dict:
    """Each link's delivery of `tick`, keyed as `links` is (a link with nothing for it: absent);
    the world's command round and `swarm sim` take a tick's commands alike."""
    out = {}
    for key, link in links.items():
        if link.in_flight:
            message = link.deliver(tick)
            if message is not None:
                out[key] = message
    return out


def restamped(delivered, current):
    """The sensors a robot acts on at the tick of `current` (the message that arrived now):
    the content of `delivered` (perhaps older, held up by a latency rule), stamped with the
    current tick and time, so that its command answers the tick the world waits for."""
    if delivered is current or delivered.tick == current.tick:
        return delivered
    return msgspec.structs.replace(delivered, tick=current.tick, time=current.time,
                                   activity_seqs=current.activity_seqs)
