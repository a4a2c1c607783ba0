"""A small real tmpfs for the full-disk tests: mounted fresh in a unique folder, always
unmounted again; skipped with the reason where mounting is refused (unprivileged CI)."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest


@contextlib.contextmanager
def small_tmpfs(size: str = "2m"):
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root and mount(8) (unprivileged here)")
    where = Path(tempfile.mkdtemp(prefix="swarm-diskfull-"))
    got = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True,
                         text=True)
    if got.returncode != 0:
        where.rmdir()
        pytest.skip(f"mount -t tmpfs refused here: {got.stderr.strip() or got.returncode}")
    try:
        yield where
    finally:
        if subprocess.run(["umount", str(where)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(where)], capture_output=True)  # still busy: detach it now
        where.rmdir()


def fill(folder: Path) -> Path:
    """A filler file written until the filesystem says ENOSPC, to the last byte; returns it."""
    filler = folder / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        for size in (65536, 4096, 512, 1):
            chunk = b"\0" * size
            while True:
                try:
                    os.write(fd, chunk)
                except OSError as e:
                    assert e.errno == errno.ENOSPC, e
                    break
    finally:
        os.close(fd)
    return filler
