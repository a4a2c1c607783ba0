"""`swarm router`: a Zenoh session in router mode, so robots on several hosts join one swarm.

No zenohd exists on PyPI here; a Python session with mode "router" routes between
client and peer sessions (ZENOH_NOTES). It runs until SIGTERM or SIGINT and closes
its session on the way out (an open session keeps a process from exiting).

By default it listens with TLS on loopback only and needs `--credentials DIR` (from
`swarm credentials`): it admits only clients with a certificate from the swarm's CA and
a password from its list, and enforces the swarm's ACL (docs/security.md). Listening on
all interfaces, or without credentials (`--insecure`), has to be asked for."""

from __future__ import annotations

import signal
import sys
import threading

from swarm_bus import SessionOptions, keys, open_session, security
from swarm_bus.runtime import install_stop_signals

DEFAULT_LISTEN = "tls/127.0.0.1:7447"


def run_router(listen: list[str], swarm_id: str = "", lease_ms: int | None = None, cfg: list[str] = (),
               credentials: str | None = None, insecure: bool = False, until_end: bool = False,
               denied_file: str | None = None) -> int:
    if credentials is None and not insecure:
        print("swarm router: needs --credentials DIR (made by `swarm credentials`), or --insecure to admit anyone",
              file=sys.stderr)
        return 2
    if credentials is not None and insecure:
        print("swarm router: --credentials and --insecure exclude each other", file=sys.stderr)
        return 2
    if until_end and not swarm_id:
        print("swarm router: --until-end needs --swarm-id (the swarm whose end it waits for)", file=sys.stderr)
        return 2
    opts = SessionOptions(mode="router", listen=list(listen) or [DEFAULT_LISTEN], lease_ms=lease_ms, overrides=list(cfg))
    if credentials is not None:
        try:
            creds = security.load_credentials(credentials)
        except ValueError as e:
            print(f"swarm router: {e}", file=sys.stderr)
            return 2
        plain = [e for e in opts.listen if not e.startswith(("tls/", "quic/"))]
        if creds.tls and plain:
            print(f"swarm router: {', '.join(plain)}: with TLS credentials every endpoint must be tls/ "
                  "(a plain endpoint would carry passwords and traffic in the clear)", file=sys.stderr)
            return 2
        opts = security.with_identity(opts, creds, "router", router=True)
    stop = threading.Event()
    denials = _Denials(denied_file) if credentials is not None else None

    undo_signals = install_stop_signals(lambda _signum: stop.set(), (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    try:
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
            how = "insecure: no authentication, no ACL" if insecure else \
                f"{'mutual TLS + ' if opts.tls_cert else ''}user/password, ACL from {opts.acl_file}"
            print(f"swarm router: listening on {', '.join(opts.listen)} (zid {session.zid()}; {how})", flush=True)
            end = EndWatch(session, swarm_id) if until_end else None
            while not stop.wait(0.5):
                if denials is not None:
                    denials.save()
                if end is not None and end.over():
                    print(f"swarm router: the run is over ({end.why}); leaving", flush=True)
                    break
            print("swarm router: stopping", flush=True)
            if token is not None:
                token.undeclare()
        finally:
            ctx.__exit__(None, None, None)
            if denials is not None:
                denials.save(final=True)
    finally:
        undo_signals()
    return 0


class _Denials:
    """Refused logins (swarm_bus.denials): one line each on stdout (the first REFUSALS_SAID), and
    the counts in `path` whenever they change, so that `swarm up` reads them at the end."""

    REFUSALS_SAID = 20  # a flood of bad logins is counted, not printed

    def __init__(self, path: str | None):
        from swarm_bus import denials as _denials

        self._denials = _denials
        self.path = path
        # a router restarted (a router fault) goes on counting where its predecessor stopped
        self.log = _denials.capture_zenoh_log(on_refusal=self._said,
                                              counter=_denials.DenialCounter(_denials.read_counts(path) if path else None))
        self._said_count = 0
        self._saved = self.log.counter.counts()

    def _said(self, refusal: str) -> None:  # the log reader's thread
        self._said_count += 1
        if self._said_count <= self.REFUSALS_SAID:
            print(f"swarm router: refused a login: {refusal}", flush=True)
        elif self._said_count == self.REFUSALS_SAID + 1:
            print("swarm router: further refused logins are counted, not printed", flush=True)

    def save(self, final: bool = False) -> None:
        if final:
            self.log.sync()
        counts = self.log.counter.counts()
        if counts == self._saved and not final:
            return
        self._saved = counts
        if self.path:
            try:
                self._denials.write_counts(self.path, counts)
            except OSError as e:
                print(f"swarm router: cannot write {self.path}: {e}", file=sys.stderr)
        if final and counts["denied"]:
            print("swarm router: refused logins: " + ", ".join(f"{k} {n}" for k, n in sorted(counts["denied"].items())),
                  flush=True)


class EndWatch:
    """`--until-end` (compose): the run is over once the world's Clock(end) was seen and the
    monitor's liveliness token is gone (it has written its report), or END_GRACE_SECONDS
    after the end at the latest. Until then every process still has its router, so
    nothing is torn down before the report exists."""

    END_GRACE_SECONDS = 120.0

    def __init__(self, session, swarm_id: str):
        import time

        from swarm_bus import ClockMessage, decode

        self._time = time.monotonic
        self.ended_at: float | None = None
        self.monitor_alive = False
        self.why = ""

        def on_clock(sample) -> None:  # zenoh thread: flags only
            try:
                msg = decode(sample.payload.to_bytes(), expect=ClockMessage)
            except Exception:
                return
            if msg.phase == "end" and msg.src in ("world", "supervisor") and self.ended_at is None:
                self.ended_at = self._time()

        import zenoh

        def on_monitor(sample) -> None:
            self.monitor_alive = sample.kind == zenoh.SampleKind.PUT

        self._subs = [session.declare_subscriber(keys.clock(swarm_id), on_clock),
                      session.liveliness().declare_subscriber(keys.liveliness(swarm_id, "monitor"), on_monitor,
                                                              history=True)]

    def over(self) -> bool:
        if self.ended_at is None:
            return False
        if not self.monitor_alive:
            self.why = "the world's end was seen and the monitor has left"
            return True
        if self._time() - self.ended_at > self.END_GRACE_SECONDS:
            self.why = f"the monitor is still there {self.END_GRACE_SECONDS:.0f} s after the end"
            return True
        return False


def _add_router(sub) -> None:
    rt = sub.add_parser("router")
    rt.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                    help="default tls/127.0.0.1:7447; other hosts need e.g. tls/0.0.0.0:7447 (repeatable)")
    rt.add_argument("--swarm-id", default="", help="declare alive/router in this swarm (used by swarm up --router)")
    rt.add_argument("--lease-ms", type=int, default=None)
    rt.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5")
    rt.add_argument("--credentials", default=None, metavar="DIR", help="the swarm's credentials (`swarm credentials`): "
                    "TLS certificate, user list and ACL of the router")
    rt.add_argument("--insecure", action="store_true", help="admit any client, no ACL (a trusted network only)")
    rt.add_argument("--until-end", action="store_true", help="leave once the run of --swarm-id has ended and its "
                    "monitor has gone (compose: the last container to exit)")
    rt.add_argument("--denied-file", default=None, metavar="JSON", help="keep the count of refused logins in this "
                    "file (used by swarm up --router; docs/security.md, \"Denials\")")
    rt.set_defaults(func=lambda args: run_router(args.listen, args.swarm_id, args.lease_ms, args.cfg, args.credentials,
                                                 args.insecure, until_end=args.until_end, denied_file=args.denied_file))


VERBS = {"router": _add_router}
