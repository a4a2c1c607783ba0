"""The bus: a process's typed view of its Zenoh session.

Publishing encodes with the envelope (src = this process's name, seq per key).
Every received sample is decoded and validated, then passes the impairment
layer; invalid messages are dropped, counted per kind and logged once per
kind, and nothing raises into a Zenoh callback. Handlers run on Zenoh's
receive thread: keep them to microseconds and hand work to your own queue
(one slow handler stalls every subscriber of the session).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import threading
import time
from collections import Counter
from typing import Callable, Iterator

from . import _keys as keys
from ._delays import HeldCopies
from ._forgeries import forgery_watch
from ._impairment import ImpairmentEngine, is_exempt
from ._liveliness import AliveSet
from ._messages import MAX_PAYLOAD, TICK_WINDOW, ImpairmentControl, InvalidMessage, Message, bounded_kind, decode, encode
from ._profile import profiler_for
from ._session import SessionOptions, open_session
from .runtime import wait_until

log = logging.getLogger("swarm_bus")

Handler = Callable[[Message, str], None]
# check(msg, key) -> None to accept, or a short reason (a constant of the caller's code) to refuse
Check = Callable[[Message, str], "str | None"]
_SEQ_LOW = (1 << 32) - 1
_MAX_REASONS = 64  # distinct refusal reasons kept per bus (reasons come from code, not from messages)
# Kinds only the run's services send to steer it: one refused is an intrusion, not noise.
CONTROL_KINDS = frozenset({"clock", "barrier_ack", "impairment", "world_control", "process_control"})
# samples a polled subscription holds before Zenoh's receive path waits for a poll: about 40 s
# of a 100-robot swarm's broadcasts (1/s each), so a poll every 50 ms never lets it fill
POLLED_CAPACITY = 4096
HELD_CONTROLS = 64  # ImpairmentControls held ahead of the tick window at most (see _on_impairment_control)
CONTROL_HOLD_TICKS = 2 * TICK_WINDOW  # ticks handled before a control still ahead of the window is refused
POLL_PAUSE_MIN, POLL_PAUSE_MAX = 0.0002, 0.005  # seconds between polls while wait_seen waits on a polled subscription


class _Payload:
    """Just enough of a zenoh Sample to run raw bytes through a subscription's callback."""

    def __init__(self, data: bytes, kind) -> None:
        self.kind = kind
        self.payload = self
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class Bus:
    def __init__(self, session, swarm_id: str, name: str, *, impairment: ImpairmentEngine | None = None,
                 lockstep: bool = False, listen_impairment_control: bool = True, seq_base: int = 0,
                 sole: bool = False):
        import zenoh

        self._zenoh = zenoh
        self.session = session
        self.swarm_id = keys.check_chunk(swarm_id, "swarm id")
        self.name = name
        self.lockstep = lockstep
        # Seqs on every key start at seq_base + 1. A restarted robot passes incarnation << 32 so
        # that its seqs stay above the previous incarnation's: receivers' highest-seen
        # (wait_seen) and the world's activity_seqs only ever rise (docs/protocol.md, envelope).
        if type(seq_base) is not int or not 0 <= seq_base <= 2**61:
            raise ValueError(f"seq_base {seq_base!r}: allowed values are integers in [0, 2**61]")
        self.seq_base = seq_base
        # sole: the only Bus on its session (a process's, see open_bus). Its subscriptions then take
        # remote samples only: its own publications (every sensors message the world sends, a robot's
        # own activity on the wildcard) are never handed back to it to be decoded and dropped, and a
        # sample under its own name can only be someone else's (watch_forgeries). Buses sharing a
        # session (tests) must hear each other, so it is off by default.
        self.sole = sole
        self._origin = {"allowed_origin": zenoh.Locality.REMOTE} if sole else {}
        self.impairment = impairment or ImpairmentEngine(name, lockstep=lockstep)
        self._publishers: dict[str, object] = {}
        self._pub_slots: dict[str, list] = {}  # key -> [publisher, itertools.count of seqs, last seq, kind]
        self._subs: list[object] = []
        self._tokens: list[object] = []
        self._lock = threading.Lock()
        self.received: Counter[str] = Counter()
        self.invalid: Counter[str] = Counter()
        self.oversize = 0  # payloads over MAX_PAYLOAD, dropped unread (not malformed: never decoded)
        self.dropped: Counter[str] = Counter()  # by impairment
        self.duplicated: Counter[str] = Counter()
        self.handler_errors: Counter[str] = Counter()
        self._logged_invalid: set[str] = set()
        # receiver checks (docs/protocol.md, "Receiver checks"): "kind:reason" -> count
        self.refused: Counter[str] = Counter()
        self._logged_refused: set[str] = set()
        # messages that claim to be from this process on a watched key but were not sent by it
        self.forged: Counter[str] = Counter()
        self._own_seqs: dict[str, set[int]] = {}  # watched key -> seqs published (bounded, see watch_forgeries)
        self._held = HeldCopies(name, lockstep, self._deliver)  # copies a latency rule holds back
        self.delayed_count = self._held.count
        self._closed = False
        # highest seq physically received per (kind, src), before impairment: see wait_seen
        self._seen: dict[tuple[str, str], int] = {}
        self._seen_cond = threading.Condition()
        self._seen_waiters = 0
        # lockstep: the process's newest tick as its receive thread knows it (a robot: its last
        # sensors, kept in arrival order), for the window of ImpairmentControl.tick; None: no check
        self.tick_reference: Callable[[], int | None] | None = None
        # ImpairmentControls ahead of that window, with the tick handled when each came (see
        # _on_impairment_control); released from the receive path and set_tick
        self._held_controls: list = []
        self._control_lock = threading.RLock()
        # SWARM_PROFILE: the process's loop profile (None, the default, costs one test per use)
        self.prof = profiler_for(name)
        if listen_impairment_control:
            # In order: a control holds for every message that arrives after it. On a thread of
            # its own it could be applied after the main thread had polled those (seen: a robot
            # resumed past its lease heard its teammates' broadcasts of the resume tick through
            # the loss rule that the resume's resync had brought it just before them).
            self.subscribe(keys.impairment(swarm_id), self._on_impairment_control, expect=ImpairmentControl,
                           check=self._check_impairment_control, in_order=True)

    # --- publishing --------------------------------------------------------
    def publish(self, key: str, msg: Message) -> None:
        """Send `msg` on `key` (congestion control BLOCK); sets msg.src and msg.seq.
        In lockstep, a message with a `tick` also advances this bus to that tick."""
        if self.lockstep:
            # Publishing for tick t means this process has reached t: release what was
            # delayed until then (the world never calls set_tick itself).
            t = getattr(msg, "tick", None)
            if type(t) is int and t > self._tick:
                self.set_tick(t)
        slot = self._pub_slots.get(key) or self._declare_publisher(key, msg.KIND)
        # next() on an itertools.count is atomic: seqs stay unique per key across threads
        # (two threads racing on one key may put them out of order; one thread never does).
        msg.src = self.name
        msg.seq = seq = next(slot[1])
        own = None if self.sole else self._own_seqs.get(key)
        if own is not None:
            if len(own) > 65_536:
                own.clear()  # bounded; an echo older than that is long delivered
            own.add(seq)
        slot[0].put(encode(msg))
        slot[2] = seq  # what `sent` counts: no per-message counter on this hot path

    @property
    def sent(self) -> Counter:
        """Messages published, per kind (a key carries one kind)."""
        out: Counter[str] = Counter()
        for slot in list(self._pub_slots.values()):
            if slot[2] > self.seq_base:  # a publisher declared ahead (declare_publishers) that sent nothing yet is no kind sent
                out[slot[3]] += slot[2] - self.seq_base
        return out

    def declare_publishers(self, keys_and_kinds) -> None:
        """Declare now the publishers of these (key, kind) pairs, which publish() would declare
        at each key's first message. A process that starts publishing on many keys at once
        (a world's sensors at its first tick: 100 declarations took 60 ms there) does it
        before the clock runs instead."""
        for key, kind in keys_and_kinds:
            self._declare_publisher(key, kind)  # keeps a publisher already declared

    def _declare_publisher(self, key: str, kind: str) -> list:
        with self._lock:
            slot = self._pub_slots.get(key)
            if slot is None:
                pub = self.session.declare_publisher(key, congestion_control=self._zenoh.CongestionControl.BLOCK)
                self._publishers[key] = pub
                slot = self._pub_slots[key] = [pub, itertools.count(self.seq_base + 1), self.seq_base, kind]
            return slot

    # --- subscribing -------------------------------------------------------
    def subscribe(self, key_expr: str, handler: Handler, expect=None, check: Check | None = None, *,
                  in_order: bool = False, own_name: bool = False, impair: bool = True) -> None:
        """handler(msg, key) for every valid message on `key_expr` that the impairment
        layer lets through, on a thread of its own (zenoh-python runs each callback
        subscriber on a Python thread of its own; or the delay timer's). `expect`: a
        Message class (or tuple): anything else on the key is dropped as invalid.
        `check(msg, key)`: the receiver's own checks (src, tick window, incarnation); a
        reason returned refuses the message (counted in `refused`) before anything,
        the highest-seen seqs of wait_seen included, has taken note of it.
        `in_order`: the handler runs on Zenoh's network thread itself, so it is done before
        any sample that arrived after this one reaches any subscription of the session
        (each has its own thread or queue). Only for rare messages with a quick handler: the
        session's receive path waits for it (and for the GIL).
        `own_name` (a sole bus only): deliver samples that carry this process's name too, to
        the check and handler (they cannot be its own), instead of dropping them as echoes.
        `impair=False`: the handler gets every message as it physically arrives and impairs
        it itself (a lockstep TickLink: swarm_bus/_tick_link.py)."""
        # A key without wildcards is the key of every sample: skip str(sample.key_expr).
        fixed_key = None if any(c in key_expr for c in "*$") else key_expr
        callback = self._receiver(handler, expect, fixed_key, check, own_name=own_name and self.sole, impair=impair)
        if self.prof is not None:
            callback = self._timed(callback, "cpu:zenoh_cb:" + (expect.KIND if isinstance(expect, type) else key_expr))
        if in_order:
            callback = self._zenoh.handlers.Callback(callback, indirect=False)
        self._subs.append(self.session.declare_subscriber(key_expr, callback, **self._origin))

    def subscribe_polled(self, key_expr: str, handler: Handler, expect=None, check: Check | None = None,
                         capacity: int = POLLED_CAPACITY, impair: bool = True) -> Callable[[], int]:
        """As subscribe(), but Zenoh's thread only queues the samples (in Rust: no Python, no
        GIL): the returned poll() runs each queued sample through the same decode, checks,
        seqs seen, impairment and handler on the caller's thread, and returns how many. Call
        it often (a full queue of `capacity` samples stalls the session's receive path).
        wait_seen() sees these samples only once polled: pass it the poll. `impair`: as subscribe()'s."""
        fixed_key = None if any(c in key_expr for c in "*$") else key_expr
        on_sample = self._receiver(handler, expect, fixed_key, check, impair=impair)
        sub = self.session.declare_subscriber(key_expr, self._zenoh.handlers.FifoChannel(capacity), **self._origin)
        self._subs.append(sub)
        prof = self.prof
        section = "cpu:polled:" + (expect.KIND if isinstance(expect, type) else key_expr)

        def poll() -> int:
            n = 0
            t0 = time.thread_time() if prof is not None else 0.0
            while not self._closed:
                try:
                    sample = sub.try_recv()
                except Exception:  # undeclared under us (closing)
                    break
                if sample is None:
                    break
                on_sample(sample)
                n += 1
            if prof is not None and n:
                prof.add(section, time.thread_time() - t0)
                prof.count(section, n)
            return n

        return poll

    def subscribe_handoff(self, key_expr: str, put: Callable[[object], None], handler: Handler, expect=None,
                          check: Check | None = None, impair: bool = True) -> Callable[[object], None]:
        """As subscribe(), but Zenoh's thread only calls `put(sample)` (e.g. a SimpleQueue's
        put: C code, no Python frame) to hand the raw sample to the caller's own thread, which
        passes it to the returned receive(sample): the decode, checks, seqs seen, impairment
        and handler run there. For a process whose main thread waits on that queue anyway:
        the sample wakes it once and is decoded where its handler's work runs, warm.
        `impair`: as subscribe()'s."""
        fixed_key = None if any(c in key_expr for c in "*$") else key_expr
        receive = self._receiver(handler, expect, fixed_key, check, impair=impair)
        if self.prof is not None:
            receive = self._timed(receive, "cpu:handoff:" + (expect.KIND if isinstance(expect, type) else key_expr))
        self._subs.append(self.session.declare_subscriber(key_expr, put, **self._origin))
        return receive

    def _timed(self, callback, section: str):
        prof, clock = self.prof, time.thread_time  # CPU of Zenoh's thread: not the waits for the GIL

        def timed(sample) -> None:
            t0 = clock()
            callback(sample)
            prof.add(section, clock() - t0)  # type: ignore[union-attr]

        return timed

    def _receive(self, data: bytes, key: str, handler: Handler, expect, check: Check | None = None) -> None:
        """Decode, validate, count, impair, deliver one payload (what a sample on `key`
        carrying `data` would get). Never raises."""
        self._receiver(handler, expect, key, check)(_Payload(data, self._zenoh.SampleKind.PUT))

    def refuse(self, kind: str, reason: str) -> None:
        """Count (and log once) a valid message that a receiver check refused."""
        tag = f"{bounded_kind(kind)}:{reason}"
        if tag not in self.refused and len(self.refused) >= _MAX_REASONS:
            tag = f"{bounded_kind(kind)}:other"
        self.refused[tag] += 1
        if tag not in self._logged_refused:
            self._logged_refused.add(tag)
            log.warning("%s: refused a %s message: %s (logged once per kind and reason)", self.name, kind, reason)

    def watch_forgeries(self, key_expr: str, keys_published: tuple[str, ...] = ()) -> None:
        """Count messages on `key_expr` that carry this process's name but that it did not
        publish (a seq it never sent on that key, or one delivered twice): what an outsider
        writing our src looks like from here. Only the transport's ACL stops such a message
        reaching others; this makes it seen. `keys_published`: the exact keys this process
        publishes under key_expr (their seqs are remembered from now on)."""
        for k in keys_published:
            self._own_seqs.setdefault(k, set())
        on_sample = forgery_watch(self)
        callback = on_sample if self.prof is None else self._timed(on_sample, "cpu:zenoh_cb:forgery-watch")
        self._subs.append(self.session.declare_subscriber(key_expr, callback, **self._origin))

    def _receiver(self, handler: Handler, expect, fixed_key: str | None, check: Check | None = None,
                  own_name: bool = False, impair: bool = True) -> Callable[[object], None]:
        """The Zenoh callback of one subscription, as one closure over what it needs: it
        runs for every sample, so it avoids every attribute lookup it can. Nothing escapes
        it into Zenoh's thread."""
        name = self.name
        received = self.received
        seen = self._seen
        engine = self.impairment  # fixed for the bus's life; rules change inside it
        put_kind = self._zenoh.SampleKind.PUT

        def on_sample(sample) -> None:
            try:
                if sample.kind != put_kind:
                    return  # DELETE samples carry no payload
                data = sample.payload.to_bytes()
                if len(data) > MAX_PAYLOAD:  # before any decoding work
                    self._count_oversize(len(data), fixed_key or str(sample.key_expr))
                    return
                key = fixed_key or str(sample.key_expr)
                try:
                    msg = decode(data, expect)
                except InvalidMessage as e:
                    self._count_invalid(e)
                    return
                src = msg.src
                if src == name and not own_name:
                    return  # our own publication echoed on a wildcard
                kind = msg.KIND
                received[kind] += 1
                if check is not None:
                    why = check(msg, key)
                    if why is not None:
                        self.refuse(kind, why)
                        return
                # Lock-free: one sender's samples arrive on one link, handled by one thread,
                # and a dict item assignment is atomic; the condition is only touched when
                # someone waits.
                k = (kind, src)
                if msg.seq > seen.get(k, 0):
                    seen[k] = msg.seq
                    if self._seen_waiters:
                        with self._seen_cond:
                            self._seen_cond.notify_all()
                if self._held_controls:  # a control held ahead of the window may be due now
                    self._release_controls()
                if not impair or not engine._active or is_exempt(kind, src):
                    try:
                        handler(msg, key)
                    except Exception:
                        self.handler_errors[kind] += 1
                        log.exception("%s: handler for %s raised", name, kind)
                    return
                self._impaired(msg, key, handler)
            except Exception:  # never let anything escape into Zenoh's thread
                self.handler_errors["callback"] += 1
                log.exception("error in bus callback for %s", fixed_key or "a wildcard subscription")

        return on_sample

    def _impaired(self, msg: Message, key: str, handler: Handler) -> None:
        # Lockstep: the message's own tick picks the rules in force for it and is the base
        # of its delay, so neither depends on when it happened to arrive.
        msg_tick = getattr(msg, "tick", None) if self.lockstep else None
        if msg_tick is not None and type(msg_tick) is not int:
            msg_tick = None
        # The draw hashes the seq within the sender's incarnation (low 32 bits): the same
        # numbers deploy/sim.py gives a restarted robot's broadcasts (1, 2, ...).
        delays = self.impairment.decide(msg.src, key, msg.seq & _SEQ_LOW, self._tick if self.lockstep else time.monotonic(), tick=msg_tick)
        if not delays:
            self.dropped[msg.KIND] += 1
            return
        if len(delays) > 1:
            self.duplicated[msg.KIND] += len(delays) - 1
        for d in delays:
            if d <= 0:
                self._deliver(handler, msg, key)
            else:
                self._held.hold(d, handler, msg, key, msg_tick)

    def _count_oversize(self, size: int, key: str) -> None:
        self.oversize += 1
        if "oversize" not in self._logged_invalid:
            self._logged_invalid.add("oversize")
            log.warning("%s: dropped a payload of %d bytes on %s unread, the cap is %d (logged once)", self.name, size,
                        key[:200], MAX_PAYLOAD)

    def _count_invalid(self, e: InvalidMessage) -> None:
        kind = bounded_kind(e.kind)
        self.invalid[kind] += 1
        if kind not in self._logged_invalid:
            self._logged_invalid.add(kind)
            log.warning("%s: dropped %s (logged once per kind)", self.name, e)

    def _deliver(self, handler: Handler, msg: Message, key: str) -> None:
        try:
            handler(msg, key)
        except Exception:
            self.handler_errors[msg.KIND] += 1
            log.exception("%s: handler for %s raised", self.name, msg.KIND)

    def wait_seen(self, kind: str, seqs: dict[str, int], timeout: float,
                  poll: Callable[[], int] | None = None) -> bool:
        """Block until, for every sender in `seqs`, a `kind` message with seq >= seqs[sender]
        has arrived (whatever the impairment layer then did with it). False on timeout.
        Lockstep uses it so that every robot sees the same broadcasts at the same tick.
        `poll`: the poll() of the polled subscription that receives them (subscribe_polled):
        it is called until they are in, with short sleeps between (nothing else moves the seqs)."""
        def arrived() -> bool:
            return all(self._seen.get((kind, s), 0) >= q for s, q in seqs.items() if s != self.name)

        if poll is not None:
            def polled() -> bool:
                poll()
                return arrived() or self._closed

            return bool(wait_until(polled, timeout, poll=POLL_PAUSE_MIN, max_poll=POLL_PAUSE_MAX)) and arrived()
        with self._seen_cond:
            self._seen_waiters += 1
            try:
                self._seen_cond.wait_for(lambda: arrived() or self._closed, timeout)
                return arrived()
            finally:
                self._seen_waiters -= 1

    def seen(self, kind: str) -> dict[str, int]:
        with self._seen_cond:
            return {src: q for (k, src), q in self._seen.items() if k == kind}

    def set_tick(self, tick: int) -> None:
        """Lockstep: the process has reached `tick`; deliver what was delayed until then."""
        if self._held_controls:
            self._release_controls()
        self._held.advance(tick)

    @property
    def _tick(self) -> int:
        """Lockstep: the newest tick this process reached (set_tick, publish)."""
        return self._held.tick

    def _check_impairment_control(self, msg: Message, key: str) -> str | None:
        """Only the monitor changes link impairments (its tick window is the handler's)."""
        if msg.src != "monitor":
            return "not from the monitor"
        return None

    def _control_ahead(self, tick: int) -> bool:
        """Whether a control of `tick` is ahead of this process's tick window."""
        ref = self.tick_reference() if (self.lockstep and self.tick_reference is not None) else None
        return ref is not None and tick - ref > TICK_WINDOW

    def _on_impairment_control(self, msg: Message, key: str) -> None:
        """In lockstep the monitor sends a control at the barrier of its tick, so one far ahead
        of this process's tick is not one of its controls, and one behind is late: both are
        normal for a process back from a pause (SIGSTOP within its lease), whose backlog brings
        the world's clocks and the monitor's controls in either order (Zenoh orders each
        sender's messages, not two senders' streams). So a control ahead is held until this
        process's tick reference reaches its window, and refused only if it is still ahead
        once the process has handled CONTROL_HOLD_TICKS more ticks (set_tick: a backlog moves
        the reference, not the ticks handled); a control behind is applied: it holds from its
        own tick on (ImpairmentEngine keeps the versions), whenever it arrives."""
        assert isinstance(msg, ImpairmentControl)
        with self._control_lock:
            self._held_controls.append((msg, self._tick))
            self._release_controls()

    def _release_controls(self) -> None:
        """Apply the held controls now within the window, in arrival order; refuse the stale
        ones (and the oldest beyond HELD_CONTROLS)."""
        with self._control_lock:  # re-entrant: the handler holds it already
            keep = []
            for msg, held_at in self._held_controls:
                if not self._control_ahead(msg.tick):
                    self._apply_impairment_control(msg)
                elif self._tick - held_at > CONTROL_HOLD_TICKS:
                    self.refuse(msg.KIND, "tick outside the window")
                else:
                    keep.append((msg, held_at))
            while len(keep) > HELD_CONTROLS:
                self.refuse(keep.pop(0)[0].KIND, "tick outside the window")
            self._held_controls = keep

    def _apply_impairment_control(self, msg: ImpairmentControl) -> None:
        try:
            self.impairment.apply(msg.op, msg.rules, tick=msg.tick)
        except ValueError as e:
            self.invalid["impairment"] += 1
            log.warning("%s: rejected impairment control: %s", self.name, e)

    def refusal_report(self, now: float, min_interval: float = 1.0, force: bool = False) -> dict | None:
        """What this process refused or saw forged, when it changed since the last report and
        `min_interval` has passed (the first one at once); None otherwise. Processes publish it
        as Event "messages_refused" so that the monitor records it and the run can say so."""
        if not self.refused and not self.forged and not hasattr(self, "_refusal_last"):
            return None  # nothing refused yet (a process's every loop asks)
        state = (sum(self.refused.values()), sum(self.forged.values()))
        tags = len(self.refused) + len(self.forged)
        last = getattr(self, "_refusal_last", ((0, 0), -1e18, 0))
        if state == last[0]:
            return None
        # a new kind of refusal goes out at once (at most _MAX_REASONS of them); more of the same
        # at most every min_interval, and at the end (force)
        if now - last[1] < min_interval and tags == last[2] and not force:
            return None
        self._refusal_last = (state, now, tags)
        return {"refused": dict(self.refused), "forged": dict(self.forged),
                "refused_total": state[0], "forged_total": state[1]}

    # --- liveliness --------------------------------------------------------
    def declare_alive(self, role: str, ident: str | None = None) -> None:
        self._tokens.append(self.session.liveliness().declare_token(keys.liveliness(self.swarm_id, role, ident)))

    def watch_alive(self, on_change: Callable[[str, bool], None], role: str | None = None) -> None:
        """on_change(process_name, alive) for every liveliness change, current tokens first."""

        def on_sample(sample) -> None:
            try:
                name = keys.parse_process_from_liveliness(self.swarm_id, str(sample.key_expr))
                if name is not None:
                    on_change(name, sample.kind == self._zenoh.SampleKind.PUT)
            except Exception:
                self.handler_errors["liveliness"] += 1
                log.exception("error in liveliness callback")

        self._subs.append(self.session.liveliness().declare_subscriber(keys.all_liveliness(self.swarm_id, role), on_sample, history=True))

    def alive_set(self, role: str | None = None, on_change: Callable[[str, bool], None] | None = None) -> AliveSet:
        """A live AliveSet of the processes (of `role`) whose token is present, tokens
        already declared included."""
        alive = AliveSet(on_change)
        self.watch_alive(alive, role)
        return alive

    # --- stats and closing -------------------------------------------------
    def stats(self) -> dict:
        return {
            "sent": sum(self.sent.values()),
            "received": sum(self.received.values()),
            "dropped_by_impairment": sum(self.dropped.values()),
            "duplicated_by_impairment": sum(self.duplicated.values()),
            "delayed_by_impairment": sum(self.delayed_count.values()),
            "invalid": sum(self.invalid.values()),
            "oversize": self.oversize,
            "handler_errors": sum(self.handler_errors.values()),
            "refused": dict(self.refused),
            "forged": dict(self.forged),
            "by_kind": {
                "sent": dict(self.sent), "received": dict(self.received),
                "dropped": dict(self.dropped), "invalid": dict(self.invalid),
                "duplicated": dict(self.duplicated), "delayed": dict(self.delayed_count),
                "handler_errors": dict(self.handler_errors),
            },
            "impairment": self.impairment.stats(),
        }

    def close(self) -> None:
        self._closed = True
        self._held.close()
        with self._seen_cond:
            self._seen_cond.notify_all()
        for obj in self._tokens + self._subs + list(self._publishers.values()):
            try:
                obj.undeclare()
            except Exception:
                pass
        self._tokens.clear()
        self._subs.clear()
        self._publishers.clear()

    def __enter__(self) -> "Bus":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def open_bus(options: SessionOptions, swarm_id: str, name: str, *, lockstep: bool = False, seed: int = 0,
             rules: list[dict] | tuple = (), seq_base: int = 0) -> Iterator[Bus]:
    """Open a session and the process's Bus on it; both are closed on every way out.

    `rules` are the impairments in force from the start (the scenario's
    bus.impairments plus the process's --impair flags). `seq_base`: see Bus."""
    with open_session(options) as session:
        engine = ImpairmentEngine(name, seed=seed, lockstep=lockstep, rules=list(rules))
        bus = Bus(session, swarm_id, name, impairment=engine, lockstep=lockstep, seq_base=seq_base, sole=True)
        try:
            yield bus
        finally:
            bus.close()
