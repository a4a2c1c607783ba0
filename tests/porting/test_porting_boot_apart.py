"""Robots that boot apart hear each other: two agents, each with its own driver, whose
tick counters differ by 100,000 (r1's driver booted almost three hours of ticks before
r0's). Judged against their own ticks, r0 refused every broadcast of r1 as "tick ahead of
the window" and presumed it dead; judged by r1's own stream, both list each other."""

from __future__ import annotations

import threading
import time

import pytest

import swarm_bus
from swarm_bus import Activity, keys

pytestmark = pytest.mark.integration

SCENARIO = """
name = "boot-apart"
mode = "realtime"
ticks = 100000
seed = 3
tick_seconds = 0.1
[world]
targets = 2
realtime_hz = 10.0
[[robots]]
name = "r"
count = 2
controller = "random"
"""


@pytest.fixture
def hub(port):
    endpoint = f"tcp/127.0.0.1:{port}"
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="router", listen=[endpoint])):
        yield endpoint


def test_agents_whose_drivers_booted_apart_hear_each_other(spawn, hub, swarm_id, tmp_path):
    scenario = tmp_path / "boot-apart.toml"
    scenario.write_text(SCENARIO)
    order = swarm_bus.load_scenario(scenario).robot_ids
    flags = ["--swarm-id", swarm_id, "--zenoh-mode", "client", "--connect", hub]
    heard: dict[str, list[tuple[float, list[str], int]]] = {"r0": [], "r1": []}
    lock = threading.Lock()
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="client", connect=[hub])) as session:
        bus = swarm_bus.Bus(session, swarm_id, "monitor")

        def on_activity(msg: Activity, key: str) -> None:
            with lock:
                # protocol 2: robots_present travels as a bitmap over the scenario's robot list
                present = swarm_bus.present_from_mask(msg.present_mask, order) if msg.present_mask else msg.robots_present
                heard[msg.robot].append((time.monotonic(), list(present), msg.tick))

        try:
            bus.subscribe(keys.all_activity(swarm_id), on_activity, expect=Activity)
            for rid, first in (("r0", 0), ("r1", 100_000)):
                spawn("tests.porting.broken_driver", "--robot", rid, *flags, "--first-tick", str(first),
                      "--command-timeout", "2", name=f"driver-{rid}")
                spawn("robot_agent", "--id", rid, "--scenario", str(scenario), *flags, name=f"agent-{rid}")
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                with lock:
                    ticking = all(len(v) >= 8 for v in heard.values())
                if ticking:
                    break
                time.sleep(0.1)
            time.sleep(4.0)  # longer than tau (3 s): a teammate refused all along is presumed dead by now
        finally:
            bus.close()
    with lock:
        r0, r1 = heard["r0"], heard["r1"]
    assert len(r0) >= 8 and len(r1) >= 8, (len(r0), len(r1), spawn.log(spawn.procs[1])[-2000:])
    assert r1[-1][2] - r0[-1][2] > 90_000  # the premise: their ticks are that far apart
    recent = time.monotonic() - 3.0
    for rid, other, seen in (("r0", "r1", r0), ("r1", "r0", r1)):
        late = [present for t, present, _ in seen if t >= recent]
        assert len(late) >= 2 and all(other in present for present in late), (rid, [p for _, p, _ in seen])
