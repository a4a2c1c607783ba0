"""Link impairments: loss, burst loss, latency with jitter, duplication, partitions.

Every message a process receives passes through ``ImpairmentEngine.decide``;
the bus drops it (no delays) or delivers one copy per delay returned.

This module is pure (no Zenoh). PLACEHOLDER: rules are accepted and stored; the
full maths lands with the swarm_bus impairment work (issue 2).
"""

from __future__ import annotations

from typing import Any

# Messages of these kinds, from these roles, are never impaired: a partition must
# never block its own heal, nor a kill its confirmation.
EXEMPT_KINDS = frozenset({"impairment", "process_control", "process_report", "barrier_ack", "fault", "world_control", "monitor_status"})
EXEMPT_ROLES = frozenset({"monitor", "supervisor", "cli"})


def is_exempt(kind: str, src: str) -> bool:
    return kind in EXEMPT_KINDS or src.split("/", 1)[0] in EXEMPT_ROLES


class ImpairmentEngine:
    """Decides, per received message, how many copies to deliver and after what delay.

    ``lockstep=True``: decisions are a seeded hash of (src, dst, key, seq) and delays
    are whole ticks; otherwise a seeded PRNG and wall seconds.
    """

    def __init__(self, receiver: str, seed: int = 0, lockstep: bool = False, rules: list[dict] | None = None):
        self.receiver = receiver
        self.seed = seed
        self.lockstep = lockstep
        self.rules: list[dict] = list(rules or [])

    def apply(self, op: str, rules: list[dict[str, Any]]) -> None:
        if op == "set":
            self.rules = list(rules)
        elif op == "add":
            self.rules.extend(rules)
        elif op == "remove":
            ids = {r.get("id") for r in rules}
            self.rules = [r for r in self.rules if r.get("id") not in ids]
        elif op == "clear":
            self.rules = []
        else:
            raise ValueError(f"impairment op {op!r}: allowed values are set, add, remove, clear")

    @property
    def active(self) -> bool:
        return bool(self.rules)

    def decide(self, src: str, key: str, seq: int, now: float) -> list[float]:
        """Delays (seconds, or ticks in lockstep) of the copies to deliver; [] = drop."""
        return [0.0]
