"""The monitor's receiver checks: what it refuses of what arrives, before anything takes note of it."""

from __future__ import annotations

import hashlib

import swarm_bus
from swarm_bus import BARRIER_STRIDE, Command, Sensors, Truth


TRUTH_CONFLICT = "conflicting duplicate of a tick"  # an intrusion: two different truths for one tick


class MonitorChecks:
    """The monitor's receiver checks (per subscription in arrival order, on that subscription's
    callback thread: zenoh-python gives each one its own; they are not ordered with each
    other). Truth and clock only from the world, for the scenario's robots, within the
    window of the world's tick as heard; a
    second truth of a tick that differs from the first is refused (the first is scored).
    Broadcasts by ActivityGuard; fault requests only from an operator (`swarm fault`)."""

    DIGESTS_KEPT = 512

    def __init__(self, scenario: swarm_bus.Scenario):
        window = swarm_bus.tick_window(scenario.mode, scenario.world.get("realtime_hz", 10.0))
        self.ticks = swarm_bus.TickWindow(window)
        self.robot_ids = list(scenario.robot_ids)
        # The monitor is outside the lockstep loop between barriers (the world waits for it only
        # every BARRIER_STRIDE ticks), and a robot's broadcast reached it up to 7 ticks ahead of
        # the world's truths it had heard (tests/boxpush, 2 runs in 5 under load): refused, the
        # broadcast was lost to the trace. The robots' own window stays TICK_WINDOW.
        lag = BARRIER_STRIDE if scenario.mode == "lockstep" else 0
        self.activity = swarm_bus.ActivityGuard(scenario.robot_ids, lambda: self.ticks.ref, ahead=window + lag,
                                                per_source=scenario.mode == "realtime")
        self._digests: dict[int, bytes] = {}

    def truth(self, msg: Truth, key: str) -> str | None:
        if msg.src != "world":
            return "not from the world"
        if msg.robot_ids != self.robot_ids:  # one list comparison: linear in what the message holds
            return "robots are not the scenario's"
        n = len(self.robot_ids)
        if len(msg.poses) != n or len(msg.alive) != n or len(msg.observing) != n:
            return "per-robot lists do not match the robots"
        if self.ticks.ahead_of(msg.tick):
            return swarm_bus.TICK_AHEAD
        digest = hashlib.blake2b(swarm_bus.encode(msg, src="", seq=0), digest_size=16).digest()
        old = self._digests.get(msg.tick)
        if old is not None and old != digest:
            return TRUTH_CONFLICT
        self._digests[msg.tick] = digest
        if len(self._digests) > self.DIGESTS_KEPT:
            for t in sorted(self._digests)[:len(self._digests) - self.DIGESTS_KEPT]:
                del self._digests[t]
        self.ticks.check(msg.tick)
        return None

    def clock(self, msg, key: str) -> str | None:
        if msg.src == "supervisor" and msg.phase == "end":
            return None  # the launcher relays the world's end to a monitor that missed it
        if msg.src != "world":
            return "not from the world"
        return self.ticks.check(msg.tick)

    def fault_request(self, msg, key: str) -> str | None:
        if msg.src != "cli":
            return "not from an operator"
        return None

    # What only the trace's record of robots' sensors and commands needs (monitor.record_io_every):
    # the sender and key must be the robot's; the robot one of the scenario's.
    def sensors(self, msg: Sensors, key: str) -> str | None:
        if msg.robot not in self.activity.robots:
            return "not a robot of the scenario"
        if msg.src not in ("world", f"driver/{msg.robot}") or not key.endswith(f"/robot/{msg.robot}/sensors"):
            return "not from the world or the robot's driver"
        return None

    def command(self, msg: Command, key: str) -> str | None:
        if msg.robot not in self.activity.robots:
            return "not a robot of the scenario"
        if msg.src != f"robot/{msg.robot}" or not key.endswith(f"/robot/{msg.robot}/command"):
            return "not from the robot"
        return None
