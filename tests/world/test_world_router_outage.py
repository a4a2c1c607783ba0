"""The world through a router outage at a lockstep barrier (pure: a stub bus, real threads).

When the run's router goes, every liveliness token vanishes (the robots' and the monitor's a
moment before the router's own) and comes back with it. The world must hold the barrier
through that and forget the flap; with its router watch switched off (no router known, as in
a star whose hub is the launcher) the same events end the barrier without an answer and
drop every robot's body: that is what the watch is for."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import swarm_bus
from swarm_bus import BarrierAck
from world_service import make_world
from world_service._service import WorldService

HERE = Path(__file__).resolve().parent


class _StubBus:
    swarm_id = "s1"

    def __init__(self):
        self.published = []

    def publish(self, key, msg):
        self.published.append(msg)

    def seen(self, kind):
        return {}


def _service():
    sc = swarm_bus.load_scenario(HERE / "minimal.toml").with_overrides(**{"monitor.fault_timeout": 3.0})
    svc = WorldService(_StubBus(), sc, make_world(sc))
    svc.world.reset(sc.seed)
    return svc


def _outage(svc, robots, router_known: bool, answer_tick: int | None):
    """Tokens go (the robots' and the monitor's first), the router is back 0.3 s later, the
    tokens return, then the monitor answers the barrier."""
    time.sleep(0.1)
    for r in robots:
        svc.inbox.on_alive(f"robot/{r}", False)
    svc.inbox.on_alive("monitor", False)
    if router_known:
        svc.inbox.on_alive("router", False)
        time.sleep(0.3)
        svc.inbox.on_alive("router", True)
    time.sleep(0.1)
    for r in robots:
        svc.inbox.on_alive(f"robot/{r}", True)
    svc.inbox.on_alive("monitor", True)
    if answer_tick is not None:
        svc.inbox.on_ack(BarrierAck(tick=answer_tick, applied=[{"kind": "router", "target": "router"}]), "")


def _run(router_known: bool):
    svc = _service()
    robots = sorted(svc.world.possible_agents)
    for r in robots:
        svc.inbox.on_alive(f"robot/{r}", True)
    svc.inbox.on_alive("monitor", True)
    if router_known:
        svc.inbox.on_alive("router", True)
    svc.apply_pending()
    assert sorted(svc.world.agents) == robots
    t = threading.Thread(target=_outage, args=(svc, robots, router_known, 5))
    t.start()
    t0 = time.monotonic()
    svc.barrier(5)
    held = time.monotonic() - t0
    t.join()
    svc.apply_pending()
    events = [m.name for m in svc.bus.published if isinstance(m, swarm_bus.Event)]
    return svc, robots, held, events


def test_the_barrier_holds_through_the_outage_and_the_flap_is_forgotten():
    svc, robots, held, events = _run(router_known=True)
    assert held >= 0.45, held  # it waited for the answer that came after the router was back
    assert sorted(svc.world.agents) == robots
    assert "robot_left" not in events and "router_outage" in events, events
    assert svc.barrier_timeouts == 0


def test_ablation_without_the_router_watch_the_outage_ends_the_barrier_and_drops_every_robot():
    svc, robots, held, events = _run(router_known=False)
    assert held < 0.45, held  # the monitor's loss ended the barrier with no answer: the world ticks on
    # every body was dropped (its last command forgotten) and taken back: a run deploy/sim.py never makes
    assert events.count("robot_left") == len(robots) and events.count("robot_joined") == len(robots), events
    assert "router_outage" not in events
