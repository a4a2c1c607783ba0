"""The world's checkpoint: what a restarted world process resumes from.

Two slot files in the run folder, ``world.ckpt.0`` and ``world.ckpt.1``,
written in turn, each in place (one ``pwrite`` of the whole record on a file
kept open). A write killed half-way can only tear the slot being written; the
other slot still holds the previous checkpoint, and the reader takes the
valid slot with the higher sequence number. So the pair is replaced
atomically, as a temporary file + ``os.replace`` would be, at a hundredth of
the cost (measured: a create + write + rename took ~200 us on this disk, the
pwrite 2 us; a checkpoint is taken at every lockstep tick).

A record is ``MAGIC``, the sequence number and the body length (8 bytes each,
big-endian), the SHA-256 of those 16 bytes and the body, then the body (msgpack of a plain map;
the world's state inside it is world_service._state's versioned msgpack). A slot that
fails any of these is treated as absent, never half-read.

Durability: a slot survives the world's death (kill -9: the kernel has the
data) at once; against a machine crash only once fsynced, which the caller
asks for at most once a second (``sync=True``).

No pickle: a file is input, and unpickling runs whatever code the file names. An older
checkpoint (format 2 was a pickle) or a foreign file is refused with a message saying so,
and the world starts afresh.
"""

from __future__ import annotations

import hashlib
import os
import struct
from pathlib import Path

import msgpack

FORMAT = 4
MAGIC_PREFIX = b"swarm-world-checkpoint/"
MAGIC = MAGIC_PREFIX + b"%d\n" % FORMAT
FILE_NAME = "world.ckpt"  # the slots are FILE_NAME + ".0" and ".1"
_HEAD = struct.Struct(">QQ")
_HEADER_BYTES = len(MAGIC) + _HEAD.size + 32


class CheckpointError(Exception):
    """A checkpoint that exists but cannot be used (says why)."""


def slot_paths(folder: str | Path) -> tuple[Path, Path]:
    folder = Path(folder)
    return folder / f"{FILE_NAME}.0", folder / f"{FILE_NAME}.1"


def encode_record(seq: int, payload: dict) -> bytes:
    body = msgpack.packb(payload, use_bin_type=True)
    head = _HEAD.pack(seq, len(body))
    return MAGIC + head + hashlib.sha256(head + body).digest() + body


def decode_record(data: bytes, where: str = "slot") -> tuple[int, dict]:
    """(seq, payload) of one slot's bytes; CheckpointError when damaged or cut."""
    if not data.startswith(MAGIC):
        if data.startswith(MAGIC_PREFIX):
            version = data[len(MAGIC_PREFIX):data.find(b"\n", len(MAGIC_PREFIX))][:8].decode(errors="replace")
            raise CheckpointError(f"{where}: a world checkpoint of format {version}"
                                  f"{' (a pickle, from an older version)' if version == '2' else ''}; this world "
                                  f"reads format {FORMAT} only: not resumed")
        raise CheckpointError(f"{where}: not a world checkpoint (bad magic)")
    if len(data) < _HEADER_BYTES:
        raise CheckpointError(f"{where}: cut inside the header")
    seq, length = _HEAD.unpack_from(data, len(MAGIC))
    digest = data[len(MAGIC) + _HEAD.size:_HEADER_BYTES]
    body = data[_HEADER_BYTES:_HEADER_BYTES + length]
    if len(body) != length:
        raise CheckpointError(f"{where}: cut ({len(body)} of {length} body bytes)")
    if hashlib.sha256(data[len(MAGIC):len(MAGIC) + _HEAD.size] + body).digest() != digest:
        raise CheckpointError(f"{where}: checksum mismatch (damaged)")
    try:
        payload = msgpack.unpackb(body, raw=False, strict_map_key=False)
    except Exception as e:  # a matching digest makes this unlikely; still never crash the start
        raise CheckpointError(f"{where}: cannot be decoded: {e}") from None
    if not isinstance(payload, dict):
        raise CheckpointError(f"{where}: payload is a {type(payload).__name__}, not a map")
    return seq, payload


def read_checkpoint(folder: str | Path) -> dict | None:
    """The newest valid checkpoint in `folder`; None when there is none at all;
    CheckpointError when slots exist but none is usable."""
    found: list[tuple[int, dict]] = []
    errors: list[str] = []
    for path in slot_paths(folder):
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            continue
        if not data:
            continue  # created, never written
        try:
            found.append(decode_record(data, str(path)))
        except CheckpointError as e:
            errors.append(str(e))
    if found:
        return max(found, key=lambda sp: sp[0])[1]
    if errors:
        raise CheckpointError("; ".join(errors))
    return None


class CheckpointWriter:
    """Writes checkpoints into `folder`, alternating between the two slots."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        paths = slot_paths(self.folder)
        newest, self.seq = 1, 0  # so that the first write goes to slot 0 of a new folder
        for i, path in enumerate(paths):
            try:
                seq, _ = decode_record(path.read_bytes())
            except (FileNotFoundError, CheckpointError):
                continue
            if seq >= self.seq:
                newest, self.seq = i, seq
        self.slot = 1 - newest  # never overwrite the newest valid checkpoint first
        self._fds = [os.open(p, os.O_RDWR | os.O_CREAT, 0o644) for p in paths]
        self._sizes = [os.fstat(fd).st_size for fd in self._fds]
        self._dir_synced = False

    def write(self, payload: dict, sync: bool = False) -> int:
        """Write one checkpoint; returns its size in bytes."""
        self.seq += 1
        data = encode_record(self.seq, payload)
        fd = self._fds[self.slot]
        view = memoryview(data)
        offset = 0
        while offset < len(data):
            offset += os.pwrite(fd, view[offset:], offset)
        if self._sizes[self.slot] > len(data):  # the header's length already ignores the tail; keep it tidy
            os.ftruncate(fd, len(data))
        self._sizes[self.slot] = len(data)
        if sync:
            os.fsync(fd)
            if not self._dir_synced:  # the slots' names, once
                dfd = os.open(self.folder, os.O_RDONLY)
                try:
                    os.fsync(dfd)
                finally:
                    os.close(dfd)
                self._dir_synced = True
        self.slot = 1 - self.slot
        return len(data)

    def close(self) -> None:
        for fd in self._fds:
            os.close(fd)
        self._fds = []
