"""Which of a sender's broadcasts never reached the monitor, from the envelope's seqs.

A robot's bus numbers the messages of each key 1, 2, 3, ... above its incarnation's base
(seq = incarnation << 32 | n, swarm_bus Bus seq_base), and the monitor's own bus applies no
impairment: so a number skipped within an incarnation is a broadcast the monitor lost (a
subscriber not yet matched, a transport drop), which the score and the trace then lack.
Broadcasts lost at the very end of a run (after the last one heard) cannot be seen here.

Pure: no Zenoh. Memory is bounded: at most MISSING_KEPT numbers are remembered per sender
and incarnation (a later arrival can fill them in); beyond that they are only counted.
"""

from __future__ import annotations

SEQ_LOW = (1 << 32) - 1
MISSING_KEPT = 4096


class _Stream:
    __slots__ = ("highest", "missing", "uncounted")

    def __init__(self) -> None:
        self.highest = 0
        self.missing: set[int] = set()
        self.uncounted = 0  # skipped numbers beyond MISSING_KEPT: never filled in


class SeqGaps:
    """Per sender: the numbers skipped so far, over all its incarnations."""

    def __init__(self) -> None:
        self._streams: dict[tuple[str, int], _Stream] = {}

    def on_seq(self, sender: str, seq: int) -> None:
        if type(seq) is not int or seq <= 0:
            return
        stream = self._streams.get((sender, seq >> 32))
        if stream is None:
            stream = self._streams[(sender, seq >> 32)] = _Stream()
        n = seq & SEQ_LOW
        if n > stream.highest:
            skipped = n - stream.highest - 1
            room = max(0, MISSING_KEPT - len(stream.missing))
            stream.missing.update(range(stream.highest + 1, stream.highest + 1 + min(skipped, room)))
            stream.uncounted += skipped - min(skipped, room)
            stream.highest = n
        else:
            stream.missing.discard(n)  # a late arrival (reordered by latency): not lost after all

    def missed(self) -> dict[str, int]:
        """sender -> how many of its numbered messages never arrived (0 senders left out)."""
        out: dict[str, int] = {}
        for (sender, _incarnation), s in sorted(self._streams.items()):
            lost = len(s.missing) + s.uncounted
            if lost:
                out[sender] = out.get(sender, 0) + lost
        return out
