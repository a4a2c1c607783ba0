"""A router in the test process and driver processes that never outlive a test."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import uuid
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent.parent  # the example's folder: `python -m husky_driver` from its source


@pytest.fixture
def hub():
    """A router session in the test: drivers and check-driver's sessions are its clients."""
    import swarm_bus

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    endpoint = f"tcp/127.0.0.1:{port}"
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="router", listen=[endpoint])):
        yield endpoint


@pytest.fixture
def swarm_id() -> str:
    return "h" + uuid.uuid4().hex[:10]


@pytest.fixture
def start(tmp_path):
    """start(argv, name) -> Popen: a child in its own process group, its stdout in `p.out_path` and
    stderr in `p.log_path`, killed (group and all) at teardown."""
    procs = []

    def spawn(argv: list[str], name: str) -> subprocess.Popen:
        out, log = open(tmp_path / f"{name}.out", "wb"), open(tmp_path / f"{name}.log", "wb")
        p = subprocess.Popen(argv, cwd=HERE, stdout=out, stderr=log, start_new_session=True,
                             env={**os.environ, "PYTHONUNBUFFERED": "1"})
        p.out_path, p.log_path = out.name, log.name
        procs.append(p)
        return p

    try:
        yield spawn
    finally:
        for p in procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            p.wait(10)
