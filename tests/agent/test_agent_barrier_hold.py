"""A lockstep barrier that holds for longer than a robot's safety timeout (the monitor waiting
on a process restart) must not make the robots stop: the world keeps sending Clock(paused)
while it holds, and robots count that as the world being alive. A stop would be a broadcast
the in-process run never makes, and the swarm would no longer replay it."""

import threading
import time

import pytest

import swarm_bus
from swarm_bus import Activity, BarrierAck, ClockMessage, Truth, keys
from tests.helpers import wait_until

pytestmark = pytest.mark.integration
HOLD_AT, HOLD_SECONDS = 5, 4.0  # the robots' safety timeout is 1 s (in lockstep: deadline 1 + 0.5 s)


def test_a_long_barrier_does_not_trip_the_robots_safety_timeout(spawn, tmp_path, port, swarm_id):
    sc = swarm_bus.parse_scenario({
        "name": "hold", "ticks": 12, "seed": 2, "mode": "lockstep",
        "world": {"targets": 3, "start_timeout": 30.0, "lockstep_deadline": 1.0},
        "alliance": {"sensor_timeout": 1.0},
        "monitor": {"barrier_timeout": 30.0},
        "robots": [{"name": "r", "count": 2}],
    })
    path = tmp_path / "hold.json"
    swarm_bus.dump_scenario(sc, path)
    endpoint = f"tcp/127.0.0.1:{port}"
    acts: list[Activity] = []
    truths: list[int] = []
    paused: list[int] = []
    barriers: list[int] = []
    lock = threading.Condition()
    with swarm_bus.open_bus(swarm_bus.SessionOptions(mode="router", listen=[endpoint]), swarm_id, "monitor") as mon:
        mon.subscribe(keys.all_activity(swarm_id), lambda m, k: acts.append(m), expect=Activity)
        mon.subscribe(keys.truth(swarm_id), lambda m, k: truths.append(m.tick), expect=Truth)

        def on_clock(m, k):
            if m.phase == "paused":
                paused.append(m.tick)
            elif m.phase == "barrier":
                with lock:
                    barriers.append(m.tick)
                    lock.notify_all()

        mon.subscribe(keys.clock(swarm_id), on_clock, expect=ClockMessage)
        mon.declare_alive("monitor")  # the world holds each tick for this "monitor"'s ack
        robots = [spawn("robot_agent", "--id", r, "--scenario", str(path), "--swarm-id", swarm_id,
                        "--zenoh-mode", "client", "--connect", endpoint) for r in ("r0", "r1")]
        world = spawn("world_service", "--scenario", str(path), "--swarm-id", swarm_id, "--zenoh-mode", "client",
                      "--connect", endpoint)
        answered = 0
        deadline = time.monotonic() + 60
        while answered < sc.ticks and time.monotonic() < deadline:
            with lock:
                lock.wait_for(lambda: len(barriers) > answered, timeout=1.0)
                if len(barriers) <= answered:
                    continue
                tick = barriers[answered]
            if tick == HOLD_AT:
                time.sleep(HOLD_SECONDS)
            mon.publish(keys.barrier_ack(swarm_id), BarrierAck(tick=tick))
            answered += 1
        assert world.wait(timeout=30) == 0, spawn.log(world)[-2000:]
        wait_until(lambda: len(truths) >= sc.ticks, timeout=5, what="every truth")
        for p in robots:
            p.terminate()
        for p in robots:
            assert p.wait(timeout=10) == 0, spawn.log(p)[-2000:]
    assert paused and set(paused) == {HOLD_AT}, paused  # the world said it was holding, at that tick only
    assert not [a for a in acts if a.sensor_timeout], "a robot stopped while the world held the barrier"
