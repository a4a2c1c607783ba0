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
import heapq
import itertools
import logging
import threading
import time
from collections import Counter
from typing import Callable, Iterator

from . import _keys as keys
from ._impairment import ImpairmentEngine, is_exempt
from ._messages import ImpairmentControl, InvalidMessage, Message, decode, encode
from ._session import SessionOptions, open_session

log = logging.getLogger("swarm_bus")

Handler = Callable[[Message, str], None]


class Bus:
    def __init__(self, session, swarm_id: str, name: str, *, impairment: ImpairmentEngine | None = None,
                 lockstep: bool = False, listen_impairment_control: bool = True):
        import zenoh

        self._zenoh = zenoh
        self.session = session
        self.swarm_id = keys.check_chunk(swarm_id, "swarm id")
        self.name = name
        self.lockstep = lockstep
        self.impairment = impairment or ImpairmentEngine(name, lockstep=lockstep)
        self._publishers: dict[str, object] = {}
        self._seq: Counter[str] = Counter()
        self._subs: list[object] = []
        self._tokens: list[object] = []
        self._lock = threading.Lock()
        self.sent: Counter[str] = Counter()
        self.received: Counter[str] = Counter()
        self.invalid: Counter[str] = Counter()
        self.dropped: Counter[str] = Counter()  # by impairment
        self.duplicated: Counter[str] = Counter()
        self.handler_errors: Counter[str] = Counter()
        self._logged_invalid: set[str] = set()
        # delayed deliveries: (due, order, handler, msg, key); due is seconds (realtime) or tick (lockstep)
        self._delayed: list = []
        self._order = itertools.count()
        self._tick = 0
        self._closed = False
        self._wake = threading.Condition(self._lock)
        # highest seq physically received per (kind, src), before impairment: see wait_seen
        self._seen: dict[tuple[str, str], int] = {}
        self._seen_cond = threading.Condition()
        self._timer: threading.Thread | None = None
        if listen_impairment_control:
            self.subscribe(keys.impairment(swarm_id), self._on_impairment_control, expect=ImpairmentControl)

    # --- publishing --------------------------------------------------------
    def publish(self, key: str, msg: Message) -> None:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self.session.declare_publisher(key, congestion_control=self._zenoh.CongestionControl.BLOCK)
            self._publishers[key] = pub
        self._seq[key] += 1
        msg.src = self.name
        msg.seq = self._seq[key]
        pub.put(encode(msg))
        self.sent[msg.KIND] += 1

    # --- subscribing -------------------------------------------------------
    def subscribe(self, key_expr: str, handler: Handler, expect=None) -> None:
        def on_sample(sample) -> None:
            try:
                if sample.kind != self._zenoh.SampleKind.PUT:
                    return
                self._receive(sample.payload.to_bytes(), str(sample.key_expr), handler, expect)
            except Exception:  # never let anything escape into Zenoh's thread
                self.handler_errors["callback"] += 1
                log.exception("error in bus callback for %s", key_expr)

        self._subs.append(self.session.declare_subscriber(key_expr, on_sample))

    def _receive(self, data: bytes, key: str, handler: Handler, expect) -> None:
        try:
            msg = decode(data, expect)
        except InvalidMessage as e:
            self.invalid[e.kind] += 1
            if e.kind not in self._logged_invalid:
                self._logged_invalid.add(e.kind)
                log.warning("%s: dropped %s (logged once per kind)", self.name, e)
            return
        if msg.src == self.name:
            return  # our own publication echoed on a wildcard
        self.received[msg.KIND] += 1
        with self._seen_cond:
            k = (msg.KIND, msg.src)
            if msg.seq > self._seen.get(k, 0):
                self._seen[k] = msg.seq
                self._seen_cond.notify_all()
        if is_exempt(msg.KIND, msg.src) or not self.impairment.active:
            self._deliver(handler, msg, key)
            return
        delays = self.impairment.decide(msg.src, key, msg.seq, self._tick if self.lockstep else time.monotonic())
        if not delays:
            self.dropped[msg.KIND] += 1
            return
        if len(delays) > 1:
            self.duplicated[msg.KIND] += len(delays) - 1
        for d in delays:
            if d <= 0:
                self._deliver(handler, msg, key)
            else:
                self._schedule(d, handler, msg, key)

    def _deliver(self, handler: Handler, msg: Message, key: str) -> None:
        try:
            handler(msg, key)
        except Exception:
            self.handler_errors[msg.KIND] += 1
            log.exception("%s: handler for %s raised", self.name, msg.KIND)

    def _schedule(self, delay: float, handler: Handler, msg: Message, key: str) -> None:
        with self._lock:
            due = (self._tick + max(1, round(delay))) if self.lockstep else time.monotonic() + delay
            heapq.heappush(self._delayed, (due, next(self._order), handler, msg, key))
            if not self.lockstep:
                if self._timer is None:
                    self._timer = threading.Thread(target=self._timer_loop, name=f"bus-delay-{self.name}", daemon=True)
                    self._timer.start()
                self._wake.notify()

    def _timer_loop(self) -> None:
        while True:
            with self._lock:
                while not self._closed and (not self._delayed or self._delayed[0][0] > time.monotonic()):
                    timeout = None if not self._delayed else max(0.0, self._delayed[0][0] - time.monotonic())
                    self._wake.wait(timeout)
                if self._closed:
                    return
                _, _, handler, msg, key = heapq.heappop(self._delayed)
            self._deliver(handler, msg, key)

    def wait_seen(self, kind: str, seqs: dict[str, int], timeout: float) -> bool:
        """Block until, for every sender in `seqs`, a `kind` message with seq >= seqs[sender]
        has arrived (whatever the impairment layer then did with it). False on timeout.
        Lockstep uses it so that every robot sees the same broadcasts at the same tick."""
        deadline = time.monotonic() + timeout
        with self._seen_cond:
            while True:
                missing = [s for s, q in seqs.items() if s != self.name and self._seen.get((kind, s), 0) < q]
                if not missing:
                    return True
                left = deadline - time.monotonic()
                if left <= 0 or self._closed:
                    return False
                self._seen_cond.wait(left)

    def seen(self, kind: str) -> dict[str, int]:
        with self._seen_cond:
            return {src: q for (k, src), q in self._seen.items() if k == kind}

    def set_tick(self, tick: int) -> None:
        """Lockstep: the process has reached `tick`; deliver what was delayed until then."""
        due = []
        with self._lock:
            if tick <= self._tick:
                return
            self._tick = tick
            while self._delayed and self._delayed[0][0] <= tick:
                due.append(heapq.heappop(self._delayed))
        for _, _, handler, msg, key in due:
            self._deliver(handler, msg, key)

    def _on_impairment_control(self, msg: Message, key: str) -> None:
        assert isinstance(msg, ImpairmentControl)
        try:
            self.impairment.apply(msg.op, msg.rules)
        except ValueError as e:
            self.invalid["impairment"] += 1
            log.warning("%s: rejected impairment control: %s", self.name, e)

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

    # --- stats and closing -------------------------------------------------
    def stats(self) -> dict:
        return {
            "sent": sum(self.sent.values()),
            "received": sum(self.received.values()),
            "dropped_by_impairment": sum(self.dropped.values()),
            "duplicated_by_impairment": sum(self.duplicated.values()),
            "invalid": sum(self.invalid.values()),
            "handler_errors": sum(self.handler_errors.values()),
            "by_kind": {
                "sent": dict(self.sent), "received": dict(self.received),
                "dropped": dict(self.dropped), "invalid": dict(self.invalid),
            },
        }

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._wake.notify_all()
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
             rules: list[dict] | tuple = ()) -> Iterator[Bus]:
    """Open a session and the process's Bus on it; both are closed on every way out.

    `rules` are the impairments in force from the start (the scenario's
    bus.impairments plus the process's --impair flags)."""
    with open_session(options) as session:
        engine = ImpairmentEngine(name, seed=seed, lockstep=lockstep, rules=list(rules))
        bus = Bus(session, swarm_id, name, impairment=engine, lockstep=lockstep)
        try:
            yield bus
        finally:
            bus.close()
