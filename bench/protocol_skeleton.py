"""A bare Zenoh skeleton of the swarm's own lockstep traffic: this protocol's floor in Python + Zenoh.

    .venv/bin/python bench/protocol_skeleton.py N TICKS [--every 10]   # prints {"ticks_per_s": ...}

The topology of `swarm up` (this process a router hub, N robot client processes and one monitor
client) and its messages, with no brain, no world, no checks:
- per tick the hub puts a sensors message (32 + N floats) to each robot and one truth message
  (64 N bytes) for the monitor, and starts the next tick when every robot's command is in;
- every EVERY ticks (rho = 1 Hz at 10 ticks/s; all robots on the same tick) each robot puts a
  (300 + 9 N)-byte activity broadcast on its own key, heard by every teammate and the monitor;
  its size grows with N as a list of present teammates does;
- a robot answers tick t from its main loop (the callbacks only hand over), and only once it holds
  every teammate's broadcast of tick t-1 (the lockstep delivery rule).
bench/scale.py runs it beside the whole stack; `ratio_to_protocol_skeleton` is stack over this.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid

PY = sys.executable
EVERY = 10


def activity_bytes(n: int) -> int:
    return 300 + 9 * n


def _session(zenoh, listen: str | None = None, connect: str | None = None):
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"' if listen else '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    return zenoh.open(conf)


def _stop_on_term() -> threading.Event:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def robot(me: int, n: int, every: int, connect: str, sid: str) -> int:
    import msgpack
    import zenoh

    stop = _stop_on_term()
    block = zenoh.CongestionControl.BLOCK
    heard: dict[int, int] = {}  # tick -> teammates' broadcasts of it held
    heard_cond = threading.Condition()
    sensed: queue.SimpleQueue = queue.SimpleQueue()
    # the whole message activity_bytes(n) long, whatever the tick's and id's encoded widths
    pad = b"x" * (activity_bytes(n) - len(msgpack.packb({"t": 1000, "id": me, "pad": b"x" * 300})) + 300)
    with _session(zenoh, connect=connect) as session:
        command = session.declare_publisher(f"pskel/{sid}/r/{me}/cmd", congestion_control=block)
        activity = session.declare_publisher(f"pskel/{sid}/act/{me}", congestion_control=block)

        def on_activity(sample) -> None:
            m = msgpack.unpackb(sample.payload.to_bytes())
            if m["id"] != me:
                with heard_cond:
                    heard[m["t"]] = heard.get(m["t"], 0) + 1
                    heard_cond.notify()

        subs = [session.declare_subscriber(f"pskel/{sid}/act/*", on_activity),
                session.declare_subscriber(f"pskel/{sid}/r/{me}/sense",
                                           lambda s: sensed.put(msgpack.unpackb(s.payload.to_bytes())))]
        token = session.liveliness().declare_token(f"pskel/{sid}/alive/{me}")
        parent = os.getppid()
        while not stop.is_set() and os.getppid() == parent:
            try:
                m = sensed.get(timeout=0.2)
            except queue.Empty:
                continue
            t = m["t"]
            prev = t - 1
            if prev >= 0 and prev % every == 0:
                with heard_cond:
                    heard_cond.wait_for(lambda: heard.get(prev, 0) >= n - 1, timeout=2.0)
                    heard.pop(prev, None)
            if t % every == 0:
                activity.put(msgpack.packb({"t": t, "id": me, "pad": pad}))
            command.put(msgpack.packb({"t": t, "id": me, "v": 0.5, "w": 0.1}))
        token.undeclare()
        for s in subs:
            s.undeclare()
    return 0


def monitor(connect: str, sid: str) -> int:
    import msgpack
    import zenoh

    stop = _stop_on_term()
    counts = {"activity": 0, "truth": 0}

    def on_truth(sample) -> None:
        msgpack.unpackb(sample.payload.to_bytes())
        counts["truth"] += 1

    with _session(zenoh, connect=connect) as session:
        subs = [session.declare_subscriber(f"pskel/{sid}/act/*",
                                           lambda s: counts.__setitem__("activity", counts["activity"] + 1)),
                session.declare_subscriber(f"pskel/{sid}/truth", on_truth)]
        token = session.liveliness().declare_token(f"pskel/{sid}/alive/monitor")
        parent = os.getppid()
        while not stop.wait(0.2) and os.getppid() == parent:
            pass
        token.undeclare()
        for s in subs:
            s.undeclare()
    return 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run(n: int, ticks: int, every: int = EVERY, warmup: int = 20) -> dict:
    """Hub side: start N robots and the monitor, run warmup + ticks lockstep ticks, time the last ticks."""
    import msgpack
    import zenoh

    sid = uuid.uuid4().hex[:8]
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    cond = threading.Condition()
    state = {"tick": -1, "answers": 0, "alive": set()}
    procs: list[subprocess.Popen] = []
    block = zenoh.CongestionControl.BLOCK
    with _session(zenoh, listen=endpoint) as session:
        def on_command(sample) -> None:
            m = msgpack.unpackb(sample.payload.to_bytes())
            with cond:
                if m["t"] == state["tick"]:
                    state["answers"] += 1
                    if state["answers"] == n:
                        cond.notify()

        def on_alive(sample) -> None:
            with cond:
                name = str(sample.key_expr).rsplit("/", 1)[-1]
                (state["alive"].add if sample.kind == zenoh.SampleKind.PUT else state["alive"].discard)(name)
                cond.notify()

        subs = [session.declare_subscriber(f"pskel/{sid}/r/*/cmd", on_command),
                session.liveliness().declare_subscriber(f"pskel/{sid}/alive/*", on_alive, history=True)]
        sensors = [session.declare_publisher(f"pskel/{sid}/r/{i}/sense", congestion_control=block) for i in range(n)]
        truth = session.declare_publisher(f"pskel/{sid}/truth", congestion_control=block)
        t_start = time.monotonic()
        me = os.path.abspath(__file__)
        try:
            for i in range(n):
                procs.append(subprocess.Popen([PY, me, "--robot", str(i), "--n", str(n), "--every", str(every),
                                               "--connect", endpoint, "--sid", sid], stdin=subprocess.DEVNULL))
            procs.append(subprocess.Popen([PY, me, "--monitor", "--connect", endpoint, "--sid", sid],
                                          stdin=subprocess.DEVNULL))
            with cond:
                while len(state["alive"]) < n + 1:
                    if time.monotonic() - t_start > 300:
                        raise TimeoutError(f"protocol skeleton: {len(state['alive'])}/{n + 1} processes live after 300 s")
                    cond.wait(0.5)
            startup = time.monotonic() - t_start
            readings = [1.0] * (32 + n)
            truth_pad = b"t" * (64 * n)
            t0 = 0.0
            durations: list[float] = []  # wall seconds of each timed tick, sensors out to the last command in
            for tick in range(warmup + ticks):
                if tick == warmup:
                    t0 = time.perf_counter()
                began = time.perf_counter()
                with cond:
                    state["tick"], state["answers"] = tick, 0
                for p in sensors:
                    p.put(msgpack.packb({"t": tick, "x": readings}))
                truth.put(msgpack.packb({"t": tick, "pad": truth_pad}))
                with cond:
                    while state["answers"] < n:
                        if not cond.wait(10.0):
                            raise TimeoutError(f"protocol skeleton: tick {tick} unanswered ({state['answers']}/{n})")
                if tick >= warmup:
                    durations.append(time.perf_counter() - began)
            wall = time.perf_counter() - t0
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            for s in subs:
                s.undeclare()
    return {"ticks": ticks, "every": every, "activity_bytes": activity_bytes(n), "wall_s": round(wall, 3),
            "ticks_per_s": round(ticks / wall, 1), "startup_s": round(startup, 2), "tick_ms": tick_spread(durations, every)}


def tick_spread(durations: list[float], every: int) -> dict:
    """How long a tick took (ms): the median, the slowest, and the mean of each broadcast cycle's
    slowest tick. That one carries the cycle's N-squared broadcasts (all on one tick): in realtime
    it must fit in one period, or even this skeleton misses ticks at that rate."""
    ms = sorted(d * 1000 for d in durations)
    cycles = [max(durations[i:i + every]) * 1000 for i in range(0, len(durations) - every + 1, every)]
    return {"p50": round(ms[len(ms) // 2], 2) if ms else None, "max": round(ms[-1], 2) if ms else None,
            "slowest_per_cycle_mean": round(sum(cycles) / len(cycles), 2) if cycles else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("robots", nargs="?", type=int, default=10)
    ap.add_argument("ticks", nargs="?", type=int, default=200)
    ap.add_argument("--every", type=int, default=EVERY, help="ticks between broadcasts (default 10)")
    ap.add_argument("--robot", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--monitor", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--connect", default="", help=argparse.SUPPRESS)
    ap.add_argument("--sid", default="", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.robot is not None:
        return robot(args.robot, args.n, args.every, args.connect, args.sid)
    if args.monitor:
        return monitor(args.connect, args.sid)
    print(json.dumps({"n": args.robots, **run(args.robots, args.ticks, args.every)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
