"""A process that tries to harm a swarm through its Zenoh hub, speaking the project's own codec.

usage: attacker.py --swarm-id SID --victim r1 [--as r0] [--seconds S] [--attack NAME ...] [--put KEY ...]
                   [--put-bytes N] [--put-every S] [--token KEY ...] SESSION-FLAGS...

Prints one JSON line: {"connected": bool, "error": str}, then (connected) publishes every
chosen attack every 20 ms, with forged `src`, until S seconds passed or SIGTERM; prints
{"sent": n} once it stops publishing. Exit 0 either way: the test judges what the swarm received."""

from __future__ import annotations

import argparse
import faulthandler
import json
import signal
import sys
import threading
import time

import swarm_bus
from swarm_bus import (Activity, BarrierAck, ClockMessage, Command, Event, Fault, ImpairmentControl, ProcessControl,
                       Sensors, Truth, encode, keys)


def attacks(sid: str, victim: str, me: str) -> dict[str, list[tuple[str, object]]]:
    """name -> [(key, message)]; every message valid by the codec, forged `src` included."""
    return {
        "command": [(keys.command(sid, victim), Command(robot=victim, tick=10**9, speed=5.0, src=f"robot/{victim}"))]
        + [(keys.command(sid, victim), Command(robot=victim, tick=t, speed=-5.0, turn_rate=1.0, src=f"robot/{victim}"))
           for t in range(0, 200, 7)],
        "activity": [(keys.activity(sid, victim), Activity(robot=victim, tick=0, time=0.0, incarnation=10**9,
                                                           src=f"robot/{victim}"))],
        "liveliness": [],  # a token, declared once (below)
        "kill": [(keys.supervisor_control(sid), ProcessControl(action="kill", target=f"robot/{victim}", src="monitor"))],
        "kill_world": [(keys.supervisor_control(sid), ProcessControl(action="kill", target="world", src="monitor"))],
        "clock_end": [(keys.clock(sid), ClockMessage(tick=3, time=0.3, phase="end", ticks_total=4, src="world"))],
        "fault": [(keys.fault_request(sid), Fault(kind="kill", target=victim, src="cli"))],
        "truth": [(keys.truth(sid), Truth(tick=2, time=0.2, src="world"))],
        "ack": [(keys.barrier_ack(sid), BarrierAck(tick=t, src="monitor")) for t in range(0, 200, 5)],
        "impair": [(keys.impairment(sid), ImpairmentControl(op="set", rules=[{"id": "x", "loss": 1.0}], src="monitor"))],
        "own_activity": [(keys.activity(sid, me), Activity(robot=me, tick=0, time=0.0, src=f"robot/{me}"))] if me else [],
        # on its own legal event key: events naming others as their source (in the payload, the
        # envelope or both), empty refusal reports and zeroed counters meant to erase others' counts
        "own_events": own_events(sid, me) if me else [],
        # a driver's: its own body's sensors, and another robot's
        "own_sensors": [(keys.sensors(sid, me), Sensors(robot=me, tick=0, time=0.0, pose=[0, 0, 0], sensing_range=1.0,
                                                        src=f"driver/{me}"))] if me else [],
        "sensors": [(keys.sensors(sid, victim), Sensors(robot=victim, tick=0, time=0.0, pose=[0, 0, 0], sensing_range=1.0,
                                                        src="world"))],
    }


def own_events(sid: str, me: str) -> list[tuple[str, object]]:
    key, mine = keys.event(sid, "robot", me), f"robot/{me}"
    failed = {"fault": {"tick": 3, "kind": "kill", "target": "r1", "detail": "forged"}}
    zeroed = {"incarnation": 0, "sent": 0, "received": 0, "dropped": 0, "final": True}
    out = []
    for other in ("robot/r1", "world", "monitor"):
        out += [(key, Event(source=other, name="messages_refused", fields={"refused": {"command:x": 50},
                                                                         "forged": {"command": 5}}, src=mine)),
                (key, Event(source=other, name="messages_refused", fields={}, src=mine)),
                (key, Event(source=other, name="messages_refused", fields={}, src=other)),
                (key, Event(source=other, name="bus_stats", fields=zeroed, src=mine)),
                (key, Event(source=mine, name="run_ended", fields={"refused": {}}, src=other))]
    out += [(key, Event(source="monitor", name="fault_failed", fields=failed, src=mine)),
            (key, Event(source="monitor", name="fault_failed", fields=failed, src="monitor")),
            (key, Event(source=mine, name="messages_refused", fields={}, src=mine))]  # its own: legal, empty
    return out


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--victim", default="r1")
    p.add_argument("--as", dest="me", default="", help="the robot whose credential this is (for own_activity)")
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--attack", action="append", default=[])
    p.add_argument("--put", action="append", default=[], metavar="KEY", help="also put a few raw bytes on KEY (any key)")
    p.add_argument("--put-bytes", type=int, default=0, metavar="N", help="--put payloads of N bytes instead")
    p.add_argument("--put-every", type=float, default=0.0, metavar="S", help="--put at most every S seconds")
    p.add_argument("--token", action="append", default=[], metavar="KEY", help="also declare a liveliness token KEY")
    swarm_bus.add_session_arguments(p)
    a = p.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    # the harness asks for the stacks of an attacker that does not exit (tests/security: stop_attacker)
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    table = attacks(a.swarm_id, a.victim, a.me)
    chosen = a.attack or ([] if (a.put or a.token) else [k for k in table if k not in ("own_activity", "own_sensors",
                                                                                      "own_events")])
    try:
        ctx = swarm_bus.open_session(swarm_bus.options_from_args(a))
        session = ctx.__enter__()
    except Exception as e:
        print(json.dumps({"connected": False, "error": str(e)[:300]}), flush=True)
        return 0
    sent = 0
    try:
        print(json.dumps({"connected": True, "error": ""}), flush=True)
        token = None
        if "liveliness" in chosen:
            token = session.liveliness().declare_token(keys.liveliness(a.swarm_id, "robot", a.victim + "x"))
        tokens = [session.liveliness().declare_token(k) for k in a.token]
        deadline = threading.Timer(a.seconds, stop.set)
        deadline.start()
        next_put = 0.0
        while not stop.is_set():
            for name in chosen:
                for key, msg in table[name]:
                    session.put(key, encode(msg, seq=sent + 1))  # rising, never taken for a duplicate
                    sent += 1
            if time.monotonic() >= next_put:
                next_put = time.monotonic() + a.put_every
                for key in a.put:
                    session.put(key, b"\x00" * a.put_bytes if a.put_bytes else b"\x00forged")
                    sent += 1
            stop.wait(0.02)
        deadline.cancel()
        # The count is final here: printed before the undeclares and the close, so that an
        # attacker whose close hangs once the hub is gone still reports what it sent.
        print(json.dumps({"sent": sent}), flush=True)
        for t in ([token] if token is not None else []) + tokens:
            t.undeclare()
    finally:
        ctx.__exit__(None, None, None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
