"""Sensors.activity_seqs: per robot, the newest Activity the world knows it sent, so that a
lockstep robot waits for exactly the teammates' broadcasts sent before the tick
(docs/protocol.md). Pure of Zenoh: the caller hands over what the bus has seen."""

from __future__ import annotations

import msgspec

from swarm_bus import Command

_seqs_encoder = msgspec.msgpack.Encoder()


def shared_activity_seqs(seqs: dict[str, int]):
    """Sensors.activity_seqs, encoded once for all N messages of a tick: a msgspec.Raw of the
    map, which msgspec writes into each message as it is, the same bytes the map gives
    (measured: a 100-entry map was 4.5 of a Sensors message's 6 us to encode, N^2 per tick).
    The map itself where it cannot be encoded so (a value that is not a plain int)."""
    try:
        return msgspec.Raw(_seqs_encoder.encode(seqs))
    except (TypeError, OverflowError):
        return seqs


class ActivitySeqs:
    def __init__(self, robot_ids):
        self.robot_ids = frozenset(robot_ids)
        self.restored: dict[str, int] = {}  # from the checkpoint: what robots had sent before the restart
        # robot -> Command.activity_seq of its newest command used: what it had sent before it
        # (arrivals can lag: a command may overtake its activity, they travel on different keys)
        self.sent: dict[str, int] = {}

    def current(self, seen: dict[str, int]) -> dict[str, int]:
        """Per robot, the activity_seq of the command used for the previous tick; for a robot
        whose commands do not say (0), what has arrived (`seen`: sender -> highest seq, Bus.seen)."""
        seqs = dict(self.restored)
        for src, q in seen.items():
            if src.startswith("robot/"):
                rid = src[len("robot/"):]
                if rid in self.robot_ids:  # only robots of the scenario are ever listed
                    seqs[rid] = max(q, seqs.get(rid, 0))
        seqs.update(self.sent)
        return seqs

    def note_sent(self, commands: dict[str, Command]) -> None:
        for rid, c in commands.items():
            if c.activity_seq > 0:
                self.sent[rid] = c.activity_seq
