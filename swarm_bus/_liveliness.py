"""Who is alive, per Zenoh liveliness tokens: a second signal beside ALLIANCE's tau-timeout.

A token disappears 2-3 ms after a process crashes (the kernel closes its
socket) but only after about 0.75 x the lease when it hangs, so this catches
crashes, not hangs or partitions: the agents still need tau.

This module is pure (no Zenoh): :class:`AliveSet` is fed by
``Bus.watch_alive(alive_set)`` and read from any thread.
"""

from __future__ import annotations

import threading
import time
from typing import Callable


class AliveSet:
    """A thread-safe set of the process names whose liveliness token is present.

    Call it as ``alive_set(name, alive)`` (the ``Bus.watch_alive`` callback
    signature). ``on_change(name, alive)``, if given, runs after each real change,
    on the caller's (Zenoh's) thread: keep it short.
    """

    def __init__(self, on_change: Callable[[str, bool], None] | None = None) -> None:
        self._alive: set[str] = set()
        self._cond = threading.Condition()
        self._on_change = on_change
        self.changes = 0  # real changes seen (repeated PUT/DELETE of the same state are not changes)
        self.last_change: dict[str, tuple[bool, float]] = {}  # name -> (alive, time.monotonic())

    def __call__(self, name: str, alive: bool) -> None:
        with self._cond:
            if (name in self._alive) == alive:
                return
            if alive:
                self._alive.add(name)
            else:
                self._alive.discard(name)
            self.changes += 1
            self.last_change[name] = (alive, time.monotonic())
            self._cond.notify_all()
        if self._on_change is not None:
            self._on_change(name, alive)

    def __contains__(self, name: object) -> bool:
        with self._cond:
            return name in self._alive

    def __len__(self) -> int:
        with self._cond:
            return len(self._alive)

    def names(self, role: str | None = None) -> set[str]:
        """A copy of the alive names, optionally only those of one role ('robot', 'world', ...)."""
        with self._cond:
            if role is None:
                return set(self._alive)
            return {n for n in self._alive if n == role or n.startswith(role + "/")}

    def robots(self) -> set[str]:
        """Ids (not process names) of the alive robots: {'r0', 'r3'}."""
        return {n[len("robot/"):] for n in self.names("robot")}

    def wait_for(self, name: str, alive: bool = True, timeout: float = 10.0) -> bool:
        """Block until `name` is alive (or gone, with alive=False); False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: (name in self._alive) == alive, timeout)

    def wait_count(self, role: str | None, count: int, timeout: float = 10.0) -> bool:
        """Block until at least `count` processes (of `role`) are alive; False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: len(self._names_locked(role)) >= count, timeout)

    def _names_locked(self, role: str | None) -> set[str]:
        if role is None:
            return self._alive
        return {n for n in self._alive if n == role or n.startswith(role + "/")}

    def __repr__(self) -> str:
        return f"AliveSet({sorted(self.names())})"
