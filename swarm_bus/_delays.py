"""The copies a latency rule holds back on a Bus (swarm_bus._bus): due at a tick in lockstep
(released as the process reaches it), at a wall time in realtime (a timer thread of its own,
started at the first copy held)."""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections import Counter
from typing import Callable


class HeldCopies:
    def __init__(self, name: str, lockstep: bool, deliver: Callable[[object, object, str], None]):
        self.name = name
        self.lockstep = lockstep
        self._deliver = deliver  # deliver(handler, msg, key): never raises
        self._lock = threading.Lock()
        self._wake = threading.Condition(self._lock)
        self._heap: list = []  # (due, order, handler, msg, key); due is a tick (lockstep) or monotonic seconds
        self._order = itertools.count()
        self.tick = 0  # lockstep: the newest tick the process reached
        self._closed = False
        self._timer: threading.Thread | None = None
        self.count: Counter[str] = Counter()  # copies held, per kind

    def hold(self, delay: float, handler, msg, key: str, base_tick: int | None = None) -> None:
        """Hold a copy: `delay` ticks past the message's tick (lockstep; the receiver's tick
        when the message has none), or `delay` wall seconds (realtime)."""
        with self._lock:
            if self.lockstep:
                due = (self.tick if base_tick is None else base_tick) + max(1, int(round(delay)))
                if due <= self.tick:
                    late = True  # already past its tick here: hand it over now
                else:
                    late = False
                    heapq.heappush(self._heap, (due, next(self._order), handler, msg, key))
                    self.count[msg.KIND] += 1
            else:
                late = False
                heapq.heappush(self._heap, (time.monotonic() + delay, next(self._order), handler, msg, key))
                self.count[msg.KIND] += 1
                if self._timer is None:
                    self._timer = threading.Thread(target=self._timer_loop, name=f"bus-delay-{self.name}", daemon=True)
                    self._timer.start()
                self._wake.notify()
        if late:
            self._deliver(handler, msg, key)

    def _timer_loop(self) -> None:
        while True:
            with self._lock:
                while not self._closed and (not self._heap or self._heap[0][0] > time.monotonic()):
                    timeout = None if not self._heap else max(0.0, self._heap[0][0] - time.monotonic())
                    self._wake.wait(timeout)
                if self._closed:
                    return
                _, _, handler, msg, key = heapq.heappop(self._heap)
            self._deliver(handler, msg, key)

    def advance(self, tick: int) -> None:
        """Lockstep: the process has reached `tick`; deliver what was held until then."""
        due = []
        with self._lock:
            if tick <= self.tick:
                return
            self.tick = tick
            while self._heap and self._heap[0][0] <= tick:
                due.append(heapq.heappop(self._heap))
        for _, _, handler, msg, key in due:
            self._deliver(handler, msg, key)

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._wake.notify_all()
