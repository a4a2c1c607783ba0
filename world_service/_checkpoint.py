"""The world's checkpoint file: what a restarted world process resumes from.

One file, ``<run folder>/world.ckpt``, replaced whole at every checkpoint
(write a temporary file, fsync it, ``os.replace`` it over the old one, fsync
the folder), so a reader finds either the previous checkpoint or the new
one, never a mixture. The layout is ``MAGIC``, the SHA-256 of the body, then
the body (a pickle of a plain dict); a file that fails the digest is treated
as absent, not half-read.

The pickle is trusted: the file is written by this world process into its
own run folder, exactly like the trace the monitor writes there.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path

MAGIC = b"swarm-world-checkpoint/1\n"
FILE_NAME = "world.ckpt"


class CheckpointError(Exception):
    """A checkpoint file that exists but cannot be used (says why)."""


def write_checkpoint(path: str | Path, payload: dict) -> int:
    """Atomically replace `path` with `payload`; returns the bytes written."""
    path = Path(path)
    body = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    data = MAGIC + hashlib.sha256(body).digest() + body
    tmp = path.with_name(path.name + ".tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    # the rename itself is durable only once the folder is synced
    dfd = os.open(path.parent, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)
    return len(data)


def read_checkpoint(path: str | Path) -> dict | None:
    """The payload, or None when there is no file; CheckpointError when it is damaged."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return None
    head = len(MAGIC)
    if not data.startswith(MAGIC):
        raise CheckpointError(f"{path}: not a world checkpoint (bad magic)")
    digest, body = data[head:head + 32], data[head + 32:]
    if len(digest) < 32 or hashlib.sha256(body).digest() != digest:
        raise CheckpointError(f"{path}: checksum mismatch (damaged or cut file)")
    try:
        payload = pickle.loads(body)
    except Exception as e:  # a matching digest makes this unlikely; still never crash the start
        raise CheckpointError(f"{path}: cannot be decoded: {e}") from None
    if not isinstance(payload, dict):
        raise CheckpointError(f"{path}: payload is a {type(payload).__name__}, not a map")
    return payload
