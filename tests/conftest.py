"""Shared fixtures: unique swarm ids, free ports, and process spawning that never leaves a
process behind (every spawned child is killed at teardown, pass or fail). What tests import
lives in tests/helpers.py."""

from __future__ import annotations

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


def pytest_collection_modifyitems(config, items):
    # Tests marked slow start first: with -n 2, a long test begun last keeps one worker busy while the other idles.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
