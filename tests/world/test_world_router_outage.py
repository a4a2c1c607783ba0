"""The world through a router outage at a lockstep barrier (pure: a stub bus, real threads, a
ManualClock: the script moves time, so no wall-clock sleep decides what the world sees).

When the run's router goes, every liveliness token vanishes (the robots' and the monitor's a
moment before the router's own) and comes back with it. The world must hold the barrier
through that and forget the flap; with its router watch switched off (no router known, as in
a star whose hub is the launcher) the same events end the barrier without an answer and
drop every robot's body: that is what the watch is for."""

from __future__ import annotations

import threading
from pathlib import Path

import swarm_bus
from swarm_bus import BarrierAck, ManualClock
from swarm_bus.runtime import wait_until
from world_service import make_world
from world_service._service import WorldService

HERE = Path(__file__).resolve().parent
TICK = 5


class _CountingCondition(threading.Condition):
    """Counts the waits begun, so the script can wait for the barrier to have looked at each
    state before it makes the next (else two events could land between two of its looks)."""

    waits = 0

    def wait(self, timeout=None):
        self.waits += 1
        return super().wait(timeout)


class _StubBus:
    swarm_id = "s1"

    def __init__(self):
        self.published = []

    def publish(self, key, msg):
        self.published.append(msg)

    def seen(self, kind):
        return {}


def _service(clock: ManualClock) -> WorldService:
    sc = swarm_bus.load_scenario(HERE / "minimal.toml").with_overrides(**{"monitor.fault_timeout": 3.0})
    svc = WorldService(_StubBus(), sc, make_world(sc), wall=clock.now)
    svc.inbox.cond = svc.cond = _CountingCondition()
    svc.world.reset(sc.seed)
    return svc


def _tokens(svc: WorldService, robots, alive: bool) -> None:
    for r in robots:
        svc.inbox.on_alive(f"robot/{r}", alive)
    svc.inbox.on_alive("monitor", alive)


def _then_looked(svc: WorldService, held: threading.Thread, step) -> None:
    """Make one change of state, then wait until the holding barrier has seen it (waits again,
    or has ended)."""
    before = svc.inbox.cond.waits
    step()
    assert wait_until(lambda: svc.inbox.cond.waits > before or not held.is_alive(), 10.0)


def _run(router_known: bool):
    """Open the barrier of TICK on a thread; the tokens go (the robots' and the monitor's
    first), the router is back 0.3 s later, the tokens return, then the monitor answers."""
    clock = ManualClock(100.0)
    svc = _service(clock)
    robots = sorted(svc.world.possible_agents)
    _tokens(svc, robots, True)
    if router_known:
        svc.inbox.on_alive("router", True)
    svc.apply_pending()
    assert sorted(svc.world.agents) == robots
    held = threading.Thread(target=svc.barrier, args=(TICK,), daemon=True)
    held.start()
    try:
        assert wait_until(lambda: svc.inbox.cond.waits > 0, 10.0), "the barrier never opened"
        _then_looked(svc, held, lambda: _tokens(svc, robots, False))
        if router_known:
            clock.advance(0.1)  # inside OUTAGE_LEAD: the monitor's loss belongs to the outage
            _then_looked(svc, held, lambda: svc.inbox.on_alive("router", False))
            clock.advance(0.3)
            _then_looked(svc, held, lambda: svc.inbox.on_alive("router", True))
        else:
            # nothing holds the barrier now: it must end without an answer before anything returns
            held.join(10.0)
            assert not held.is_alive(), "the barrier held with the monitor gone and no router known"
        clock.advance(0.1)
        _then_looked(svc, held, lambda: _tokens(svc, robots, True))
        svc.inbox.on_ack(BarrierAck(tick=TICK, applied=[{"kind": "router", "target": "router"}]), "")
        held.join(10.0)
        assert not held.is_alive(), "the barrier never took the answer"
    finally:
        svc.stop.set()
        with svc.inbox.cond:
            svc.inbox.cond.notify_all()
    svc.apply_pending()
    events = [m.name for m in svc.bus.published if isinstance(m, swarm_bus.Event)]
    return svc, robots, events


def test_the_barrier_holds_through_the_outage_and_the_flap_is_forgotten():
    svc, robots, events = _run(router_known=True)
    assert svc.inbox.barrier_consumed == TICK  # it took the answer that came after the router was back
    assert sorted(svc.world.agents) == robots
    assert "robot_left" not in events and "router_outage" in events, events
    assert svc.barrier_timeouts == 0


def test_ablation_without_the_router_watch_the_outage_ends_the_barrier_and_drops_every_robot():
    svc, robots, events = _run(router_known=False)
    assert svc.inbox.barrier_consumed != TICK  # the monitor's loss ended the barrier with no answer
    # every body was dropped (its last command forgotten) and taken back: a run deploy/sim.py never makes
    assert events.count("robot_left") == len(robots) and events.count("robot_joined") == len(robots), events
    assert "router_outage" not in events
