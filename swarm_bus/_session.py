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
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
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
    # identity (docs/security.md): Zenoh user/password and mutual TLS; files, never secrets on a command line
    user: str | None = None
    password_file: str | None = None
    tls_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    auth_dictionary: str | None = None  # a router: the user:password list it checks clients against
    acl_file: str | None = None  # a router: JSON of Zenoh's access_control config (swarm_bus.access_control)
    # Zenoh's runtime (ZENOH_RUNTIME's syntax) for this process, set only while its session opens;
    # None: FORWARDING_ZENOH_RUNTIME for routers and peers, Zenoh's default for clients. Not a flag.
    runtime: str | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode {self.mode!r}: allowed values are {', '.join(MODES)}")
        for o in self.overrides:
            if ":" not in o:
                raise ValueError(f"--cfg {o!r}: expected KEY:JSON5, e.g. transport/link/tx/lease:1000")
        if (self.user is None) != (self.password_file is None):
            raise ValueError("--user and --password-file go together")
        tls = (self.tls_ca, self.tls_cert, self.tls_key)
        if any(t is not None for t in tls) and not all(t is not None for t in tls):
            raise ValueError("--tls-ca, --tls-cert and --tls-key go together")

    def to_args(self) -> list[str]:
        """The command-line flags that rebuild these options in a child process."""
        out = ["--zenoh-mode", self.mode]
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
        for flag, value in self._identity_flags():
            out += [flag, value]
        for o in self.overrides:
            out += ["--cfg", o]
        return out

    def _identity_flags(self) -> list[tuple[str, str]]:
        pairs = [("--user", self.user), ("--password-file", self.password_file), ("--tls-ca", self.tls_ca),
                 ("--tls-cert", self.tls_cert), ("--tls-key", self.tls_key),
                 ("--auth-dictionary", self.auth_dictionary), ("--acl-file", self.acl_file)]
        return [(f, v) for f, v in pairs if v is not None]

    @property
    def authenticated(self) -> bool:
        return self.user is not None or self.tls_cert is not None


class DeprecatedSpelling(argparse.Action):
    """An old flag name that still works, saying once on stderr which name replaced it."""

    def __init__(self, option_strings, dest, new: str = "", **kw):
        self.new = new
        super().__init__(option_strings, dest, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: {option_string} {values} is deprecated, say {self.new} {values}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def add_session_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("zenoh session")
    g.add_argument("--zenoh-mode", dest="mode", choices=MODES, default="peer",
                   help="zenoh session mode (default: peer)")
    g.add_argument("--mode", dest="mode", choices=MODES, action=DeprecatedSpelling, new="--zenoh-mode",
                   help=argparse.SUPPRESS)
    g.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    g.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="endpoint to connect to (repeatable)")
    g.add_argument("--lease-ms", type=int, default=None, help="transport lease in ms (a hung peer is noticed after about 0.75 of it)")
    g.add_argument("--multicast", action="store_true", help="turn multicast scouting on (off by default)")
    g.add_argument("--connect-timeout-ms", type=int, default=None, help="-1 waits (and retries) for the connect endpoints forever")
    g.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5", help="raw zenoh config override, e.g. transport/link/tx/lease:1000 (repeatable)")
    g.add_argument("--user", default=None, help="zenoh user/password authentication: this process's user name")
    g.add_argument("--password-file", default=None, metavar="FILE", help="file holding --user's password (mode 0600)")
    g.add_argument("--tls-ca", default=None, metavar="PEM", help="mutual TLS: the swarm CA that signs every peer's certificate")
    g.add_argument("--tls-cert", default=None, metavar="PEM", help="mutual TLS: this process's certificate (common name = its principal)")
    g.add_argument("--tls-key", default=None, metavar="PEM", help="mutual TLS: this process's private key")
    g.add_argument("--auth-dictionary", default=None, metavar="FILE", help="a router: user:password lines it admits")
    g.add_argument("--acl-file", default=None, metavar="JSON", help="a router: zenoh access_control config it enforces")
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
        user=getattr(args, "user", None),
        password_file=getattr(args, "password_file", None),
        tls_ca=getattr(args, "tls_ca", None),
        tls_cert=getattr(args, "tls_cert", None),
        tls_key=getattr(args, "tls_key", None),
        auth_dictionary=getattr(args, "auth_dictionary", None),
        acl_file=getattr(args, "acl_file", None),
    )


# A router or peer forwards every BLOCK message to every subscriber. When one subscriber's
# queue is full, the forward waits up to this long, then Zenoh closes that subscriber's session
# (it reconnects as after a lease). Zenoh's default (5 s) let one SIGSTOPped robot, whose lease
# ran out while its queue filled, hold every message to every process for 5 s per message
# caught behind it (tests/bus/test_stuck_reader.py); a reader that keeps reading never waits.
BLOCKED_SEND_KEY = "transport/link/tx/queue/congestion_control/block/wait_before_close"
BLOCKED_SEND_LIMIT_US = 100_000
# A forward that waits blocks one of Zenoh's receive workers (2 by default) meanwhile; with
# those all waiting, no link is read at all, and the limit above stops nothing.
FORWARDING_ZENOH_RUNTIME = "(rx: (worker_threads: 4))"


@contextlib.contextmanager
def _runtime_while_opening(opts: SessionOptions) -> Iterator[None]:
    """ZENOH_RUNTIME set to the session's runtime (SessionOptions.runtime; routers and peers:
    FORWARDING_ZENOH_RUNTIME) while it opens, unless the user set ZENOH_RUNTIME. Zenoh reads it
    once per process, at its first session; removed again after, so neither a child process
    nor a later launch from this one (a test's) inherits it."""
    runtime = opts.runtime or (FORWARDING_ZENOH_RUNTIME if opts.mode in ("router", "peer") else None)
    if runtime is None or "ZENOH_RUNTIME" in os.environ:
        yield
        return
    os.environ["ZENOH_RUNTIME"] = runtime
    try:
        yield
    finally:
        os.environ.pop("ZENOH_RUNTIME", None)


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
    if opts.mode in ("router", "peer"):
        conf.insert_json5(BLOCKED_SEND_KEY, json.dumps(BLOCKED_SEND_LIMIT_US))
    _apply_identity(conf, opts)
    for o in opts.overrides:
        key, _, value = o.partition(":")
        try:
            conf.insert_json5(key, value)
        except Exception as e:
            raise ValueError(f"--cfg {o!r}: zenoh rejected it: {e}") from None
    return conf


def _read(path: str, what: str) -> str:
    try:
        return Path(path).read_text()
    except OSError as e:
        raise ValueError(f"{what} {path!r}: cannot read it: {e.strerror or e}") from None


def _apply_identity(conf, opts: SessionOptions) -> None:
    """Zenoh's own authentication and access control (transport/auth/usrpwd, transport/link/tls,
    access_control); nothing of our own on the wire."""
    if opts.user is not None:
        password = _read(opts.password_file, "--password-file").strip()
        if not password:
            raise ValueError(f"--password-file {opts.password_file!r} is empty")
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(opts.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    if opts.auth_dictionary is not None:
        _read(opts.auth_dictionary, "--auth-dictionary")  # a clear error now rather than zenoh's later
        conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(Path(opts.auth_dictionary).resolve())))
    if opts.tls_cert is not None:
        for flag, path in (("--tls-ca", opts.tls_ca), ("--tls-cert", opts.tls_cert), ("--tls-key", opts.tls_key)):
            _read(path, flag)
        tls = {"root_ca_certificate": opts.tls_ca, "enable_mtls": True, "verify_name_on_connect": True,
               "listen_certificate": opts.tls_cert, "listen_private_key": opts.tls_key,
               "connect_certificate": opts.tls_cert, "connect_private_key": opts.tls_key}
        for k, v in tls.items():
            conf.insert_json5(f"transport/link/tls/{k}", json.dumps(str(Path(v).resolve()) if isinstance(v, str) else v))
    if opts.acl_file is not None:
        text = _read(opts.acl_file, "--acl-file")
        try:
            json.loads(text)
        except json.JSONDecodeError as e:
            raise ValueError(f"--acl-file {opts.acl_file!r}: not JSON ({e})") from None
        conf.insert_json5("access_control", text)


@contextlib.contextmanager
def open_session(opts: SessionOptions) -> Iterator["object"]:
    """``with open_session(opts) as session:`` -- closed on every way out."""
    import zenoh

    with _runtime_while_opening(opts):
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
