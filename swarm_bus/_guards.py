"""Receiver checks that need memory: tick windows and incarnation steps (pure, no Zenoh).

A receiver never lets one message move it far: a tick far ahead of its own, or an
incarnation far above the last one heard, is refused (the bus counts it) instead of
"latest wins". A buggy driver, a clock glitch and an outsider look the same here.

A real jump (a process that was down, a world resumed while this one was away) is
not lost for good: a jump is refused once and believed when the next message from
the same source continues it (within the window of the refused one; for the world's
clock also the same tick again: a held barrier repeats its Clock(paused)). A one-off
forgery never gets that confirmation; a sender that keeps forging a consistent
stream is what only the transport's access control stops (docs/security.md).

The first tick a new receiver hears is its reference: it has nothing to compare with.
"""

from __future__ import annotations

from typing import Callable

from ._messages import INCARNATION_STEP, TICK_WINDOW
from ._present import mask_fits, present_from_mask

TICK_AHEAD = "tick ahead of the window"
INCARNATION_JUMP = "incarnation jump"
MASK_BEYOND = "present_mask beyond the scenario's robots"
BOTH_FORMS = "robots_present and present_mask both given"


def tick_window(mode: str, realtime_hz: float = 10.0) -> int:
    """How many ticks ahead of its own a receiver accepts: TICK_WINDOW in lockstep (every
    process is within a tick of the world); two seconds of ticks in realtime, where robots
    act on their own clocks and a slow one lags."""
    if mode == "lockstep":
        return TICK_WINDOW
    return max(TICK_WINDOW, int(2 * realtime_hz))


class TickWindow:
    """The receiver's reference tick and the check of a new tick against it."""

    def __init__(self, ahead: int = TICK_WINDOW, repeat_confirms: bool = False):
        self.ahead = ahead
        # A stream that repeats a tick on purpose (the world's Clock(paused) while a barrier
        # holds) may confirm a jump by the same tick; others only by a later one.
        self.repeat_confirms = repeat_confirms
        self.ref: int | None = None
        self._pending: int | None = None

    def follow(self, ref: int | None) -> None:
        """Move the reference up to another stream's (confirmed) reference of the same sender."""
        if ref is not None and (self.ref is None or ref > self.ref):
            self.ref = ref

    def forget(self) -> None:
        """No reference any more (this process was stopped): the next tick heard is the new one."""
        self.ref = None
        self._pending = None

    def check(self, tick: int) -> str | None:
        """None (accepted; the reference moves up to `tick`) or the reason it is refused.
        Ticks behind are accepted: a world resumed from a checkpoint repeats ticks."""
        ref = self.ref
        if ref is None or tick <= ref + self.ahead:
            if ref is None or tick > ref:
                self.ref = tick
            self._pending = None
            return None
        pending = self._pending
        if pending is not None and (pending < tick or (self.repeat_confirms and pending == tick)) \
                and tick <= pending + self.ahead:
            self.ref = tick  # the jump continues: believed
            self._pending = None
            return None
        self._pending = tick
        return TICK_AHEAD

    def ahead_of(self, tick: int) -> bool:
        """True when `tick` is beyond the window of the reference (no state change)."""
        return self.ref is not None and tick > self.ref + self.ahead


class ActivityGuard:
    """Checks an Activity broadcast: a robot of the scenario, on its own key, under its own
    name, a seq that belongs to its incarnation (bus seq_base = incarnation << 32), an
    incarnation that rises by at most INCARNATION_STEP (a larger jump needs a second
    broadcast of that incarnation), and a tick within a window.

    Lockstep (the default): the window of the receiver's own tick (`now_tick()`: None when
    the receiver has none yet), since every process counts the world's ticks. Realtime
    (``per_source=True``): the window of that robot's own stream, whose first broadcast of
    each incarnation is its reference. A realtime robot's tick is its own driver's counter,
    so teammates that boot minutes apart differ by thousands of ticks, and against the
    receiver's tick every broadcast of the later one would be refused (a live teammate presumed dead).
    A glitch (one far-future tick) is still refused until the stream continues it.

    An accepted broadcast's `present_mask` (robots_present as a bitmap over `robot_ids`, the
    scenario's list: swarm_bus/_present.py) becomes its robots_present again; one that sets a
    bit beyond the scenario's robots, or comes with a robots_present list too, is refused. A
    TeammateActivity (robots_present undecoded: no robot acts on it) keeps its mask, bounded."""

    def __init__(self, robot_ids, now_tick: Callable[[], int | None] = lambda: None, ahead: int = TICK_WINDOW,
                 step: int = INCARNATION_STEP, per_source: bool = False):
        self.order = tuple(robot_ids)  # the scenario's robot list: present_mask's bit i is robot i
        self.index = {rid: i for i, rid in enumerate(self.order)}
        self.robots = frozenset(self.order)
        self.now_tick = now_tick
        self.ahead = ahead
        self.step = step
        self.per_source = per_source
        self.incarnation: dict[str, int] = {}
        self._pending: dict[str, tuple[int, int]] = {}  # robot -> (incarnation, seq) of a refused jump
        self._ahead: dict[str, int] = {}  # robot -> its newest tick heard beyond this receiver's window
        self._streams: dict[str, tuple[int, TickWindow]] = {}  # per_source: robot -> (incarnation, its window)

    def __call__(self, msg, key: str) -> str | None:
        why = self._check(msg, key)
        if why is None and msg.present_mask:
            why = self._present(msg)
        return why

    def _present(self, msg) -> str | None:
        listed = msg.robots_present
        if type(listed) is not list:  # TeammateActivity: a msgspec.Raw, b"\x90" when empty
            if len(listed) > 1:
                return BOTH_FORMS
            return None if mask_fits(msg.present_mask, len(self.order)) else MASK_BEYOND
        if listed:
            return BOTH_FORMS
        try:
            msg.robots_present = present_from_mask(msg.present_mask, self.order)
        except ValueError:
            return MASK_BEYOND
        msg.present_mask = ""  # as it was sent: the list (what an in-process run's monitor gets)
        return None

    def _check(self, msg, key: str) -> str | None:
        rid = msg.robot
        if rid not in self.robots:
            return "robot not in the scenario"
        if msg.src != "robot/" + rid or not key.endswith("/robot/" + rid + "/activity"):
            return "src or key is not the robot's own"
        inc = msg.incarnation
        if msg.seq >> 32 != inc:
            return "seq does not belong to the incarnation"
        if self.per_source:
            return self._check_incarnation(rid, inc, msg.seq) or self._own_stream(rid, inc, msg.tick)
        now = self.now_tick()
        if now is not None and msg.tick > now + self.ahead and not self._receiver_behind(rid, msg.tick):
            return TICK_AHEAD
        return self._check_incarnation(rid, inc, msg.seq)

    def _own_stream(self, rid: str, inc: int, tick: int) -> str | None:
        known, window = self._streams.get(rid, (-1, None))
        if window is None or inc > known:  # a new incarnation (a reboot) starts a stream of its own
            window = TickWindow(self.ahead)
            self._streams[rid] = (inc, window)
        now = self.now_tick()
        if window.ahead_of(tick) and now is not None and tick <= now + self.ahead:
            # the receiver's own (confirmed) tick is there too: the whole run moved on (a realtime
            # router outage), not this stream alone
            window.follow(tick)
            return None
        return window.check(tick)

    def _check_incarnation(self, rid: str, inc: int, seq: int) -> str | None:
        known = self.incarnation.get(rid, 0)
        if inc <= known + self.step:
            if inc > known:
                self.incarnation[rid] = inc
            self._pending.pop(rid, None)
            return None
        pending = self._pending.get(rid)
        if pending is not None and pending[0] == inc and seq > pending[1]:
            self.incarnation[rid] = inc  # a second broadcast of that incarnation: a real restart we missed
            del self._pending[rid]
            return None
        self._pending[rid] = (inc, seq)
        return INCARNATION_JUMP

    def _receiver_behind(self, rid: str, tick: int) -> bool:
        """True when another robot's broadcasts are beyond the window too, at about the same
        tick: then it is this receiver that is behind (back from a pause: its reference is
        stale, and its backlog of teammates' broadcasts can come before the world's clocks,
        since Zenoh orders messages per sender only), not one teammate that is ahead. One
        robot's far-future ticks (a buggy driver, or an outsider under that name) still
        find no second robot there and are refused; several names at once are the ACL's."""
        self._ahead[rid] = tick
        return any(other != rid and abs(t - tick) <= self.ahead for other, t in self._ahead.items())
