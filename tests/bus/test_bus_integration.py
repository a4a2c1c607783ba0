"""Real processes over real Zenoh on loopback: messages cross, run-time impairments take
effect in the receiving process, partitions isolate exactly the named groups, and
SIGTERM closes a process cleanly."""

from __future__ import annotations

import signal
import threading
import time

import psutil
import pytest

import swarm_bus
from swarm_bus import Event, ImpairmentControl, keys, partition_rules
from tests.helpers import Spawner, free_port, wait_until

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("bus-integration")]  # its peers started once
PEER = "tests.bus.bus_peer"


class Swarm:
    """The test process is the hub peer and plays the monitor (exempt from impairments)."""

    def __init__(self, spawner: Spawner, ids: list[str], extra: dict[str, list[str]] | None = None):
        self.swarm_id = "tb" + str(free_port())
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self._session_cm = swarm_bus.open_session(swarm_bus.SessionOptions(mode="peer", listen=[self.endpoint]))
        session = self._session_cm.__enter__()
        self.bus = swarm_bus.Bus(session, self.swarm_id, "monitor", listen_impairment_control=False)
        self.status: dict[str, dict] = {}
        self._lock = threading.Lock()
        self.bus.subscribe(keys.all_events(self.swarm_id), self._on_event, expect=Event)
        self.alive = self.bus.alive_set(role="robot")
        self.procs = {}
        for rid in ids:
            self.procs[rid] = spawner(PEER, "--id", rid, "--swarm-id", self.swarm_id, "--connect", self.endpoint,
                                      *(extra or {}).get(rid, []), name=f"peer-{rid}")
        wait_until(lambda: self.alive.robots() >= set(ids), 30, what=f"liveliness of {ids}")

    def _on_event(self, msg: Event, key: str) -> None:
        if msg.name == "status":
            with self._lock:
                self.status[msg.source] = msg.fields

    def heard(self, rid: str) -> dict[str, int]:
        with self._lock:
            return dict(self.status.get(f"robot/{rid}", {}).get("heard", {}))

    def rules_at(self, rid: str) -> list[str]:
        with self._lock:
            return self.status.get(f"robot/{rid}", {}).get("rules", [])

    def control(self, op: str, rules: list[dict] | None = None, expect: list[str] | None = None) -> None:
        self.bus.publish(keys.impairment(self.swarm_id), ImpairmentControl(op=op, rules=rules or []))
        want = sorted({r["id"] for r in rules or []}) if expect is None else expect
        time.sleep(0.15)  # statuses from before the control may still be in flight
        for rid in self.procs:
            wait_until(lambda: self.rules_at(rid) == want, 10, what=f"rules {want} at {rid}")

    def growth(self, seconds: float = 0.6) -> dict[str, dict[str, int]]:
        """How many activity messages each robot heard from each other one in `seconds`."""
        before = {rid: self.heard(rid) for rid in self.procs}
        time.sleep(seconds)
        after = {rid: self.heard(rid) for rid in self.procs}
        return {rid: {src: n - before[rid].get(src, 0) for src, n in after[rid].items()} for rid in self.procs}

    def close(self) -> None:
        self.bus.close()
        self._session_cm.__exit__(None, None, None)


@pytest.fixture(scope="module")
def swarm(tmp_path_factory):
    spawner = Spawner(tmp_path_factory.mktemp("bus-peers"))
    s = None
    try:
        s = Swarm(spawner, ["r0", "r1", "r2", "r3"])
        yield s
    finally:
        if s is not None:
            s.close()
        spawner.cleanup()


def _heard_from(growth: dict[str, dict[str, int]], rid: str) -> set[str]:
    return {src.removeprefix("robot/") for src, n in growth[rid].items() if n > 0}


def test_messages_cross_between_processes(swarm):
    swarm.control("clear")
    g = swarm.growth()
    for rid in swarm.procs:
        assert _heard_from(g, rid) == set(swarm.procs) - {rid}, (rid, g[rid])


def test_impairment_set_at_run_time_takes_effect_in_the_receiver(swarm):
    swarm.control("set", [{"id": "deaf", "dst": "robot/r1", "loss": 1.0}])
    g = swarm.growth()
    assert _heard_from(g, "r1") == set()  # r1 hears nothing ...
    assert "r1" in _heard_from(g, "r0") and "r1" in _heard_from(g, "r2")  # ... but is heard
    dropped = swarm.status["robot/r1"]["dropped"]
    assert dropped > 0
    swarm.control("clear")
    g = swarm.growth()
    assert _heard_from(g, "r1") == {"r0", "r2", "r3"}


def test_partition_isolates_exactly_the_named_groups(swarm):
    swarm.control("set", partition_rules("split", [["r0", "r1"], ["r2", "r3"]]))
    g = swarm.growth()
    assert _heard_from(g, "r0") == {"r1"} and _heard_from(g, "r1") == {"r0"}
    assert _heard_from(g, "r2") == {"r3"} and _heard_from(g, "r3") == {"r2"}
    # One way: r0 is deaf to everyone, everyone still hears r0.
    swarm.control("set", partition_rules("deaf-r0", [["r0"], ["r1", "r2", "r3"]], oneway=True))
    g = swarm.growth()
    assert _heard_from(g, "r0") == set()
    for rid in ("r1", "r2", "r3"):
        assert _heard_from(g, rid) == {"r0", "r1", "r2", "r3"} - {rid}
    # Heal by rule id.
    swarm.control("remove", [{"id": "deaf-r0"}], expect=[])
    assert _heard_from(swarm.growth(), "r0") == {"r1", "r2", "r3"}


def test_impairment_from_the_command_line_and_clean_sigterm(spawn):
    """--impair holds from the start; SIGTERM exits 0 within seconds and leaves no process."""
    s = Swarm(spawn, ["a", "b"], extra={"a": ["--impair", '{"id": "start", "src": "robot/b", "block": true}']})
    try:
        wait_until(lambda: s.status.get("robot/a", {}).get("dropped", 0) > 5 and s.heard("b").get("robot/a", 0) > 5,
                   10, what="traffic both ways")
        assert s.heard("a") == {} and s.rules_at("a") == ["start"]
        for rid, p in s.procs.items():
            children = psutil.Process(p.pid).children(recursive=True)
            t0 = time.monotonic()
            p.send_signal(signal.SIGTERM)
            assert p.wait(timeout=10) == 0, spawn.log(p)
            assert time.monotonic() - t0 < 5
            assert "closed cleanly" in spawn.log(p)
            assert not [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
        wait_until(lambda: not s.alive.robots(), 10, what="liveliness tokens gone")
    finally:
        s.close()
