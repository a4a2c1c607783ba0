"""The world's checkpoint on a full disk (issue 26), on a real 2 MiB tmpfs: the world goes on
without it (a restart can no longer resume), but not silently: one `disk_full` event on the
bus (its log may be on that same disk), and it will exit DISK_FULL_EXIT at the end."""

from __future__ import annotations

from pathlib import Path

import pytest

import swarm_bus
from tests.tmpfs import fill, small_tmpfs
from world_service import make_world
from world_service._service import WorldService

HERE = Path(__file__).parent


class _EventBus:
    swarm_id = "s1"

    def __init__(self):
        self.published = []

    def seen(self, kind):
        return {}

    def publish(self, key, msg):
        self.published.append((key, msg))


@pytest.fixture
def tmpfs():
    with small_tmpfs() as where:
        yield where


def test_a_checkpoint_that_does_not_fit_is_said_once_and_the_world_goes_on(tmpfs):
    sc = swarm_bus.load_scenario(HERE / "minimal.toml")
    bus = _EventBus()
    world = WorldService(bus, sc, make_world(sc), out=tmpfs / "run")
    world.world.reset(sc.seed)
    fill(tmpfs)
    for tick in range(3):
        world.save_checkpoint(tick)  # no exception: the run goes on
    assert world.checkpoints.errors == 3 and world.checkpoints.written == 0
    events = [m for _, m in bus.published if getattr(m, "name", "") == "disk_full"]
    assert len(events) == 1 and events[0].level == "error", bus.published
    assert str(tmpfs / "run") in events[0].text and "left of" in events[0].text
    assert world.disk_full  # main() exits DISK_FULL_EXIT for it
