"""End to end over real Zenoh: the world service and 5 robot processes in lockstep for
200 ticks. A-CMOMMT observes more than Random on the same seed, and a lockstep run
replays the in-process runner (deploy/sim.py) exactly (same delivery rule)."""

import subprocess
import time

import pytest

import swarm_bus
from swarm_bus import Activity, Truth, keys
from deploy.sim import simulate
from tests.helpers import wait_until

pytestmark = pytest.mark.integration
ROBOTS = [f"r{i}" for i in range(5)]


def scenario(controller: str, seed: int = 1):
    return swarm_bus.parse_scenario({
        "name": f"e2e-{controller}", "ticks": 200, "seed": seed, "mode": "lockstep",
        "world": {"arena_radius": 2500.0, "targets": 6, "start_timeout": 30.0, "lockstep_deadline": 5.0},
        "robots": [{"name": "r", "count": 5, "controller": controller}],
    })


def observed_fraction(truths: dict[int, Truth]) -> float:
    total = 0.0
    for t in truths.values():
        seen = {j for row, alive in zip(t.observing, t.alive) if alive for j in row}
        total += len(seen) / max(1, len(t.targets))
    return total / len(truths)


def run_swarm(spawn, tmp_path, port, swarm_id, sc):
    path = tmp_path / f"{sc.name}.json"
    swarm_bus.dump_scenario(sc, path)
    endpoint = f"tcp/127.0.0.1:{port}"
    truths: dict[int, Truth] = {}
    activity: list[Activity] = []
    # The hub routes (swarm up --router): with a peer hub, a robot's first broadcast can go out
    # before the gossip link to a late teammate exists and be lost for that teammate.
    with swarm_bus.open_bus(swarm_bus.SessionOptions(mode="router", listen=[endpoint]), swarm_id, "cli") as hub:
        hub.subscribe(keys.truth(swarm_id), lambda m, k: truths.__setitem__(m.tick, m), expect=Truth)
        hub.subscribe(keys.all_activity(swarm_id), lambda m, k: activity.append(m), expect=Activity)
        robots = [spawn("robot_agent", "--id", r, "--scenario", str(path), "--swarm-id", swarm_id,
                        "--zenoh-mode", "client", "--connect", endpoint, name=f"{sc.name}-{r}") for r in ROBOTS]
        world = spawn("world_service", "--scenario", str(path), "--swarm-id", swarm_id, "--zenoh-mode", "client",
                      "--connect", endpoint,
                      "--out", str(tmp_path / sc.name), "--monitor-timeout", "0", name=f"{sc.name}-world")
        try:
            assert world.wait(timeout=60) == 0, spawn.log(world)[-2000:]
        except subprocess.TimeoutExpired:
            raise AssertionError("world did not finish:\n" + spawn.log(world)[-2000:]
                                 + "\n" + spawn.log(robots[0])[-2000:])
        wait_until(lambda: len(truths) >= sc.ticks, timeout=5, what="every truth message")
        for p in robots:  # clean shutdown on SIGTERM: exit 0
            p.terminate()
        for p in robots:
            assert p.wait(timeout=10) == 0, spawn.log(p)[-2000:]
    return truths, activity


@pytest.mark.slow
def test_acmommt_beats_random_and_replays_in_process(spawn, tmp_path, port, swarm_id):
    results = {}
    for controller in ("a-cmommt", "random"):
        sc = scenario(controller)
        truths, activity = run_swarm(spawn, tmp_path, port, f"{swarm_id}{controller[0]}", sc)
        results[controller] = observed_fraction(truths)
        assert {a.robot for a in activity} == set(ROBOTS)
        assert sum(a.robot == "r0" for a in activity) == pytest.approx(200 * sc.tick_seconds * sc.alliance["rho"], abs=1)
        sim = simulate(sc, seed=sc.seed)
        assert [t.poses for t in sim.truths] == [truths[i].poses for i in range(sc.ticks)], controller
        assert results[controller] == pytest.approx(sim.observed_fraction, abs=1e-9)
    assert results["a-cmommt"] > results["random"], results


def test_bad_scenario_and_unknown_id_exit_2(tmp_path, spawn):
    sc = scenario("a-cmommt")
    path = tmp_path / "s.json"
    swarm_bus.dump_scenario(sc, path)
    p = spawn("robot_agent", "--id", "nobody", "--scenario", str(path), "--swarm-id", "x")
    assert p.wait(timeout=20) == 2 and "nobody" in spawn.log(p)
    bad = tmp_path / "bad.toml"
    bad.write_text('[[robots]]\ncount = 1\ncontroller = "teleport"\n')
    p = spawn("robot_agent", "--id", "robot0", "--scenario", str(bad), "--swarm-id", "x")
    assert p.wait(timeout=20) == 2 and "teleport" in spawn.log(p)


def test_safety_timeout_stops_and_resumes(spawn, tmp_path, port, swarm_id):
    import signal

    from swarm_bus import Command, Sensors

    sc = scenario("a-cmommt").with_overrides(**{"alliance.sensor_timeout": 0.5, "mode": "realtime"})
    path = tmp_path / "s.json"
    swarm_bus.dump_scenario(sc, path)
    endpoint = f"tcp/127.0.0.1:{port}"
    acts: list[Activity] = []
    cmds: list[Command] = []
    alive: list[tuple[str, bool]] = []
    with swarm_bus.open_bus(swarm_bus.SessionOptions(listen=[endpoint]), swarm_id, "world") as hub:
        hub.subscribe(keys.all_activity(swarm_id), lambda m, k: acts.append(m), expect=Activity)
        hub.subscribe(keys.all_commands(swarm_id), lambda m, k: cmds.append(m), expect=Command)
        hub.watch_alive(lambda name, up: alive.append((name, up)), role="robot")
        p = spawn("robot_agent", "--id", "r0", "--scenario", str(path), "--swarm-id", swarm_id, "--connect", endpoint)
        wait_until(lambda: ("robot/r0", True) in alive, timeout=15, what="robot token")
        time.sleep(0.5)  # a fixed wait is right here: it asserts that nothing happens
        assert not acts and not cmds  # no body yet: nothing to stop
        hub.publish(keys.sensors(swarm_id, "r0"), Sensors(robot="r0", tick=1, time=0.1, pose=[0.0, 0.0, 0.0],
                                                         sensing_range=1000.0))
        wait_until(lambda: any(c.tick == 1 for c in cmds), timeout=10, what="first command")
        # what a slow robot said before its body would come before this answer (one session, in order)
        assert cmds[0].tick == 1 and all(a.tick >= 1 for a in acts), (cmds[:2], acts[:2])
        wait_until(lambda: any(a.sensor_timeout for a in acts), timeout=10, what="timeout broadcast")
        # The stop command follows its broadcast: wait for it rather than reading the last one at once.
        wait_until(lambda: len(cmds) > 1 and cmds[-1].speed == 0.0 and cmds[-1].turn_rate == 0.0,
                   timeout=10, what="stop command after the timeout")
        n = len(cmds)
        hub.publish(keys.sensors(swarm_id, "r0"), Sensors(robot="r0", tick=3, time=0.3, pose=[0.0, 0.0, 0.0],
                                                         sensing_range=1000.0, targets=[[0.0, 600.0]]))
        wait_until(lambda: any(c.tick == 3 for c in cmds[n:]), timeout=10, what="command after sensors return")
        c = [c for c in cmds[n:] if c.tick == 3][0]
        assert c.speed > 0 and c.turn_rate > 0  # tracking the target again
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=10) == 0, spawn.log(p)
        wait_until(lambda: ("robot/r0", False) in alive, timeout=5, what="token withdrawn")
