"""Logins a hub or router refused, counted from Zenoh's own log (docs/security.md, "Denials").

Zenoh 1.10 reports a refused login only as a log event of its transport: the wrong password
and the unknown user as DEBUG events of the handshake (`zenoh_transport::unicast::
establishment::accept`), a session without a credential likewise, and a TLS certificate of
another CA as a WARN of `zenoh_link_tls::unicast`. None names the client; the connection
accepted just before it on the same acceptor thread does (`zenoh_link_tcp` / `zenoh_link_tls`,
DEBUG, with the certificate's common name over TLS). Those targets log once per connection,
never per message, so counting them costs nothing on the happy path.

`DenialCounter` parses the lines (pure); `capture_zenoh_log` points Zenoh's log (written by
Rust to file descriptor 1, process-wide) at a pipe that a thread feeds to a counter, and keeps
Python's own stdout where it was. An ACL denial is logged only at TRACE, beside every allowed
message, so it is not counted (docs/security.md says why and what it costs).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
import threading
from pathlib import Path

# Zenoh's log targets that say who connected and which logins failed: once per connection
LOG_FILTER = ("zenoh_transport::unicast::establishment::accept=debug,zenoh_link_tcp::unicast=debug,"
              "zenoh_link_tls::unicast=debug")
MAX_KEYS = 64  # distinct principals/addresses kept; the rest count under OTHER
OTHER = "other"
UNKNOWN = "unknown address"

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
# 2026-12-23T15:47:40.556400Z DEBUG acc-0 ThreadId(05) target: message
_LINE = re.compile(r"^\d{4}-\d\d-\d\dT[\d:.]+Z\s+(TRACE|DEBUG|INFO|WARN|ERROR)\s+(.*?)\s*(ThreadId\(\d+\))\s+([\w:]+):\s(.*)$")
_ACCEPTED = re.compile(r"^Accepted (?:TCP|TLS) connection on \S+: (\S+?)(?::\d+)?\.?(?:\s+Common Name: (.+?)\.?)?$")
_REASONS = (("Recv OpenSyn. Invalid password", "wrong password"), ("Recv OpenSyn. Invalid user", "unknown user"),
            ("Recv InitSyn. Expected extension", "no credential"), ("invalid peer certificate", "bad certificate"))


def is_zenoh_line(line: str) -> bool:
    return _LINE.match(_ANSI.sub("", line)) is not None


class DenialCounter:
    """Refused logins by who (the certificate's common name, else the client's address) and
    by reason; at most MAX_KEYS distinct names (the rest under OTHER). Thread-safe."""

    def __init__(self, counts: dict | None = None) -> None:
        self._lock = threading.Lock()
        self.by_who: dict[str, int] = {}
        self.by_reason: dict[str, int] = {}
        self._last_accept: dict[str, tuple[str, str]] = {}  # thread -> (address, common name)
        self._latest: tuple[str, str] = ("", "")
        if counts:
            self.merge(counts)

    def feed(self, line: str) -> str | None:
        """One line of Zenoh's log; returns "WHO (REASON)" when it was a refused login."""
        m = _LINE.match(_ANSI.sub("", line.rstrip("\n")))
        if m is None:
            return None
        thread, message = m.group(2) + m.group(3), m.group(5)
        acc = _ACCEPTED.match(message)
        if acc is not None:
            with self._lock:
                self._last_accept[thread] = self._latest = (acc.group(1), acc.group(2) or "")
            return None
        reason = next((r for text, r in _REASONS if text in message), None)
        if reason is None:
            return None
        with self._lock:
            # the handshake that failed follows its connection's accept on the same thread; a TLS
            # handshake that fails (bad certificate) was never accepted, so its address is unknown
            # (or, if the handshake ran on another thread, the latest connection accepted)
            address, name = self._last_accept.pop(thread, self._latest) if reason != "bad certificate" else ("", "")
            who = name or address or UNKNOWN
            self._add(who, reason, 1)
        return f"{who} ({reason})"

    def _add(self, who: str, reason: str, n: int) -> None:
        if who not in self.by_who and len(self.by_who) >= MAX_KEYS:
            who = OTHER
        self.by_who[who] = self.by_who.get(who, 0) + n
        if reason in self.by_reason or len(self.by_reason) < MAX_KEYS:
            self.by_reason[reason] = self.by_reason.get(reason, 0) + n

    def merge(self, counts: dict) -> None:
        """Add counts of the shape `counts()` returns (a router's earlier incarnation)."""
        with self._lock:
            for who, n in _int_map(counts.get("denied")).items():
                if who not in self.by_who and len(self.by_who) >= MAX_KEYS:
                    who = OTHER
                self.by_who[who] = self.by_who.get(who, 0) + n
            for reason, n in _int_map(counts.get("denied_reasons")).items():
                if reason in self.by_reason or len(self.by_reason) < MAX_KEYS:
                    self.by_reason[reason] = self.by_reason.get(reason, 0) + n

    def counts(self) -> dict:
        with self._lock:
            return {"denied": dict(self.by_who), "denied_reasons": dict(self.by_reason)}

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.by_who.values())


def _int_map(value) -> dict[str, int]:
    if not isinstance(value, dict):
        return {}
    return {str(k)[:128]: v for k, v in list(value.items())[:MAX_KEYS * 2]
            if isinstance(v, int) and not isinstance(v, bool) and v > 0}


def read_counts(path: str | Path) -> dict:
    """A counts file written by `write_counts` ({} when absent or unreadable)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict):
        return {}
    return {"denied": _int_map(data.get("denied")), "denied_reasons": _int_map(data.get("denied_reasons"))}


def write_counts(path: str | Path, counts: dict) -> None:
    from .runtime import write_json_atomic

    write_json_atomic(path, counts, indent=1)


class ZenohLog:
    """Zenoh's log of this process, read from a pipe: counted, copied to `log_path`, and each
    refused login passed to `on_refusal`. Anything else written to file descriptor 1 (not by
    Python's sys.stdout, which keeps the original) is passed on to where it used to go."""

    _SYNC = "\x00swarm-denials-sync "

    def __init__(self, counter: DenialCounter, log_path: str | Path | None, on_refusal=None) -> None:
        self.counter = counter
        self.on_refusal = on_refusal
        self._log = open(log_path, "a", buffering=1) if log_path is not None else None
        self.copy_error: str | None = None  # why the copy in log_path stopped (a full disk), if it did
        self._synced = threading.Condition()
        self._seen_sync = 0
        self._sent_sync = 0
        sys.stdout.flush()
        self._original = os.dup(1)
        read_end, write_end = os.pipe()
        os.dup2(write_end, 1)
        os.close(write_end)
        stream = sys.stdout
        # Python's own output keeps the terminal (or log) it had: only native writes go to the pipe
        sys.stdout = open(os.dup(self._original), "w", buffering=1, encoding=getattr(stream, "encoding", None) or "utf-8",
                          errors="replace", closefd=True)
        self._passthrough = os.fdopen(os.dup(self._original), "wb", buffering=0)
        self._reader = threading.Thread(target=self._read, args=(read_end,), name="zenoh-log", daemon=True)
        self._reader.start()

    def _read(self, fd: int) -> None:
        with os.fdopen(fd, "rb") as pipe:
            for raw in pipe:
                line = raw.decode(errors="replace")
                if line.startswith(self._SYNC):
                    with self._synced:
                        self._seen_sync = int(line[len(self._SYNC):])
                        self._synced.notify_all()
                    continue
                if not is_zenoh_line(line):
                    with contextlib.suppress(OSError, ValueError):  # a closed console or a full disk
                        self._passthrough.write(raw)
                    continue
                if self._log is not None:
                    try:
                        self._log.write(_ANSI.sub("", line))
                    except (OSError, ValueError) as e:
                        # only the copy stops: the lines are still read, so refusals still count
                        self.copy_error = f"{getattr(self._log, 'name', 'the log')}: {getattr(e, 'strerror', None) or e}"
                        self._log = None
                refused = self.counter.feed(line)
                if refused and self.on_refusal is not None:
                    try:
                        self.on_refusal(refused)
                    except Exception:
                        pass

    def sync(self, timeout: float = 2.0) -> bool:
        """Wait until every line Zenoh logged before this call has been counted."""
        with self._synced:
            self._sent_sync += 1
            n = self._sent_sync
        os.write(1, f"{self._SYNC}{n}\n".encode())
        with self._synced:
            return self._synced.wait_for(lambda: self._seen_sync >= n, timeout)


_captured: ZenohLog | None = None


def capture_zenoh_log(log_path: str | Path | None = None, on_refusal=None,
                      counter: DenialCounter | None = None) -> ZenohLog:
    """Start Zenoh's log (LOG_FILTER, plus RUST_LOG's own directives) for this process, once:
    call it before the session opens. Later calls return the first capture."""
    global _captured
    if _captured is not None:
        return _captured
    import zenoh

    _captured = ZenohLog(counter or DenialCounter(), log_path, on_refusal)
    user = os.environ.get("RUST_LOG")
    os.environ["RUST_LOG"] = f"{user},{LOG_FILTER}" if user else LOG_FILTER
    try:
        zenoh.init_log_from_env_or(LOG_FILTER)
    finally:
        if user is None:
            os.environ.pop("RUST_LOG", None)
        else:
            os.environ["RUST_LOG"] = user
    return _captured
