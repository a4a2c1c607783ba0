"""A process that stops reading (SIGSTOP) must not stop the swarm's router for the others.

Zenoh's router forwards a BLOCK message into every subscriber's queue. Once a stopped
subscriber's lease runs out while its queue is full, each forward to it waits Zenoh's
`wait_before_close` (5 s by default) before the router gives up on it, and it waits on one
of the router's two receive workers: nothing else moves meanwhile. swarm_bus caps
that wait on routers and peers (BLOCKED_SEND_LIMIT_US) and gives them four receive workers
(FORWARDING_ZENOH_RUNTIME); the ablation puts Zenoh's defaults back and the stall returns.
Each of the two alone still stalled now and then (see docs/protocol.md, "Sessions"). Another
wait, Zenoh's 10 s TCP linger on close, is the four workers' to absorb (same section)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from swarm_bus import SessionOptions, open_session
from swarm_bus._session import BLOCKED_SEND_KEY, BLOCKED_SEND_LIMIT_US, FORWARDING_ZENOH_RUNTIME
from tests.helpers import REPO, free_port, kill_tree, wait_until

pytestmark = pytest.mark.integration

LEASE_MS = 1000
PAYLOAD = 20_000  # bytes: fast enough to fill the stopped reader's queue as its lease runs out
RATE = 2000  # puts per second
SECONDS = 3.0
ZENOH_DEFAULT_RUNTIME = "(rx: (worker_threads: 2))"  # Zenoh's own: two receive workers


def _start(args: list[str], ready: str, runtime: str | None = None) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
    if runtime is not None:
        env["ZENOH_RUNTIME"] = runtime
    p = subprocess.Popen([sys.executable, *args], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         start_new_session=True, text=True, env=env)
    line = p.stdout.readline()
    if ready not in line:
        kill_tree(p)
        raise AssertionError(f"{args}: expected {ready!r}, got {line!r}")
    return p


def longest_silence(router_cfg: list[str], router_runtime: str | None = None) -> float:
    """Seconds of the longest gap a live subscriber saw while a stopped one's lease ran out. It is
    the publisher's own: each sample it hears is a put that returned, so a gap is the publisher
    held up because the router stopped reading it (the whole bus stalled for its senders). A
    listener in a session of its own saw the stall too, but with Zenoh's defaults only in about
    half the runs, too few for the ablation to fail reliably."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    cfg = [a for c in router_cfg for a in ("--cfg", c)]
    router = _start(["-m", "deploy.cli", "router", "--insecure", "--listen", endpoint, "--lease-ms", str(LEASE_MS), *cfg],
                    "listening", router_runtime)
    reader = None
    try:
        reader = _start(["-m", "tests.bus.stuck_reader", endpoint, str(LEASE_MS)], "ready")
        arrivals: list[float] = []
        with open_session(SessionOptions(mode="client", connect=[endpoint], lease_ms=LEASE_MS)) as session:
            import zenoh

            session.declare_subscriber("t/stuck", lambda sample: arrivals.append(time.monotonic()))
            pub = session.declare_publisher("t/stuck", congestion_control=zenoh.CongestionControl.BLOCK)
            payload = bytes(PAYLOAD)
            pub.put(payload)
            wait_until(lambda: arrivals, what="the live subscriber's first sample")
            os.kill(reader.pid, signal.SIGSTOP)
            start, n = time.monotonic(), 0
            while time.monotonic() - start < SECONDS:
                pub.put(payload)
                n += 1
                time.sleep(max(0.0, start + n / RATE - time.monotonic()))
            time.sleep(0.5)
        times = sorted(t for t in arrivals if t >= start) + [start + SECONDS]
        return max(b - a for a, b in zip([start] + times, times))
    finally:
        if reader is not None:
            os.kill(reader.pid, signal.SIGCONT)
            kill_tree(reader)
        router.send_signal(signal.SIGTERM)
        try:
            router.wait(10)
        finally:
            kill_tree(router)


def test_a_stopped_reader_holds_the_router_at_most_the_blocked_send_limit():
    gap = longest_silence([])
    assert gap < 1.0, f"the live subscriber heard nothing for {gap:.2f} s (limit {BLOCKED_SEND_LIMIT_US / 1e6:g} s a message)"


def test_with_zenohs_defaults_the_stopped_reader_stalls_the_router():
    """The ablation: Zenoh's own 5 s wait before closing a full queue, on its two receive workers."""
    assert FORWARDING_ZENOH_RUNTIME != ZENOH_DEFAULT_RUNTIME
    gap = longest_silence([f"{BLOCKED_SEND_KEY}:5000000"], ZENOH_DEFAULT_RUNTIME)
    assert gap >= 4.0, f"longest silence {gap:.2f} s: the stall this limit prevents did not happen, so the test proves nothing"
