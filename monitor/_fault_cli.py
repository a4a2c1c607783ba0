"""`swarm fault`: one run-time fault to a running swarm's monitor, and its answer."""

from __future__ import annotations

import argparse
import sys
import threading
from typing import Any

import swarm_bus
from swarm_bus import Bus, Event, Fault, keys

# `swarm fault` exit codes: the monitor refused the request (invalid, or nobody in the run could
# carry it out: nothing changed) / it failed later or the monitor did not answer
FAULT_REJECTED_EXIT = 2
FAULT_FAILED_EXIT = 1

def accepted_line(f: dict, kind: str, target: str, at: float, swarm_id: str) -> str:
    """`swarm fault`'s answer: the fault as the monitor accepted it (a fault with no target, as a
    loss on every link, names none)."""
    what = " ".join(str(x) for x in (f.get("kind", kind), f.get("target", target)) if x)
    return f"accepted: {what} at tick {f.get('at', at):g} by the monitor of {swarm_id}"


def fault_main(argv: list[str] | None = None) -> int:
    """`swarm fault KIND [TARGET] [--at T] [--duration D] [--param KEY=JSON ...]`: one run-time fault
    to the monitor; waits for its fault_accepted or fault_rejected and says which."""
    import json
    import random

    ap = argparse.ArgumentParser(prog="swarm fault", description="Send one fault to a running swarm's monitor and "
                                 "wait for its answer (exit 0 accepted; 2 rejected: invalid, or the run cannot carry "
                                 "it out, e.g. a router fault with no router process; 1 no answer)",
                                 epilog="`swarm fault RUN KIND [TARGET] ...` (RUN a run folder, or a run id or folder "
                                        "name under runs/) takes --swarm-id, --connect and the credential from the "
                                        "run folder")
    ap.add_argument("kind", choices=swarm_bus.FAULT_KINDS)
    ap.add_argument("target", nargs="?", default="", help="robot id, comma list of ids, rule id (heal), or empty")
    ap.add_argument("--swarm-id", required=True)
    ap.add_argument("--at", type=float, default=0.0, help="tick to apply at (default: now)")
    ap.add_argument("--duration", type=float, default=0.0, help="ticks until the fault is undone (0 = never)")
    ap.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                    help="fault parameter, VALUE as JSON when it parses (probability=0.3, groups=[[\"r0\"],[\"r1\"]])")
    ap.add_argument("--wait", type=float, default=3.0, help="seconds to wait for the monitor to be seen")
    ap.add_argument("--reply-timeout", type=float, default=10.0, metavar="S",
                    help="seconds to wait for the monitor's accept or reject (default 10)")
    swarm_bus.add_session_arguments(ap)
    args = ap.parse_args(argv)
    params: dict[str, Any] = {}
    for p in args.param:
        k, eq, v = p.partition("=")
        if not eq or not k:
            print(f"swarm fault: --param {p!r}: expected KEY=VALUE", file=sys.stderr)
            return 2
        try:
            params[k] = json.loads(v)
        except json.JSONDecodeError:
            params[k] = v
    fault = Fault(kind=args.kind, target=args.target, at=args.at, duration=args.duration, params=params)
    try:
        Fault.from_fields(fault.to_fields(), "fault")  # the wire schema, before sending
    except swarm_bus.InvalidMessage as e:
        print(f"swarm fault: {e}", file=sys.stderr)
        return 2
    seen = threading.Event()
    answered = threading.Event()
    answer: list[Event] = []
    # A random seq base: the monitor answers by the request's (src, seq), and every operator is "cli"
    seq_base = random.SystemRandom().getrandbits(40) << 20
    with swarm_bus.open_session(swarm_bus.options_from_args(args)) as session:
        bus = Bus(session, args.swarm_id, "cli", listen_impairment_control=False, seq_base=seq_base)
        try:
            def on_event(ev, key) -> None:
                f = ev.fields if isinstance(ev.fields, dict) else {}
                if (ev.name in ("fault_accepted", "fault_rejected") and f.get("request_src") == "cli"
                        and f.get("request_seq") == fault.seq and fault.seq):
                    answer.append(ev)
                    answered.set()

            bus.subscribe(keys.event(args.swarm_id, "monitor"), on_event, expect=Event,
                          check=lambda m, k: None if m.src == "monitor" else "not from the monitor")
            bus.watch_alive(lambda name, alive: seen.set() if (name == "monitor" and alive) else None, role="monitor")
            if not seen.wait(args.wait):
                print(f"swarm fault: no monitor seen in swarm {args.swarm_id} within {args.wait} s", file=sys.stderr)
                return FAULT_FAILED_EXIT
            bus.publish(keys.fault_request(args.swarm_id), fault)
            if not answered.wait(args.reply_timeout):
                print(f"swarm fault: sent {args.kind} {args.target}, but the monitor of {args.swarm_id} did not answer "
                      f"within {args.reply_timeout:g} s (see its log)", file=sys.stderr)
                return FAULT_FAILED_EXIT
        finally:
            bus.close()
    ev = answer[0]
    if ev.name == "fault_rejected":
        print(f"swarm fault: rejected by the monitor: {ev.text}", file=sys.stderr)
        return FAULT_REJECTED_EXIT
    print(accepted_line((ev.fields or {}).get("fault") or {}, args.kind, args.target, args.at, args.swarm_id))
    return 0
