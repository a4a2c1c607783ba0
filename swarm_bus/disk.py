"""A full disk under a run folder: how the run's processes tell it apart from other failures.

A process that stops because its run folder's filesystem is full (ENOSPC, or a quota:
EDQUOT) exits with DISK_FULL_EXIT, so that the launcher fails the run with the problem
`disk_full` instead of restarting the process into the same full disk (docs/usage.md,
"A full disk")."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path
from typing import Callable

DISK_FULL_EXIT = 28  # ENOSPC's errno: no other exit code of the run's processes uses it
DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})


def is_disk_full(exc: BaseException | None) -> bool:
    return isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS


def space_left(path: str | Path) -> tuple[int, int] | None:
    """(free bytes, total bytes) of the filesystem holding `path` (or its nearest existing parent)."""
    p = Path(path)
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        usage = shutil.disk_usage(p)
    except OSError:
        return None
    return usage.free, usage.total


def _size(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024  # type: ignore[assignment]
    return str(n)


def describe_space(path: str | Path) -> str:
    """'12.0 KiB left of 2.0 MiB' on the filesystem of `path`."""
    got = space_left(path)
    if got is None:
        return "space left unknown"
    free, total = got
    return f"{_size(free)} left of {_size(total)}"


def reserve(path: str | Path, size: int) -> None:
    """A file of `size` bytes whose blocks are really allocated (not a sparse hole), so that
    deleting it frees that much space for what must still be written."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        try:
            os.posix_fallocate(fd, 0, size)
            return
        except OSError as e:
            if is_disk_full(e):
                raise
        chunk = b"\0" * 65536  # a filesystem without fallocate: written zeros are allocated too
        left = size
        while left > 0:
            left -= os.write(fd, chunk[:min(left, len(chunk))])
    finally:
        os.close(fd)


def write_atomic(path: str | Path, text: str, before_replace: Callable[[], None] | None = None) -> None:
    """`path` replaced at once by `text` (a temporary file beside it, then os.replace): a crash
    never leaves half a file, and a write that fails (a full disk) leaves no temporary file and
    the old `path` as it was. `before_replace()` runs once the new text is written, before the
    old `path` goes (e.g. to keep it under another name); if it raises, `path` stays as it was."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w") as f:
            f.write(text)
        if before_replace is not None:
            before_replace()
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        raise
