"""The run's trace: an append-only file of framed records that survives a crash.

Frame (little-endian):  MAGIC (4 bytes, b"SWR1") | length (u32) | crc32 of payload (u32) | payload
The payload is one msgpack map, at least {"rec": kind, "wall": unix seconds}.

Why framed: a process killed (or a machine losing power) in the middle of a write
leaves a partial last frame. The reader checks length and crc and stops at the
first frame that does not check out at the end of the file (a torn tail), so it
never hands back a half-written record as data. A bad frame in the middle (a disk
fault, or a second writer) is skipped by scanning for the next MAGIC, and reported
with its offset (``ScanResult.corrupt``): `swarm trace` and `swarm report` say so.

One writer at a time: the file is opened O_APPEND and locked (flock, exclusive); a
second writer gets TraceLocked at once. The lock goes with the process, so a monitor
restarted after a kill -9 takes it over.

Every record is handed to the OS with one write() as soon as it is appended, so a
SIGKILL loses nothing that was appended; fsync (for power loss) runs at least every
``fsync_interval`` seconds and on close.

A write that fails (a full disk: ENOSPC) is cut off again, so the file still ends with
its last whole record, and the writer appends nothing after it (``failed`` says why):
a record after a hole would read as corruption in the middle.

A writer opening an existing file cuts a torn tail off first (those bytes never
were a record), then appends: a restarted monitor continues the same file.
"""

from __future__ import annotations

import fcntl
import os
import struct
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import msgpack

MAGIC = b"SWR1"
_HEADER = struct.Struct("<4sII")
HEADER_SIZE = _HEADER.size
MAX_RECORD = 64 * 1024 * 1024  # a length beyond this is not a record of ours


def frame(record: dict) -> bytes:
    payload = msgpack.packb(record, use_bin_type=True)
    return _HEADER.pack(MAGIC, len(payload), zlib.crc32(payload)) + payload


@dataclass
class ScanResult:
    """What a scan of a trace file found."""

    records: list[dict] = field(default_factory=list)
    valid_end: int = 0  # byte offset just past the last good record
    size: int = 0
    torn_tail_bytes: int = 0  # bytes after the last good record that do not form a record
    corrupt_skipped: int = 0  # bad frames skipped in the middle of the file
    corrupt: list[dict] = field(default_factory=list)  # each {"offset": byte offset, "bytes": how many} skipped

    @property
    def clean(self) -> bool:
        return self.torn_tail_bytes == 0 and self.corrupt_skipped == 0


def _parse_at(data: bytes, pos: int) -> tuple[dict, int] | None:
    """The record starting at pos and the offset after it, or None when the bytes there are not one."""
    if len(data) - pos < HEADER_SIZE:
        return None
    magic, length, crc = _HEADER.unpack_from(data, pos)
    if magic != MAGIC or length > MAX_RECORD:
        return None
    end = pos + HEADER_SIZE + length
    if end > len(data):
        return None
    payload = data[pos + HEADER_SIZE:end]
    if zlib.crc32(payload) != crc:
        return None
    try:
        rec = msgpack.unpackb(payload, raw=False, strict_map_key=False)
    except Exception:
        return None
    if not isinstance(rec, dict):
        return None
    return rec, end


def scan_bytes(data: bytes) -> ScanResult:
    res = ScanResult(size=len(data))
    pos = 0
    while pos < len(data):
        got = _parse_at(data, pos)
        if got is not None:
            rec, pos = got
            res.records.append(rec)
            res.valid_end = pos
            continue
        # not a record here: resynchronise on the next MAGIC that starts a good record
        nxt = data.find(MAGIC, pos + 1)
        while nxt != -1 and _parse_at(data, nxt) is None:
            nxt = data.find(MAGIC, nxt + 1)
        if nxt == -1:
            res.torn_tail_bytes = len(data) - pos
            break
        res.corrupt_skipped += 1
        res.corrupt.append({"offset": pos, "bytes": nxt - pos})
        pos = nxt
    return res


def scan(path: str | Path) -> ScanResult:
    p = Path(path)
    if not p.exists():
        return ScanResult()
    return scan_bytes(p.read_bytes())


def read_records(path: str | Path) -> list[dict]:
    return scan(path).records


def iter_records(path: str | Path) -> Iterator[dict]:
    yield from scan(path).records


class TraceLocked(RuntimeError):
    """Another process (or another writer here) has the trace open for writing."""


class RecordWriter:
    """Appends records; thread-safe. Use as a context manager or call close()."""

    def __init__(self, path: str | Path, fsync_interval: float = 1.0, clock=time.monotonic):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fsync_interval = float(fsync_interval)
        self._clock = clock
        self._lock = threading.Lock()
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise TraceLocked(f"{self.path} is being written by another process (a second monitor on the same "
                              f"run folder?); refusing to write to it") from None
        self._fd = fd
        self.previous = scan(self.path)  # what an earlier writer (a killed monitor) left, read under the lock
        if self.previous.valid_end < self.previous.size and self.previous.torn_tail_bytes:
            os.ftruncate(self._fd, self.previous.size - self.previous.torn_tail_bytes)
        self._end = os.fstat(self._fd).st_size  # where the next record starts
        self.failed: OSError | None = None
        self._last_sync = self._clock()
        self._dirty = False
        self.records_written = 0
        self.bytes_written = 0
        self.fsyncs = 0

    def append(self, record: dict) -> None:
        data = frame(record)
        with self._lock:
            if self._fd < 0:
                raise ValueError(f"record file {self.path} is closed")
            if self.failed is not None:
                raise OSError(self.failed.errno, f"appends stopped after: {self.failed.strerror}", str(self.path))
            view = memoryview(data)
            try:
                while view:
                    n = os.write(self._fd, view)
                    view = view[n:]
            except OSError as e:
                self._fail_locked(e)
                raise
            self._end += len(data)
            self.records_written += 1
            self.bytes_written += len(data)
            self._dirty = True
            if self._clock() - self._last_sync >= self.fsync_interval:
                self._sync_locked()

    def maybe_sync(self) -> None:
        """Call periodically: fsyncs when the interval has passed with unsynced data."""
        with self._lock:
            if self._fd >= 0 and self._dirty and self._clock() - self._last_sync >= self.fsync_interval:
                self._sync_locked()

    def sync(self) -> None:
        with self._lock:
            if self._fd >= 0:
                self._sync_locked()

    def _fail_locked(self, e: OSError) -> None:
        self.failed = e
        try:
            os.ftruncate(self._fd, self._end)  # the part of the record that was written
        except OSError:
            pass  # the reader still stops at the torn tail

    def _sync_locked(self) -> None:
        try:
            os.fsync(self._fd)
        except OSError as e:
            self.failed = self.failed or e  # what the kernel could not write back is not ours to cut
            raise
        self.fsyncs += 1
        self._dirty = False
        self._last_sync = self._clock()

    @property
    def closed(self) -> bool:
        return self._fd < 0

    def close(self) -> None:
        with self._lock:
            if self._fd < 0:
                return
            try:
                self._sync_locked()
            finally:
                os.close(self._fd)
                self._fd = -1

    def __enter__(self) -> "RecordWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
