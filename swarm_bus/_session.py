"""One factory for every process's Zenoh session.

Turns a few arguments (mode, listen, connect, lease, ``--cfg KEY:JSON5``) into a
``zenoh.Config`` with multicast scouting off unless asked, in the manner of
zenoh-python's examples. Sessions are always opened in a ``with`` block:
a session left open keeps the process from exiting (see ZENOH_NOTES).
"""

from __future__ import annotations

import argparse
import contextlib
import json
from dataclasses import dataclass, field
from typing import Iterator, Sequence

MODES = ("peer", "client", "router")


@dataclass
class SessionOptions:
    mode: str = "peer"
    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    lease_ms: int | None = None  # transport lease; a hung peer is dropped after ~0.75 x this
    multicast: bool = False
    overrides: list[str] = field(default_factory=list)  # "KEY:JSON5"
    connect_timeout_ms: int | None = None  # -1 = wait for the endpoint forever (clients of a router)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r}: allowed values are {', '.join(MODES)}")
        for o in self.overrides:
            if ":" not in o:
                raise ValueError(f"--cfg {o!r}: expected KEY:JSON5, e.g. transport/link/tx/lease:1000")

    def to_args(self) -> list[str]:
        """The command-line flags that rebuild these options in a child process."""
        out = ["--mode", self.mode]
        for e in self.listen:
            out += ["--listen", e]
        for e in self.connect:
            out += ["--connect", e]
        if self.lease_ms is not None:
            out += ["--lease-ms", str(self.lease_ms)]
        if self.multicast:
            out += ["--multicast"]
        if self.connect_timeout_ms is not None:
            out += ["--connect-timeout-ms", str(self.connect_timeout_ms)]
        for o in self.overrides:
            out += ["--cfg", o]
        return out


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("zenoh session")
    g.add_argument("--mode", choices=MODES, default="peer", help="zenoh session mode (default: peer)")
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="endpoint to connect to (repeatable)")
    g.add_argument("--lease-ms", type=int, default=None, help="transport lease in ms (a hung peer is noticed after about 0.75 of it)")
    g.add_argument("--multicast", action="store_true", help="turn multicast scouting on (off by default)")
    g.add_argument("--connect-timeout-ms", type=int, default=None, help="-1 waits (and retries) for the connect endpoints forever")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5", help="raw zenoh config override, e.g. transport/link/tx/lease:1000 (repeatable)")
    g.add_argument("--impair", action="append", default=[], metavar="RULE_JSON", help='impairment rule in force from the start, e.g. \'{"id":"l","loss":0.2}\' (repeatable)')


def impairment_rules_from_args(args: argparse.Namespace) -> list[dict]:
    rules = []
    for text in getattr(args, "impair", []) or []:
        try:
            rule = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"--impair {text!r}: not JSON ({e})") from None
        if not isinstance(rule, dict):
            raise ValueError(f"--impair {text!r}: expected a JSON object")
        rules.append(rule)
    return rules


def options_from_args(args: argparse.Namespace) -> SessionOptions:
    return SessionOptions(
        mode=args.mode,
        listen=list(args.listen),
        connect=list(args.connect),
        lease_ms=args.lease_ms,
        multicast=args.multicast,
        overrides=list(args.cfg),
        connect_timeout_ms=args.connect_timeout_ms,
    )


def make_config(opts: SessionOptions):
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(opts.mode))
    conf.insert_json5("scouting/multicast/enabled", "true" if opts.multicast else "false")
    if opts.listen:
        conf.insert_json5("listen/endpoints", json.dumps(opts.listen))
    elif opts.mode == "peer":
        # A peer that does not say where to listen takes a free loopback port, never all interfaces.
        conf.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    if opts.connect:
        conf.insert_json5("connect/endpoints", json.dumps(opts.connect))
    if opts.connect_timeout_ms is not None:
        conf.insert_json5("connect/timeout_ms", json.dumps(opts.connect_timeout_ms))
    if opts.lease_ms is not None:
        conf.insert_json5("transport/link/tx/lease", json.dumps(opts.lease_ms))
    for o in opts.overrides:
        key, _, value = o.partition(":")
        try:
            conf.insert_json5(key, value)
        except Exception as e:
            raise ValueError(f"--cfg {o!r}: zenoh rejected it: {e}") from None
    return conf


@contextlib.contextmanager
def open_session(opts: SessionOptions) -> Iterator["object"]:
    """``with open_session(opts) as session:`` -- closed on every way out."""
    import zenoh

    session = zenoh.open(make_config(opts))
    try:
        yield session
    finally:
        with contextlib.suppress(Exception):
            session.close()


def split_endpoints(values: Sequence[str]) -> list[str]:
    out: list[str] = []
    for v in values:
        out.extend(p for p in v.split(",") if p)
    return out
