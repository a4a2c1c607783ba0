"""The world holds the monitor to the protocol's barrier stride (docs/protocol.md, BarrierAck):
an ack whose next_barrier lies further ahead (malformed, or an outsider's) lets the world skip
at most BARRIER_STRIDE ticks of barriers, so faults and requests are never held off longer."""

import pytest

import swarm_bus
from swarm_bus import BarrierAck
from swarm_bus._messages import BARRIER_STRIDE
from tests.chaos.fuzz_tools import SID, InertSession, scenario
from world_service import make_world
from world_service._service import WorldService


@pytest.fixture
def world(tmp_path):
    sc = scenario(tmp_path)
    w = WorldService(swarm_bus.Bus(InertSession(), SID, "world", lockstep=True), sc, make_world(sc))
    w.world.reset(sc.seed)
    w.monitor_alive = True
    return w


@pytest.mark.parametrize("promised, held", [(12, 12), (5 + BARRIER_STRIDE, 5 + BARRIER_STRIDE),
                                            (5 + BARRIER_STRIDE + 1, 5 + BARRIER_STRIDE), (2**62, 5 + BARRIER_STRIDE)])
def test_next_barrier_is_capped_at_the_stride(world, promised, held):
    world.acks[5] = BarrierAck(tick=5, applied=[], next_barrier=promised)
    world.barrier(5)
    assert world.next_barrier == held


def test_next_barrier_of_the_next_tick_or_none_changes_nothing(world):
    world.next_barrier = 0
    for promised in (0, 6):
        world.acks[5] = BarrierAck(tick=5, applied=[], next_barrier=promised)
        world.barrier(5)
        assert world.next_barrier == 0
