"""Shared fixtures: unique swarm ids, free ports, and process spawning that never leaves a
process behind (every spawned child is killed at teardown, pass or fail). What tests import
lives in tests/helpers.py."""

from __future__ import annotations

import os
import uuid

import pytest

from tests.helpers import Spawner, free_port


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
    """A test that changes os.environ and leaves it so changes every process the later tests of
    its worker start: a robot's in-process main once left its ZENOH_RUNTIME (one receive worker)
    behind, and every later `swarm up` of that worker ran its hub on it."""
    before = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    yield
    after = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    changed = sorted(k for k in before.keys() | after.keys() if before.get(k) != after.get(k))
    if changed:
        for k in changed:  # put it back, so that one leak fails one test, not every later one
            if k in before:
                os.environ[k] = before[k]
            else:
                os.environ.pop(k, None)
        pytest.fail(f"the test left os.environ changed: {', '.join(changed)} (use monkeypatch, or restore it)")


def pytest_collection_modifyitems(config, items):
    # Tests marked slow start first: with -n 2, a long test begun last keeps one worker busy while the other idles.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
