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
    w.inbox.monitor_alive = True
    return w


@pytest.mark.parametrize("promised, held", [(12, 12), (5 + BARRIER_STRIDE, 5 + BARRIER_STRIDE),
                                            (5 + BARRIER_STRIDE + 1, 5 + BARRIER_STRIDE), (2**62, 5 + BARRIER_STRIDE)])
def test_next_barrier_is_capped_at_the_stride(world, promised, held):
    world.inbox.acks[5] = BarrierAck(tick=5, applied=[], next_barrier=promised)
    world.barrier(5)
    assert world.inbox.next_barrier == held


def test_next_barrier_of_the_next_tick_or_none_changes_nothing(world):
    world.inbox.next_barrier = 0
    for promised in (0, 6):
        world.inbox.acks[5] = BarrierAck(tick=5, applied=[], next_barrier=promised)
        world.barrier(5)
        assert world.inbox.next_barrier == 0


def test_a_second_answer_to_a_passed_barrier_only_lowers_the_promise(world):
    """A run-time request for a tick inside the stride: the monitor answers the barrier again
    with a lower next_barrier; the world holds that barrier, never applies the faults twice,
    and no second answer can raise the promise."""
    world.inbox.acks[5] = BarrierAck(tick=5, applied=[], next_barrier=15)
    world.barrier(5)
    assert (world.inbox.next_barrier, world.inbox.barrier_revision) == (15, float("inf"))
    world.inbox.on_ack(BarrierAck(tick=5, applied=[{"kind": "kill", "target": "r1"}], next_barrier=8), "k")
    assert world.inbox.barrier_revision == 8 and 5 not in world.inbox.acks  # not an answer waiting to be applied
    world.inbox.on_ack(BarrierAck(tick=5, applied=[], next_barrier=14), "k")
    world.inbox.on_ack(BarrierAck(tick=5, applied=[], next_barrier=0), "k")  # "the next tick"
    assert world.inbox.barrier_revision == 6
    # the next barrier's answer starts a new stride: the revision of the old one is gone
    world.inbox.acks[8] = BarrierAck(tick=8, applied=[], next_barrier=18)
    world.barrier(8)
    assert (world.inbox.next_barrier, world.inbox.barrier_revision) == (18, float("inf"))


def test_a_tick_cut_short_by_a_stop_is_no_deadline_miss(world):
    """swarm down stops the world while it collects a tick's commands: the robots it still
    expected did not miss a deadline (the verdict would call the run diverged for it)."""
    rid = world.world.possible_agents[0]
    world.inbox.live = {rid}
    world.scenario.world["lockstep_deadline"] = 0.05
    world.collect_lockstep(3)
    assert world.command_round.deadline_misses[rid] == 1 and world.command_round.miss_ticks == [3]  # the ablation: a real miss
    world.stop.set()
    world.collect_lockstep(4)
    assert world.command_round.deadline_misses[rid] == 1 and world.command_round.miss_ticks == [3]
