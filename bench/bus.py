"""Benchmark: small messages through swarm_bus against raw zenoh-python, in one run.

Two processes over loopback TCP: this one and an echo/sink child it starts
(and always stops). For each path, interleaved in rounds so that machine
noise hits both alike:
- latency: sequential ping-pong of a Command-sized message; one-way = RTT / 2.
- throughput: the parent publishes N messages as fast as it can (congestion
  control BLOCK), the child counts them; rate = N / (last - first arrival).

"raw" is what a careful user writes without our layer: msgpack.packb of a
dict with the same fields, put on a BLOCK publisher; the subscriber does
payload.to_bytes() and msgpack.unpackb. "swarm_bus" is Bus.publish(Command)
-> Bus.subscribe(expect=Command), with validation, counters and the (empty)
impairment layer in the path.

    .venv/bin/python bench/bus.py [--rounds 4] [--pings 400] [--messages 40000] [--auth all]

With authentication (`--auth usrpwd` or `mtls`; `all` runs none, usrpwd and mtls in
turn) the swarm_bus path runs as in `swarm up`: the parent's session is a router that
checks passwords (and certificates) and enforces the swarm's ACL, the child a client with
its own credential (swarm_bus.security). The raw path stays plain zenoh without any
authentication, over its own session pair, so the ratio charges the whole cost of
security to swarm_bus.

Prints one JSON object: latency_p50_ratio and throughput_ratio (swarm_bus over
raw) plus every raw figure; with `all`, the no-auth object with the others under
"with_auth".
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
import uuid

import msgpack

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import swarm_bus  # noqa: E402
from swarm_bus import Bus, Command, SessionOptions, keys, open_session, security  # noqa: E402
from swarm_bus.runtime import wait_until  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _raw_keys(sid: str) -> dict[str, str]:
    return {name: f"bench/{sid}/raw/{name}" for name in ("ping", "pong", "tput", "ctl", "result")}


def _bus_keys(sid: str) -> dict[str, str]:
    return {"ping": keys.command(sid, "ping"), "pong": keys.command(sid, "pong"), "tput": keys.command(sid, "tput")}


def _raw_dict(seq: int) -> dict:
    # The same fields, names and types as an encoded Command.
    return {"robot": "r1", "tick": seq, "speed": 12.5, "turn_rate": 0.25, "box_action": "none",
            "v": swarm_bus.SCHEMA_VERSION, "k": "command", "src": "robot/bench", "seq": seq}


# --- child -------------------------------------------------------------------
def child(args: argparse.Namespace) -> int:
    import zenoh

    sid = args.swarm_id
    rk, bk = _raw_keys(sid), _bus_keys(sid)
    stop = threading.Event()
    parent_pid = os.getppid()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    opts = SessionOptions(mode="peer", connect=[args.connect], listen=["tcp/127.0.0.1:0"])
    with open_session(opts) as session, _secure_session(args) as bus_session:
        block = zenoh.CongestionControl.BLOCK
        raw_pong = session.declare_publisher(rk["pong"], congestion_control=block)
        result_pub = session.declare_publisher(rk["result"], congestion_control=block)
        state = {"mode": None, "n": 0, "count": 0, "first": 0.0, "last": 0.0}
        lock = threading.Lock()

        def count_one() -> None:
            now = time.perf_counter()
            with lock:
                if state["count"] == 0:
                    state["first"] = now
                state["count"] += 1
                state["last"] = now
                done = state["count"] == state["n"]
            if done:
                result_pub.put(json.dumps({k: state[k] for k in ("mode", "n", "count", "first", "last")}))

        def on_raw_ping(sample) -> None:
            d = msgpack.unpackb(sample.payload.to_bytes())
            raw_pong.put(msgpack.packb(d))

        def on_raw_tput(sample) -> None:
            msgpack.unpackb(sample.payload.to_bytes())
            count_one()

        def on_ctl(sample) -> None:
            d = json.loads(sample.payload.to_bytes())
            if d.get("hello"):
                result_pub.put(json.dumps({"ready": True}))
                return
            if d.get("quit"):
                stop.set()
                return
            with lock:
                state.update(mode=d["mode"], n=d["n"], count=0, first=0.0, last=0.0)
            result_pub.put(json.dumps({"armed": d["mode"]}))

        subs = [session.declare_subscriber(rk["ping"], on_raw_ping),
                session.declare_subscriber(rk["tput"], on_raw_tput),
                session.declare_subscriber(rk["ctl"], on_ctl)]
        with Bus(bus_session or session, sid, "robot/bench-echo") as bus:
            bus.subscribe(bk["ping"], lambda msg, key: bus.publish(bk["pong"], msg), expect=Command)
            bus.subscribe(bk["tput"], lambda msg, key: count_one(), expect=Command)
            while not stop.wait(0.05):
                if os.getppid() != parent_pid:  # orphaned: the parent died
                    break
            for s in subs:
                s.undeclare()
    return 0


def _secure_session(args: argparse.Namespace):
    """The child's credentialed client session to the parent's secured router, or nothing."""
    import contextlib

    if not args.secure_connect:
        return contextlib.nullcontext(None)
    creds = security.load_credentials(args.credentials)
    opts = security.with_identity(SessionOptions(mode="client", connect=[args.secure_connect]), creds, "robot-pong")
    return open_session(opts)


# --- parent ------------------------------------------------------------------
class Bench:
    def __init__(self, session, sid: str, bus_session=None):
        import zenoh

        self.sid = sid
        self.rk, self.bk = _raw_keys(sid), _bus_keys(sid)
        block = zenoh.CongestionControl.BLOCK
        self.session = session
        self.raw_ping = session.declare_publisher(self.rk["ping"], congestion_control=block)
        self.raw_tput = session.declare_publisher(self.rk["tput"], congestion_control=block)
        self.ctl = session.declare_publisher(self.rk["ctl"], congestion_control=block)
        self.results: queue.Queue = queue.Queue()
        self.pong = threading.Event()
        self._subs = [
            session.declare_subscriber(self.rk["pong"], self._on_raw_pong),
            session.declare_subscriber(self.rk["result"], lambda s: self.results.put(json.loads(s.payload.to_bytes()))),
        ]
        self.bus = Bus(bus_session or session, sid, "robot/bench")
        self.bus.subscribe(self.bk["pong"], lambda msg, key: self.pong.set(), expect=Command)

    def _on_raw_pong(self, sample) -> None:
        msgpack.unpackb(sample.payload.to_bytes())
        self.pong.set()

    def wait_result(self, pred, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no answer from the bench child")
            try:
                d = self.results.get(timeout=left)
            except queue.Empty:
                continue
            if pred(d):
                return d

    def ping(self, mode: str, seq: int) -> float:
        self.pong.clear()
        t0 = time.perf_counter()
        if mode == "raw":
            self.raw_ping.put(msgpack.packb(_raw_dict(seq)))
        else:
            self.bus.publish(self.bk["ping"], Command(robot="r1", tick=seq, speed=12.5, turn_rate=0.25))
        if not self.pong.wait(2.0):
            return float("nan")
        return (time.perf_counter() - t0) / 2

    def latency(self, mode: str, n: int) -> list[float]:
        out = [self.ping(mode, i) for i in range(n)]
        return [x for x in out if x == x]

    def throughput(self, mode: str, n: int) -> dict:
        self.ctl.put(json.dumps({"mode": mode, "n": n}))
        self.wait_result(lambda d: d.get("armed") == mode, 10)
        t0 = time.perf_counter()
        if mode == "raw":
            put = self.raw_tput.put
            for i in range(n):
                put(msgpack.packb(_raw_dict(i)))
        else:
            key = self.bk["tput"]
            publish = self.bus.publish
            for i in range(n):
                publish(key, Command(robot="r1", tick=i, speed=12.5, turn_rate=0.25))
        t_sent = time.perf_counter() - t0
        r = self.wait_result(lambda d: d.get("mode") == mode and "count" in d, 30)
        span = max(r["last"] - r["first"], 1e-9)
        return {"received_per_s": r["count"] / span, "sent_per_s": n / t_sent, "count": r["count"]}

    def close(self) -> None:
        self.bus.close()
        for s in self._subs:
            s.undeclare()


def _pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def parent(args: argparse.Namespace) -> int:
    if args.auth == "all":
        runs = {}
        for auth in ("none", "usrpwd", "mtls"):
            runs[auth] = measure(args, auth)
        out = dict(runs["none"], with_auth={k: runs[k] for k in ("usrpwd", "mtls")})
    else:
        out = measure(args, args.auth)
    print(json.dumps(out, indent=2))
    return 0


def measure(args: argparse.Namespace, auth: str) -> dict:
    import contextlib

    sid = "bench" + uuid.uuid4().hex[:8]
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    t_start = time.monotonic()
    proc = None
    with contextlib.ExitStack() as stack:
        session, bus_session, child_extra = _sessions(stack, sid, endpoint, auth)
        bench = Bench(session, sid, bus_session)
        try:
            proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--child", "--connect", endpoint, "--swarm-id", sid,
                                     *child_extra], cwd=ROOT, start_new_session=True)
            _say_hello(bench, proc)
            _warm_up(bench)
            lat, tput, lat_pairs, tput_pairs = _rounds(bench, args)
            bench.ctl.put(json.dumps({"quit": True}))
        finally:
            bench.close()
            if proc is not None:
                _stop_child(proc)
    return _result(args, auth, lat, tput, lat_pairs, tput_pairs, time.monotonic() - t_start)


def _sessions(stack, sid: str, endpoint: str, auth: str) -> tuple:
    """(the raw path's session, the swarm_bus path's secured router session or None, the
    child's extra arguments); every one closed by `stack`."""
    import tempfile

    session = stack.enter_context(open_session(SessionOptions(mode="peer", listen=[endpoint])))
    if auth == "none":
        return session, None, []
    folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-credentials-"))
    creds = security.make_credentials(folder, sid, ["ping", "pong", "tput"], tls=auth == "mtls")
    secure_ep = f"{'tls' if auth == 'mtls' else 'tcp'}/127.0.0.1:{_free_port()}"
    hub = security.with_identity(SessionOptions(mode="router", listen=[secure_ep]), creds, "supervisor", router=True)
    bus_session = stack.enter_context(open_session(hub))
    return session, bus_session, ["--secure-connect", secure_ep, "--credentials", folder]


def _say_hello(bench: Bench, proc: subprocess.Popen) -> None:
    """Say hello until the child answers: a put before the routes are up is lost."""
    def answered() -> bool:
        bench.ctl.put(json.dumps({"hello": True}))
        try:
            bench.wait_result(lambda d: d.get("ready"), 0.25)
            return True
        except TimeoutError:
            if proc.poll() is not None:
                raise
            return False

    if not wait_until(answered, 60, poll=0):
        raise TimeoutError("no answer from the bench child")


def _warm_up(bench: Bench) -> None:
    """Both paths warmed up (route discovery, publisher declaration, caches)."""
    wait_until(lambda: bench.latency("raw", 5) and bench.latency("bus", 5), 10, poll=0)
    bench.latency("raw", 50), bench.latency("bus", 50)


def _rounds(bench: Bench, args: argparse.Namespace) -> tuple[dict, dict, list, list]:
    """Latency and throughput of both paths, round by round, the order alternating."""
    lat: dict[str, list] = {"raw": [], "bus": []}
    tput: dict[str, list] = {"raw": [], "bus": []}
    lat_pairs, tput_pairs = [], []  # per round, bus over raw: paired, so that load drifts cancel
    for r in range(args.rounds):
        order = ("raw", "bus") if r % 2 == 0 else ("bus", "raw")
        p50 = {}
        for mode in order:
            xs = bench.latency(mode, args.pings)
            lat[mode] += xs
            p50[mode] = _pct(xs, 0.5)
        lat_pairs.append(p50["bus"] / p50["raw"])
        rate = {}
        for mode in order:
            t = bench.throughput(mode, args.messages)
            tput[mode].append(t)
            rate[mode] = t["received_per_s"]
        tput_pairs.append(rate["bus"] / rate["raw"])
    return lat, tput, lat_pairs, tput_pairs


def _stop_child(proc: subprocess.Popen) -> None:
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


def _figures(args: argparse.Namespace, lat: list, tput: list) -> dict:
    rates = [t["received_per_s"] for t in tput]
    return {
        "latency_p50_ms": _pct(lat, 0.5) * 1e3,
        "latency_p99_ms": _pct(lat, 0.99) * 1e3,
        "latency_samples": len(lat),
        "throughput_msg_per_s": statistics.median(rates),
        "throughput_rounds_msg_per_s": [round(x) for x in rates],
        "sender_rate_msg_per_s": statistics.median(t["sent_per_s"] for t in tput),
        "lost": sum(args.messages - t["count"] for t in tput),
    }


def _result(args: argparse.Namespace, auth: str, lat: dict, tput: dict, lat_pairs: list, tput_pairs: list,
            wall: float) -> dict:
    raw, bus = _figures(args, lat["raw"], tput["raw"]), _figures(args, lat["bus"], tput["bus"])
    return {
        "bench": "bus",
        "message": f"Command ({len(swarm_bus.encode(Command(robot='r1', tick=1, speed=12.5, turn_rate=0.25), src='robot/bench', seq=1))} bytes msgpack)",
        # Headline ratios: median over rounds of the paired (same-round) ratios.
        "latency_p50_ratio": round(statistics.median(lat_pairs), 3),
        "throughput_ratio": round(statistics.median(tput_pairs), 3),
        "latency_p50_ratio_pooled": round(bus["latency_p50_ms"] / raw["latency_p50_ms"], 3),
        "latency_p99_ratio_pooled": round(bus["latency_p99_ms"] / raw["latency_p99_ms"], 3),
        "throughput_ratio_of_medians": round(bus["throughput_msg_per_s"] / raw["throughput_msg_per_s"], 3),
        "latency_p50_ratio_rounds": [round(x, 3) for x in lat_pairs],
        "throughput_ratio_rounds": [round(x, 3) for x in tput_pairs],
        "target": {"latency_p50_ratio_max": 1.2, "throughput_ratio_min": 0.8},
        "raw": raw,
        "swarm_bus": bus,
        "rounds": args.rounds,
        "pings_per_round": args.pings,
        "messages_per_round": args.messages,
        "wall_s": round(wall, 2),
        "cpus": os.cpu_count(),
        "load_avg_1m": os.getloadavg()[0],
        "swarm_bus_schema": swarm_bus.SCHEMA_VERSION,
        "authentication": {"none": "none (raw and swarm_bus both plain)",
                           "usrpwd": "swarm_bus path: user/password + ACL at a router; raw path plain",
                           "mtls": "swarm_bus path: mutual TLS + user/password + ACL at a router; raw path plain"}[auth],
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=12)
    p.add_argument("--pings", type=int, default=250, help="ping-pongs per path per round")
    p.add_argument("--messages", type=int, default=15000, help="messages per path per throughput round")
    p.add_argument("--auth", choices=("none", "usrpwd", "mtls", "all"), default="all",
                   help="authentication on the swarm_bus path (default: all three in turn)")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--secure-connect", default=None, help=argparse.SUPPRESS)
    p.add_argument("--credentials", default=None, help=argparse.SUPPRESS)
    p.add_argument("--connect", help=argparse.SUPPRESS)
    p.add_argument("--swarm-id", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    return child(args) if args.child else parent(args)


if __name__ == "__main__":
    sys.exit(main())
