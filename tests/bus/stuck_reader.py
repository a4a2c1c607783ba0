"""A client that subscribes to `t/stuck` and then does nothing else: the test SIGSTOPs it, as
the chaos tests pause a robot. `python -m tests.bus.stuck_reader ENDPOINT LEASE_MS`."""

from __future__ import annotations

import sys
import time

from swarm_bus import SessionOptions, open_session


def main() -> None:
    endpoint, lease_ms = sys.argv[1], int(sys.argv[2])
    with open_session(SessionOptions(mode="client", connect=[endpoint], lease_ms=lease_ms)) as session:
        session.declare_subscriber("t/stuck", lambda sample: None)
        print("ready", flush=True)
        time.sleep(120)


if __name__ == "__main__":
    main()
