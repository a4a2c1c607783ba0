"""The forgery watch of a Bus (swarm_bus._bus, Bus.watch_forgeries): messages that carry this
process's name but that it did not publish (a seq it never sent on that key, or one delivered
twice), which is what an outsider writing our src looks like from here."""

from __future__ import annotations

import logging
from typing import Callable

from ._messages import MAX_PAYLOAD, InvalidMessage, bounded_kind, decode

log = logging.getLogger("swarm_bus")


def forgery_watch(bus) -> Callable[[object], None]:
    """The Zenoh callback counting forgeries in bus.forged; nothing escapes it."""
    name = bus.name
    sole = bus.sole
    put_kind = bus._zenoh.SampleKind.PUT
    delivered: dict[str, set[int]] = {}

    def on_sample(sample) -> None:
        try:
            if sample.kind != put_kind:
                return
            data = sample.payload.to_bytes()
            if len(data) > MAX_PAYLOAD:
                return  # the subscribers of the key count it
            try:
                msg = decode(data)
            except InvalidMessage:
                return
            if msg.src != name:
                return
            if sole:  # remote samples only: ours never come back, so this one is not ours
                own = seen = None
            else:
                key = str(sample.key_expr)
                own = bus._own_seqs.get(key)
                seen = delivered.setdefault(key, set())
            if own is None or msg.seq not in own or msg.seq in seen:
                bus.forged[bounded_kind(msg.KIND)] += 1
                if len(bus.forged) == 1 and sum(bus.forged.values()) == 1:
                    log.error("%s: a %s message on %s claims to be from this process but was not sent by it",
                              name, msg.KIND, sample.key_expr)
                return
            assert seen is not None
            if len(seen) > 65_536:
                seen.clear()
            seen.add(msg.seq)
        except Exception:
            bus.handler_errors["forgery-watch"] += 1

    return on_sample
