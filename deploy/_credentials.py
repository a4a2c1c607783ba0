"""`swarm credentials SCENARIO --swarm-id ID --out DIR`: a swarm's CA, a certificate and password
per process, and its ACL (swarm_bus/security.py; docs/security.md)."""

from __future__ import annotations

import sys


def _add_credentials(sub) -> None:
    cr = sub.add_parser("credentials")
    cr.add_argument("scenario")
    cr.add_argument("--scale", action="append", default=[], metavar="GROUP=N")
    cr.add_argument("--swarm-id", required=True)
    cr.add_argument("--out", required=True, metavar="DIR", help="folder to write (mode 0700; files 0600); rerun to rotate")
    cr.add_argument("--host", action="append", default=[], metavar="NAME_OR_IP",
                    help="an address clients dial the router by (repeatable; localhost, 127.0.0.1, router always)")
    cr.add_argument("--no-tls", action="store_true", help="user/password only (no CA, no certificates)")
    cr.add_argument("--ros2-bridge", action="append", default=[], metavar="ID:NAMESPACE[:ROLE]",
                    help="a credential ros2-ID for `swarm ros2-bridge --robot ID --namespace NAMESPACE [--role ROLE]`, "
                         "granted exactly that bridge's ROS 2 keys (repeatable; needs the [ros2] extra)")
    cr.add_argument("--ros2-domain", type=int, default=0, help="the bridges' ROS_DOMAIN_ID (default 0)")
    cr.add_argument("--ros2-node", default=None, help="the bridges' --node-name (default alliance_bridge)")
    cr.set_defaults(func=credentials_main)


VERBS = {"credentials": _add_credentials}


def credentials_main(args) -> int:
    from swarm_bus import keys, security

    from . import _scenarios

    sc = _scenarios.resolve(args.scenario, scale=args.scale)
    try:
        keys.check_chunk(args.swarm_id, "--swarm-id")
        bridges = _ros2_bridge_grants(args, [r.id for r in sc.robots])
    except ValueError as e:
        print(f"swarm credentials: {e}", file=sys.stderr)
        return 2
    hosts = ["localhost", "127.0.0.1", "router", *args.host]
    creds = security.make_credentials(args.out, args.swarm_id, [r.id for r in sc.robots], tls=not args.no_tls,
                                      router_hosts=hosts, hosts=list(sc.hosts), extra=bridges)
    print(f"wrote credentials for {len(sc.robots)} robots (agent and driver each), "
          f"{len(security.SERVICE_PRINCIPALS)} services{f', {len(bridges)} ros2 bridges' if bridges else ''} "
          f"of swarm {args.swarm_id} to {creds.folder}"
          + (f", and for the swarm node of host{'s' if len(sc.hosts) > 1 else ''} {', '.join(sc.hosts)}" if sc.hosts else ""))
    return 0


def _ros2_bridge_grants(args, robot_ids: list[str]) -> list:
    """`swarm credentials --ros2-bridge ID:NS[:ROLE]`: the bridges' grants (ValueError names the bad one)."""
    if not args.ros2_bridge:
        return []
    from ._ros2 import Ros2Missing
    from ._ros2_bridge import DEFAULT_NODE, bridge_grant, parse_bridge_spec

    out, seen = [], set()
    for spec in args.ros2_bridge:
        robot, ns, role = parse_bridge_spec(spec)
        if robot not in robot_ids:
            raise ValueError(f"--ros2-bridge {spec!r}: robot {robot!r} is not in the scenario ({', '.join(robot_ids)})")
        if robot in seen:
            raise ValueError(f"--ros2-bridge {spec!r}: robot {robot!r} has a bridge already (one credential each)")
        seen.add(robot)
        try:
            out.append(bridge_grant(args.swarm_id, robot, ns, role, args.ros2_domain, args.ros2_node or DEFAULT_NODE))
        except Ros2Missing as e:
            raise ValueError(str(e)) from None
    return out
