"""Stand-ins for the world, the monitor and a robot, to test `swarm up`'s launcher on its own.

--role world: ticks Clock(tick) at --rate Hz after every robot is live, then Clock(end); exits.
--role monitor: publishes MonitorStatus per clock tick; at the end (or on SIGTERM) writes
  OUT/report.json and exits. --role robot: stays live until SIGTERM.
--crash-at T: the process exits with code 3 when it sees tick T."""

import argparse
import json
import os
import signal
import sys
import threading
import time

from swarm_bus import ClockMessage, MonitorStatus, SessionOptions, add_session_arguments, keys, load_scenario, open_bus, options_from_args

p = argparse.ArgumentParser()
p.add_argument("--role", required=True)
p.add_argument("--id", default="")
p.add_argument("--scenario", required=True)
p.add_argument("--swarm-id", required=True)
p.add_argument("--out", default="")
p.add_argument("--incarnation", type=int, default=0)
p.add_argument("--rate", type=float, default=200.0)
p.add_argument("--crash-at", type=int, default=-1)
p.add_argument("--crash-id", default="", help="robots: only this one crashes")
p.add_argument("--start-delay", type=float, default=0.0, help="robots: seconds before declaring liveliness")
add_session_arguments(p)
a = p.parse_args()
sc = load_scenario(a.scenario)
stop = threading.Event()
signal.signal(signal.SIGTERM, lambda *_: stop.set())
name = "robot" if a.role == "robot" else a.role
print(f"{a.role} {a.id} starting pid {os.getpid()} args {sys.argv[1:]}", flush=True)
tick = [-1]
ended = threading.Event()


def write_report(complete: bool) -> None:
    rep = {"scenario": sc.name, "seed": sc.seed, "cmommt": {"observed_fraction": 0.5, "A": 5.0, "ticks": tick[0] + 1},
           "complete": complete, "faults": [], "ticks": tick[0] + 1, "ticks_planned": sc.ticks,
           "end_tick": tick[0] + 1 if complete else None}
    with open(os.path.join(a.out, "report.json"), "w") as f:
        json.dump(rep, f)


with open_bus(options_from_args(a), a.swarm_id, keys.process_name(name, a.id or None)) as bus:
    if a.role == "robot":
        stop.wait(a.start_delay)
        bus.declare_alive("robot", a.id)

        def on_clock(m, k):
            if m.tick == a.crash_at and a.crash_id in ("", a.id):
                os._exit(3)
        bus.subscribe(keys.clock(a.swarm_id), on_clock, expect=ClockMessage)
        stop.wait()
    elif a.role == "monitor":
        def on_clock(m, k):
            tick[0] = max(tick[0], m.tick)
            if m.tick == a.crash_at:
                os._exit(3)
            if m.phase == "end":
                ended.set()
        bus.subscribe(keys.clock(a.swarm_id), on_clock, expect=ClockMessage)
        bus.declare_alive("monitor")
        last = -1
        while not stop.is_set() and not ended.is_set():
            if tick[0] != last:
                last = tick[0]
                bus.publish(keys.monitor_status(a.swarm_id), MonitorStatus(tick=max(0, last), observed_fraction=0.5, robots_alive=len(sc.robots)))
            time.sleep(0.01)
        write_report(ended.is_set())
        bus.publish(keys.monitor_status(a.swarm_id), MonitorStatus(tick=max(0, tick[0]), done=ended.is_set()))
    else:  # world
        alive = set()
        bus.watch_alive(lambda n, up: alive.add(n) if up else alive.discard(n), role="robot")
        bus.declare_alive("world")
        want = {f"robot/{r}" for r in sc.robot_ids}
        while not want <= alive and not stop.is_set():
            time.sleep(0.01)
        for t in range(sc.ticks):
            if stop.is_set():
                break
            if t == a.crash_at:
                os._exit(3)
            bus.publish(keys.clock(a.swarm_id), ClockMessage(tick=t, time=t * sc.tick_seconds, phase="tick", ticks_total=sc.ticks))
            time.sleep(1 / a.rate)
        if not stop.is_set():
            bus.publish(keys.clock(a.swarm_id), ClockMessage(tick=sc.ticks - 1, time=0.0, phase="end", ticks_total=sc.ticks))
            time.sleep(0.2)
print(f"{a.role} {a.id} exiting", flush=True)
