"""`swarm health NAME`: exit 0 when process NAME of the swarm holds its liveliness token.

A compose healthcheck (`swarm compose`): a service is healthy while its process is on
the bus, which is what the processes that depend on it need (a container that merely
runs may still be importing zenoh, or be cut off from the router). It opens a client
session with the service's own credential, which may query liveliness like any member
(docs/security.md), asks for the one token and closes; nothing is published."""

from __future__ import annotations

import sys


def _add_health(sub) -> None:
    from swarm_bus import add_session_arguments

    p = sub.add_parser("health", description="exit 0 if process NAME holds its liveliness token")
    p.add_argument("name", help="a process name: robot/ID, world, monitor, router, node/HOST, supervisor")
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--timeout", type=float, default=3.0, help="seconds to wait for the answer (default 3)")
    add_session_arguments(p)
    p.set_defaults(func=health_main)


VERBS = {"health": _add_health}


def health_main(args) -> int:
    from swarm_bus import keys, open_session, options_from_args

    try:
        role, _, ident = args.name.partition("/")
        key = keys.liveliness(args.swarm_id, role, ident or None)
        opts = options_from_args(args)
    except ValueError as e:
        print(f"swarm health: {e}", file=sys.stderr)
        return 2
    try:
        with open_session(opts) as session:
            replies = session.liveliness().get(key, timeout=args.timeout)
            alive = any(getattr(r, "ok", None) is not None for r in replies)
    except Exception as e:  # no router, refused credential: not healthy
        print(f"swarm health: {args.name}: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    print(f"{args.name}: {'alive' if alive else 'not alive'}")
    return 0 if alive else 1
