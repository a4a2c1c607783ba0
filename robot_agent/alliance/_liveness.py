"""Gossip liveness: a teammate is presumed dead only when nobody has heard it within tau.

The seed's rule (``alliance.liveness = "tau"``, the default) presumes teammate k dead
when *this* robot has not heard k for tau seconds. On a lossy radio that fires for a
live teammate whenever a few of its broadcasts in a row are lost on one link.

``"gossip"`` (heartbeat gossip in the manner of SWIM / memberlist): every broadcast
carries ``heard``, the sender's newest known broadcast tick of each teammate (heard
directly or learned from others' ``heard``: a heartbeat table merged by maximum). A
robot keeps k present while anyone's news of k is younger than tau, so k is lost
only when the broadcasts of k are lost on every path, or k is silent.

The value is k's own broadcast tick, never a receipt time: a gossiped value can only
be one that k really sent, so a dead robot's entry stops rising at its last
broadcast and everyone drops it tau after that (a kill is still detected within
tau + 1/rho). A value above the tick of the broadcast that carries it (news from the
future) is clamped to that tick; ids outside the team and entries past the team's
size are ignored, so the table is bounded by the number of robots.

Pure: no bus, no clock of its own; the brain hands it broadcasts and asks it times.
"""

from __future__ import annotations

import math
from typing import Iterable

LIVENESS_RULES = ("tau", "gossip")


class GossipLiveness:
    def __init__(self, robot_id: str, robot_ids: Iterable[str], tick_seconds: float):
        self.robot_id = robot_id
        self.team = frozenset(r for r in robot_ids if r != robot_id)
        self.tick_seconds = float(tick_seconds)
        self.newest: dict[str, int] = {}  # teammate -> newest tick of its own broadcast known here
        self.ignored = 0  # entries dropped: unknown ids, past the team's size, malformed

    def on_broadcast(self, sender: str, tick: int, heard: Iterable = ()) -> None:
        """A teammate's broadcast of `tick` carrying its table `heard` ([[robot, tick], ...])."""
        if sender in self.team:
            self._raise(sender, tick)
        for n, entry in enumerate(heard):
            if n >= len(self.team) + 1:  # the sender's own table holds at most every other robot
                self.ignored += 1
                break
            try:
                rid, t = entry
            except (TypeError, ValueError):
                self.ignored += 1
                continue
            if rid not in self.team or isinstance(t, bool) or not isinstance(t, int):
                if rid != self.robot_id:
                    self.ignored += 1
                continue
            self._raise(rid, min(t, tick))

    def _raise(self, rid: str, tick: int) -> None:
        if tick > self.newest.get(rid, -1):
            self.newest[rid] = int(tick)

    def table(self) -> list[list]:
        """What this robot's next broadcast carries: [[teammate, tick], ...], sorted, at most the team."""
        return [[rid, t] for rid, t in sorted(self.newest.items())]

    def heard_time(self, rid: str, now: float, now_tick: int) -> float:
        """The newest broadcast of `rid` anyone is known to have heard, on this robot's clock
        (now at now_tick); -inf when nobody has."""
        t = self.newest.get(rid)
        if t is None:
            return -math.inf
        return now - (now_tick - t) * self.tick_seconds
