"""A tiny bus process for the integration tests: `python -m tests.bus.bus_peer --id r1 ...`.

It declares its liveliness, broadcasts an Activity every --period seconds, counts the
activity it hears per sender (after the impairment layer), and publishes that as an
Event named "status" every 0.1 s. SIGTERM or SIGINT close it cleanly (exit code 0).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections import Counter

import swarm_bus
from swarm_bus import Activity, Event, keys


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--id", required=True)
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--period", type=float, default=0.02)
    p.add_argument("--seed", type=int, default=0)
    swarm_bus.add_session_arguments(p)
    args = p.parse_args(argv)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    name = keys.process_name("robot", args.id)
    heard: Counter[str] = Counter()
    lock = threading.Lock()

    def on_activity(msg, key) -> None:
        with lock:
            heard[msg.src] += 1

    with swarm_bus.open_bus(swarm_bus.options_from_args(args), args.swarm_id, name, seed=args.seed,
                            rules=swarm_bus.impairment_rules_from_args(args)) as bus:
        bus.subscribe(keys.all_activity(args.swarm_id), on_activity, expect=Activity)
        bus.declare_alive("robot", args.id)
        akey, ekey = keys.activity(args.swarm_id, args.id), keys.event(args.swarm_id, "robot", args.id)
        tick, next_status = 0, 0.0
        while not stop.wait(args.period):
            tick += 1
            bus.publish(akey, Activity(robot=args.id, tick=tick, time=tick * args.period))
            now = time.monotonic()
            if now >= next_status:
                next_status = now + 0.1
                with lock:
                    counts = dict(heard)
                s = bus.stats()
                bus.publish(ekey, Event(source=name, name="status", tick=tick, fields={
                    "heard": counts, "dropped": s["dropped_by_impairment"], "invalid": s["invalid"],
                    "rules": sorted({r["id"] for r in bus.impairment.rules})}))
    print(f"{name}: closed cleanly", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
