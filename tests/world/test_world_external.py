"""External bodies (robots[].external): the world places them where their drivers say, senses
from there, and sends no sensors to a robot whose driver has gone quiet (issue 32). The
mixed run with a real third-party simulator is examples/husky-driver/tests/test_mixed.py."""

from __future__ import annotations

import pytest

import swarm_bus
from swarm_bus import BodyPose, keys
from world_service import make_world

SCENARIO = {"name": "mixed", "mode": "realtime", "seed": 2, "ticks": 50,
            "world": {"kind": "cmommt", "arena_radius": 5000.0, "sensing_range": 1000.0, "targets": 1,
                      "target_speed": 0.0, "external_pose_timeout": 0.5},
            "robots": [{"name": "h", "count": 1, "external": True}, {"name": "r", "count": 2}]}


def scenario(**changes) -> swarm_bus.Scenario:
    raw = {**SCENARIO, **changes}
    return swarm_bus.parse_scenario(raw)


def test_an_external_body_is_sensed_where_its_driver_puts_it():
    sc = scenario()
    world = make_world(sc)
    truth, _ = world.reset(sc.seed)
    target = truth.targets[0]
    world.place("h0", [target[0] + 100.0, target[1], 0.0])
    world.place("r0", [target[0] + 300.0, target[1], 0.0])
    world.place("r1", [target[0] - 4000.0, target[1], 0.0])
    truth, sensors = world.observe()
    assert truth.poses[0] == [target[0] + 100.0, target[1], 0.0]
    assert sensors["h0"].targets == [[pytest.approx(-100.0), pytest.approx(0.0)]]  # the target, from the pose given
    assert [pytest.approx(-200.0), pytest.approx(0.0)] in sensors["r0"].robots  # its teammate sees it there
    assert truth.observing[0] == [0]  # and the monitor scores it observing
    # exactly what a simulated body at that pose senses: r0 (simulated) put on the same spot
    world.place("r0", [target[0] + 100.0, target[1], 0.0])
    _, sensors = world.observe()
    assert sensors["h0"].targets == sensors["r0"].targets and sensors["h0"].target_ring == sensors["r0"].target_ring
    assert sensors["h0"].pose == sensors["r0"].pose


def test_external_bodies_only_in_realtime_cmommt_and_never_in_process():
    with pytest.raises(swarm_bus.ScenarioError, match=r"robots\[0\]\.external.*realtime"):
        scenario(mode="lockstep")
    from deploy.sim import simulate

    with pytest.raises(swarm_bus.ScenarioError, match="external"):
        simulate(scenario())
    with pytest.raises(ValueError, match="no external bodies"):
        boxworld = make_world(swarm_bus.load_scenario("boxpush-failure"))
        boxworld.reset(1)
        boxworld.place("GREEN", [0.0, 0.0, 0.0])


class _Bus:
    """What WorldService uses of a Bus here: publications kept, nothing else."""

    swarm_id = "ext"

    def __init__(self):
        self.impairment = swarm_bus.ImpairmentEngine("world")
        self.published: list = []

    def seen(self, kind):
        return {}

    def publish(self, key, msg):
        self.published.append((key, msg))


def test_a_quiet_driver_leaves_its_robot_without_sensors_and_the_age_is_in_the_truth():
    from world_service._service import WorldService

    sc = scenario()
    now = [100.0]
    svc = WorldService(_Bus(), sc, make_world(sc), wall=lambda: now[0])
    svc.world.reset(sc.seed)
    key = keys.body_pose("ext", "h0")
    forged = BodyPose(robot="h0", tick=1, pose=[1.0, 2.0, 0.0])
    forged.src = "robot/r0"
    assert svc._check_pose(forged, key) is not None  # only h0's driver places h0
    pose = BodyPose(robot="h0", tick=1, pose=[10.0, 20.0, 0.5])
    pose.src = "driver/h0"
    assert svc._check_pose(pose, key) is None
    assert svc._check_pose(pose, keys.body_pose("ext", "r0")) is not None  # r0 is simulated: no pose taken

    def tick() -> tuple[swarm_bus.Truth, set[str]]:
        svc.bus.published.clear()
        svc.place_external()
        svc.publish_tick(0)
        truth = next(m for k, m in svc.bus.published if isinstance(m, swarm_bus.Truth))
        return truth, {m.robot for k, m in svc.bus.published if isinstance(m, swarm_bus.Sensors)}

    truth, sensed = tick()
    assert truth.pose_age == {"h0": -1.0} and sensed == {"r0", "r1"}  # no pose yet: no sensors for h0
    svc.inbox.on_pose(pose, key)
    now[0] += 0.2
    truth, sensed = tick()
    assert truth.pose_age == {"h0": pytest.approx(0.2)} and truth.poses[0] == [10.0, 20.0, 0.5] and "h0" in sensed
    now[0] += 1.0  # older than external_pose_timeout 0.5 s: the driver is gone for the world
    truth, sensed = tick()
    assert truth.pose_age["h0"] == pytest.approx(1.2) and "h0" not in sensed
    svc.inbox.live = {"h0", "r0", "r1"}
    assert svc.expected() == {"r0", "r1"}  # its agent is not waited for, nor charged a deadline miss
    st = svc.external_summary()["h0"]
    assert (st["ticks_placed"], st["ticks_stale"]) == (2, 2) and st["pose_age_max_s"] == pytest.approx(1.2)



QUIET_DRIVER = """
name = "quiet-driver"
mode = "realtime"
ticks = 80
seed = 3
tick_seconds = 0.1
[world]
targets = 3
realtime_hz = 10.0
external_pose_timeout = 0.5
[alliance]
sensor_timeout = 1.0
[[robots]]
ids = ["h0"]
external = true
[[robots]]
ids = ["r0", "r1"]
[monitor]
plots = false
"""


@pytest.mark.integration
@pytest.mark.slow
def test_a_driver_that_goes_quiet_times_its_agent_out_and_the_world_goes_on(tmp_path):
    """Real: `swarm up` with h0 external; the test is h0's driver (its own credential, as
    docs/porting.md says) for 2 s of poses, then goes quiet. The world runs to the end; once
    the pose is stale it sends h0 no sensors, and h0's agent says so (sensor_timeout in its
    broadcasts), as a real robot whose driver died."""
    import json
    import os
    import signal
    import subprocess
    import sys
    import threading
    import time

    from monitor import read_records
    from tests.helpers import REPO

    sc = tmp_path / "quiet.toml"
    sc.write_text(QUIET_DRIVER)
    out = tmp_path / "run"
    up = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(sc), "--out", str(out), "--no-progress"], cwd=REPO,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 90
        info: dict = {}
        while not info.get("endpoint") and time.monotonic() < deadline:
            try:
                info = json.loads((out / "run.json").read_text())
            except (OSError, ValueError):
                pass
            time.sleep(0.1)
        assert info.get("endpoint"), "no hub endpoint in run.json"
        creds = info["credentials"]
        options = swarm_bus.SessionOptions(mode="client", connect=[info["endpoint"]], user="driver-h0",
                                           password_file=f"{creds}/driver-h0.password")
        with swarm_bus.open_bus(options, info["swarm_id"], "driver/h0") as bus:
            ticking = threading.Event()  # the world's first clock: it subscribed long before it ticks
            bus.subscribe(keys.all_clocks(info["swarm_id"]), lambda m, k: ticking.set(), expect=swarm_bus.ClockMessage)
            bus.declare_alive("driver", "h0")
            assert ticking.wait(90), "the world never ticked"
            for n in range(20):  # 2 s at 10 Hz, then nothing
                bus.publish(keys.body_pose(info["swarm_id"], "h0"), BodyPose(robot="h0", tick=n, pose=[float(n), 0.0, 0.0]))
                time.sleep(0.1)
            text, _ = up.communicate(timeout=120)
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait(10)
    assert up.returncode == 0, text.decode(errors="replace")[-3000:]
    world = json.loads((out / "world.json").read_text())
    assert world["outcome"] == "completed" and world["ticks_run"] == 80
    h0 = world["external_bodies"]["h0"]
    assert h0["ticks_placed"] >= 10 and h0["ticks_stale"] >= 30, h0
    acts = [r["m"] for r in read_records(out / "trace.rec") if r.get("rec") == "activity" and r["m"]["robot"] == "h0"]
    assert acts and not acts[0]["sensor_timeout"] and acts[-1]["sensor_timeout"], [a["sensor_timeout"] for a in acts]
