"""Shared fixtures: unique swarm ids, free ports, and process spawning that never leaves a
process behind (every spawned child is killed at teardown, pass or fail). What tests import
lives in tests/helpers.py."""

from __future__ import annotations

import os
import uuid

import pytest

from tests.helpers import Spawner, free_port, restore_environ


@pytest.fixture
def port() -> int:
    return free_port()


@pytest.fixture
def swarm_id() -> str:
    return "t" + uuid.uuid4().hex[:10]


@pytest.fixture
def spawn(tmp_path):
    s = Spawner(tmp_path)
    try:
        yield s
    finally:
        s.cleanup()


@pytest.fixture(autouse=True)
def environment_left_as_found():
    """A variable a test leaves in os.environ reaches every process the later tests of its worker
    start: a hub inheriting a robot's one-worker ZENOH_RUNTIME stalls 10 s on a lingering close
    (docs/protocol.md, "Sessions"). Put back at once, so one leak fails one test, not later ones."""
    saved = dict(os.environ)
    yield
    changed = restore_environ(saved)
    if changed:
        pytest.fail(f"the test left os.environ changed: {', '.join(changed)} (use monkeypatch, or restore it)")


def pytest_collection_modifyitems(config, items):
    # Tests marked slow start first: with -n 2, a long test begun last keeps one worker busy while the other idles.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
