"""The world service over real Zenoh on loopback, with stand-in robot processes."""

import json
import queue
import subprocess
import sys
import time
from pathlib import Path

import pytest

import swarm_bus
from swarm_bus import BarrierAck, ClockMessage, Truth, keys
from tests.world.world_helpers import scenario_file
from tests.helpers import wait_until

pytestmark = pytest.mark.integration


class Observer:
    """The test's own session: the hub the processes connect to, recording truth and clock."""

    def __init__(self, port, swarm_id, name="cli"):
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self._cm = swarm_bus.open_bus(swarm_bus.SessionOptions(listen=[self.endpoint]), swarm_id, name)
        self.bus = self._cm.__enter__()
        self.truth: dict[int, Truth] = {}
        self.clock: queue.Queue = queue.Queue()
        self.ends = []
        self.bus.subscribe(keys.truth(swarm_id), lambda m, k: self.truth.__setitem__(m.tick, m), expect=Truth)
        self.bus.subscribe(keys.all_clocks(swarm_id), self._on_clock, expect=ClockMessage)

    def _on_clock(self, m, k):
        self.clock.put(m)
        if m.phase == "end":
            self.ends.append(m)

    def close(self):
        self._cm.__exit__(None, None, None)


@pytest.fixture
def observer(port, swarm_id):
    o = Observer(port, swarm_id)
    yield o
    o.close()


def start(spawn, observer, swarm_id, scen, out, robots, die=None, extra=None):
    world = spawn("world_service", "--scenario", str(scen), "--swarm-id", swarm_id, "--connect", observer.endpoint,
                  "--out", str(out), "--monitor-timeout", "0", name="world")
    procs = [spawn("tests.world.standin_robot", "--id", r, "--swarm-id", swarm_id, "--connect", observer.endpoint,
                   *(["--die-at", str(die[1])] if die and die[0] == r else []), *((extra or {}).get(r, [])),
                   name=f"robot-{r}") for r in robots]
    return world, procs


def finish(spawn, world, out, timeout=40):
    try:
        rc = world.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError("world did not finish:\n" + spawn.log(world)[-3000:])
    assert rc == 0, spawn.log(world)[-3000:]
    return json.loads((out / "world.json").read_text())


def test_lockstep_run_is_complete_and_replays(spawn, observer, swarm_id, tmp_path):
    scen = scenario_file(tmp_path, ticks=40)
    runs = []
    for attempt in range(2):
        observer.truth.clear()
        out = tmp_path / f"run{attempt}"
        world, _ = start(spawn, observer, swarm_id, scen, out, ["r0", "r1", "r2"])
        summary = finish(spawn, world, out)
        assert summary["outcome"] == "completed" and summary["ticks_run"] == 40, summary
        assert summary["deadline_misses"] == 0, summary
        wait_until(lambda: len(observer.truth) >= 40, 5, what="40 truth messages")
        assert sorted(observer.truth)[:40] == list(range(40))
        assert all(all(t.alive) for t in observer.truth.values())
        runs.append([observer.truth[t].poses for t in range(40)])
        for p in spawn.procs:
            if p.poll() is None:
                p.terminate()
        for p in spawn.procs:
            p.wait(timeout=10)
    # separate processes, same seed: the same trajectory (commands depend only on sensors)
    assert runs[0] == runs[1]


def test_a_robot_killed_mid_run_stalls_the_world_at_most_one_deadline(spawn, observer, swarm_id, tmp_path):
    deadline = 4.0
    scen = scenario_file(tmp_path, ticks=30, **{"world.lockstep_deadline": deadline})
    out = tmp_path / "run"
    world, _ = start(spawn, observer, swarm_id, scen, out, ["r0", "r1", "r2"], die=("r1", 10))
    summary = finish(spawn, world, out)
    assert summary["outcome"] == "completed" and summary["ticks_run"] == 30
    # one deadline at most, plus the run itself: the run gets a whole deadline of slack (a loaded
    # 2-core machine), while a second stall on the dead robot would reach 2 deadlines and fail
    assert summary["wall_seconds"] < 2 * deadline, summary
    assert summary["deadline_misses_per_robot"].get("r1", 0) <= 1
    wait_until(lambda: 29 in observer.truth, 5, what="the last truth")
    assert all(observer.truth[t].alive[1] for t in range(10))
    assert not any(observer.truth[t].alive[1] for t in range(12, 30))
    assert observer.truth[29].alive[0] and observer.truth[29].alive[2]


def test_lost_sensors_are_sent_again_before_the_deadline(spawn, observer, swarm_id, tmp_path):
    """r1 loses the first sensors of tick 10 and answers the resend: no deadline miss, and
    the run does not wait out the 4 s deadline. r2 ignores every copy of tick 10 (the resend
    switched off, as far as it is concerned): one miss, after the deadline."""
    deadline = 4.0
    scen = scenario_file(tmp_path, ticks=20, **{"world.lockstep_deadline": deadline})
    out = tmp_path / "run"
    world, _ = start(spawn, observer, swarm_id, scen, out, ["r0", "r1", "r2"],
                     extra={"r1": ["--drop-at", "10", "--drop-copies", "1"],
                            "r2": ["--drop-at", "12", "--drop-copies", "1000"]})
    summary = finish(spawn, world, out)
    assert summary["outcome"] == "completed" and summary["ticks_run"] == 20, summary
    assert summary["deadline_misses_per_robot"] == {"r2": 1}, summary
    # r1 once, r2 every 0.5 s until its deadline (at least once more, whatever a loaded machine's wake-ups)
    assert summary["sensors_resent"] >= 2, summary
    assert summary["wall_seconds"] < 2 * deadline, summary  # r1's loss cost 0.5 s, not a deadline


def test_barrier_faults_apply_at_their_tick(spawn, port, swarm_id, tmp_path):
    monitor = Observer(port, swarm_id, name="monitor")
    try:
        monitor.bus.declare_alive("monitor")
        scen = scenario_file(tmp_path, ticks=20)
        out = tmp_path / "run"
        world, _ = start(spawn, monitor, swarm_id, scen, out, ["r0", "r1", "r2"])
        faults = {5: [{"kind": "degrade", "target": "r0", "params": {"max_speed": 0.0}}],
                  8: [{"kind": "kill", "target": "r2"}], 12: [{"kind": "restart", "target": "r2"}]}
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline:
            try:
                m = monitor.clock.get(timeout=1)
            except queue.Empty:
                continue
            if m.phase == "barrier":
                monitor.bus.publish(keys.barrier_ack(swarm_id), BarrierAck(tick=m.tick, applied=faults.get(m.tick, [])))
            if m.phase == "end":
                break
        summary = finish(spawn, world, out)
        assert summary["outcome"] == "completed" and summary["faults_applied"] == 3, summary
        wait_until(lambda: 19 in monitor.truth, 5, what="the last truth")
        tr = monitor.truth
        assert tr[8].alive[2] is False and tr[7].alive[2] is True and tr[12].alive[2] is True
        assert tr[9].poses[2] == tr[11].poses[2]  # the dead body stays put
        assert tr[6].poses[0][:2] == tr[10].poses[0][:2]  # max_speed 0 from tick 5
        assert tr[4].poses[0][:2] != tr[5].poses[0][:2]
    finally:
        monitor.close()


def test_realtime_rate_and_late_join(spawn, observer, swarm_id, tmp_path):
    scen = scenario_file(tmp_path, ticks=50, mode="realtime", **{"world.realtime_hz": 20.0, "world.start_timeout": 0.3})
    out = tmp_path / "run"
    world, _ = start(spawn, observer, swarm_id, scen, out, ["r0", "r1"])
    wait_until(lambda: 5 in observer.truth, 20, what="tick 5")
    assert observer.truth[5].alive == [True, True, False]
    spawn("tests.world.standin_robot", "--id", "r2", "--swarm-id", swarm_id, "--connect", observer.endpoint, name="late")
    summary = finish(spawn, world, out)
    assert summary["outcome"] == "completed" and summary["ticks_run"] == 50
    # 50 ticks at 20 Hz = 2.5 s: never faster than the rate; up to 3x slower on a loaded machine
    assert 2.0 < summary["wall_seconds"] < 3 * 2.5, summary
    wait_until(lambda: 49 in observer.truth, 5, what="the last truth")
    assert observer.truth[49].alive[2], "the robot that joined late is alive in the world"


def test_bad_scenario_exits_2_before_opening_a_session(tmp_path, swarm_id):
    bad = tmp_path / "bad.toml"
    bad.write_text('[world]\ntarget_motion = "zigzag"\n')
    p = subprocess.run([sys.executable, "-m", "world_service", "--scenario", str(bad), "--swarm-id", swarm_id],
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 2
    assert "world.target_motion" in p.stderr and "evasive" in p.stderr


def test_the_activity_seqs_encoded_once_give_each_sensors_message_the_bytes_of_the_map():
    import msgspec

    from world_service._activity import shared_activity_seqs

    seqs = {f"r{i}": (3 << 32) + i * 7 for i in range(100)}
    shared = shared_activity_seqs(seqs)
    assert isinstance(shared, msgspec.Raw)
    plain = swarm_bus.Sensors(robot="r1", tick=4, time=0.4, pose=[1.0, 2.0, 0.5], sensing_range=900.0,
                              targets=[[3.0, -4.0]], target_ring=[900.0] * 16, robot_ring=[900.0] * 16, activity_seqs=seqs)
    once = msgspec.structs.replace(plain, activity_seqs=shared)
    assert swarm_bus.encode(once, src="world", seq=9) == swarm_bus.encode(plain, src="world", seq=9)
    assert swarm_bus.decode(swarm_bus.encode(once, src="world", seq=9)).activity_seqs == seqs
    # a value the plain encoder cannot write stays a map (the bus then says what is wrong with it)
    assert shared_activity_seqs({"r1": 1 << 70}) == {"r1": 1 << 70}


def test_a_command_is_taken_only_on_its_own_robots_key_under_its_own_name():
    from world_service import make_world
    from world_service._service import WorldService

    class _Bus:
        swarm_id = "s1"

    sc = swarm_bus.load_scenario(Path(__file__).parent / "minimal.toml")
    ids = list(sc.robot_ids)
    svc = WorldService(_Bus(), sc, make_world(sc))
    own = swarm_bus.Command(robot=ids[0], tick=0, src=f"robot/{ids[0]}", seq=1)
    assert svc._check_command(own, keys.command("s1", ids[0])) is None
    assert svc._check_command(own, keys.command("s1", ids[1])) == "not the robot's own"
    assert svc._check_command(own, keys.command("s2", ids[0])) == "not the robot's own"
    assert svc._check_command(own, "swarm/s1/robot/r99/command") == "not the robot's own"
    forged = swarm_bus.Command(robot=ids[0], tick=0, src=f"robot/{ids[1]}", seq=1)
    assert svc._check_command(forged, keys.command("s1", ids[0])) == "not the robot's own"
    assert svc.foreign_commands == 4


def test_every_fault_kind_is_the_worlds_or_named_as_not():
    """Each kind the scenario allows (and restore, a degrade's undo) has the world's meaning in
    world_service._faults.WORLD_FAULTS or is named in NOT_THE_WORLDS, never both: a kind added
    without either would be dropped silently at the barrier."""
    from world_service._faults import NOT_THE_WORLDS, WORLD_FAULTS

    kinds = set(swarm_bus.FAULT_KINDS) | {"restore"}
    assert sorted(kinds - set(WORLD_FAULTS) - NOT_THE_WORLDS) == []
    assert sorted(set(WORLD_FAULTS) & NOT_THE_WORLDS) == []
    assert sorted((set(WORLD_FAULTS) | NOT_THE_WORLDS) - kinds) == []
