"""`swarm router`: a Zenoh session in router mode, so robots on several hosts join one swarm.

No zenohd exists on PyPI here; a Python session with mode "router" routes between
client and peer sessions (ZENOH_NOTES). It runs until SIGTERM or SIGINT and closes
its session on the way out (an open session keeps a process from exiting)."""

from __future__ import annotations

import signal
import sys
import threading

from swarm_bus import SessionOptions, keys, open_session

DEFAULT_LISTEN = "tcp/0.0.0.0:7447"


def run_router(listen: list[str], swarm_id: str = "", lease_ms: int | None = None, cfg: list[str] = ()) -> int:
    stop = threading.Event()

    def on_signal(signum, frame) -> None:
        stop.set()

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        opts = SessionOptions(mode="router", listen=list(listen) or [DEFAULT_LISTEN], lease_ms=lease_ms, overrides=list(cfg))
        try:
            ctx = open_session(opts)
            session = ctx.__enter__()
        except Exception as e:
            print(f"swarm router: cannot listen on {', '.join(opts.listen)}: {e}", file=sys.stderr)
            return 1
        try:
            token = None
            if swarm_id:
                # lets `swarm up --router` see that the router is there before it starts the rest
                token = session.liveliness().declare_token(keys.liveliness(swarm_id, "router"))
            print(f"swarm router: listening on {', '.join(opts.listen)} (zid {session.zid()})", flush=True)
            while not stop.wait(0.5):
                pass
            print("swarm router: stopping", flush=True)
            if token is not None:
                token.undeclare()
        finally:
            ctx.__exit__(None, None, None)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return 0
