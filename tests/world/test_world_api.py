"""The message-level World: check_world, missing commands, capability faults, bodies, box pushing."""

import math
from pathlib import Path

import pytest

import swarm_bus
from swarm_bus import Command
from world_service import DEGRADE_PARAMS, check_world, make_world

HERE = Path(__file__).parent


def minimal(**overrides):
    return swarm_bus.load_scenario(HERE / "minimal.toml").with_overrides(**overrides)


def box_scenario(**world):
    return swarm_bus.parse_scenario({
        "tick_seconds": 0.5,
        "world": {"kind": "boxpush", **world},
        "robots": [{"name": "blue", "ids": ["blue"], "body": "r2", "box_end": "left"},
                   {"name": "genghis", "ids": ["genghis"], "body": "genghis", "box_end": "right"}],
    })


@pytest.mark.parametrize("overrides", [
    {},
    {"world.target_motion": "evasive", "world.obstacles": [{"x": 0, "y": 0, "radius": 800}]},
    {"world.sensor_noise_range": 20.0, "world.sensor_noise_bearing": 0.1, "world.sensor_miss_probability": 0.3,
     "world.odometry_noise": 5.0, "world.target_motion": "linear"},
])
def test_check_world_cmommt(overrides):
    check_world(make_world(minimal(**overrides)))


def test_check_world_boxpush():
    check_world(make_world(box_scenario()))


def test_check_world_catches_a_world_that_leaks_sensors_to_the_dead():
    w = make_world(minimal())
    real_observe = w._observe_core

    def leaky():
        truth, sensors = real_observe()
        for rid in w.possible_agents:
            sensors.setdefault(rid, next(iter(sensors.values())))
        return truth, sensors

    w._observe_core = leaky
    with pytest.raises(AssertionError, match="no sensors|exactly the alive robots"):
        check_world(w)


def cmd(rid, tick, speed=10.0, turn=0.0, box="none"):
    return Command(robot=rid, tick=tick, speed=speed, turn_rate=turn, box_action=box)


def test_missing_command_holds_or_stops():
    for rule, moved in (("hold", True), ("stop", False)):
        w = make_world(minimal(**{"world.on_missing_command": rule}))
        w.reset(1)
        w.step({"r0": cmd("r0", 0, speed=30)})
        before = w.observe()[0].poses[0]
        truth, _ = w.step({})
        after = truth.poses[0]
        assert (math.dist(before[:2], after[:2]) == pytest.approx(30)) is moved
        assert w.commands_missing["r0"] == 1


def test_start_poses_from_the_group():
    sc = swarm_bus.parse_scenario({"robots": [{"name": "r", "count": 2, "start": [[10, 20, 1.5], [-5, 0]]}]})
    truth, sensors = make_world(sc).reset(0)
    assert truth.poses[0] == [10.0, 20.0, 1.5]
    assert truth.poses[1][:2] == [-5.0, 0.0]
    assert sensors["r0"].pose == truth.poses[0]  # no odometry noise: belief is exact


def test_degrade_restore_and_replace_body():
    sc = swarm_bus.parse_scenario({"bodies": {"slow": {"max_speed": 5.0, "sensing_range": 300.0}},
                                   "robots": [{"name": "r", "count": 2}]})
    w = make_world(sc)
    w.reset(0)
    w.degrade("r0", {"max_speed": 0.0, "sensing_range": 0.0})
    p0 = w.observe()[0].poses[0]
    truth, sensors = w.step({"r0": cmd("r0", 0, speed=40)})
    assert truth.poses[0][:2] == p0[:2]
    assert sensors["r0"].sensing_range == 0.0 and sensors["r0"].targets == []
    w.restore("r0")
    assert w.body("r0")["max_speed"] == 40.0
    w.replace_body("r1", "slow")
    p1 = w.observe()[0].poses[1]
    truth, sensors = w.step({"r1": cmd("r1", 1, speed=40)})
    assert math.dist(truth.poses[1][:2], p1[:2]) == pytest.approx(5.0)
    assert sensors["r1"].sensing_range == 300.0
    with pytest.raises(ValueError, match="allowed"):
        w.degrade("r0", {"speed": 1})
    with pytest.raises(ValueError, match="between|\\[0, 1\\]"):
        w.degrade("r0", {"sensor_miss_probability": 2.0})
    with pytest.raises(ValueError, match="bodies"):
        w.replace_body("r0", "tank")
    with pytest.raises(KeyError, match="r9"):
        w.set_alive("r9", False)
    assert set(DEGRADE_PARAMS) >= {"max_speed", "stuck", "sensing_range"}


def test_dead_robot_keeps_its_body_when_it_comes_back():
    w = make_world(minimal())
    w.reset(0)
    w.degrade("r1", {"max_speed": 7.0})
    w.set_alive("r1", False)
    assert "r1" not in w.agents
    truth, sensors = w.step({"r1": cmd("r1", 0, speed=40)})
    assert "r1" not in sensors and truth.observing[1] == []
    w.set_alive("r1", True)
    assert w.body("r1")["max_speed"] == 7.0 and "r1" in w.observe()[1]


# --- box pushing -------------------------------------------------------------
def run_box(w, actions_per_tick):
    out = []
    for acts in actions_per_tick:
        out.append(w.step({rid: cmd(rid, w.tick, box=a) for rid, a in acts.items()}))
    return out


def test_a_push_moves_its_end_by_strength_times_duration_and_reports_completion():
    w = make_world(box_scenario())  # tick 0.5 s; r2: strength 1/s, 2 s = 4 ticks
    truth, sensors = w.reset(0)
    assert sensors["blue"].box.end == "left" and sensors["genghis"].box.end == "right"
    steps = run_box(w, [{"blue": "push"}] + [{"blue": "none"}] * 4)
    flags = [(s["blue"].box.pushing, s["blue"].box.push_completed) for _, s in steps]
    assert flags == [(True, False), (True, False), (True, False), (False, True), (False, False)]
    box = steps[-1][0].box
    assert box.left == pytest.approx(2.0) and box.right == 0.0
    assert box.progress == pytest.approx(1.0) and box.misalignment == pytest.approx(2.0)
    assert box.pushes["blue"] == {"left": 1, "right": 0}


def test_genghis_pushes_weakly_and_cannot_switch_ends():
    w = make_world(box_scenario())
    w.reset(0)
    steps = run_box(w, [{"genghis": "push"}] + [{}] * 9)  # 5 s = 10 ticks at 0.4/s
    assert steps[-1][0].box.right == pytest.approx(2.0)
    assert steps[-1][1]["genghis"].box.push_completed
    truth, sensors = run_box(w, [{"genghis": "goto_left"}])[0]
    assert sensors["genghis"].box.end == "right" and not sensors["genghis"].box.travelling


def test_r2_travels_between_ends_in_travel_time_and_goes_home():
    w = make_world(box_scenario())  # 5 s travel = 10 ticks
    w.reset(0)
    steps = run_box(w, [{"blue": "goto_right"}] + [{}] * 10)
    ends = [(s["blue"].box.end, s["blue"].box.travelling) for _, s in steps]
    assert ends[:9] == [("none", True)] * 9
    assert ends[9] == ("right", False)
    truth, sensors = run_box(w, [{"blue": "push"}, {"blue": "go_home"}])[-1]
    assert sensors["blue"].box.end == "none" and not sensors["blue"].box.pushing
    assert truth.box.right == pytest.approx(0.5)  # one tick of an aborted push
    assert truth.box.ends["blue"] == "none"


def test_stuck_body_pushes_nothing_and_dead_body_does_nothing():
    w = make_world(box_scenario())
    w.reset(0)
    w.degrade("blue", {"stuck": True})
    w.set_alive("genghis", False)
    steps = run_box(w, [{"blue": "push", "genghis": "push"}] + [{}] * 3)
    truth, sensors = steps[-1]
    assert sensors["blue"].box.push_completed  # it believes it pushed
    assert truth.box.left == 0.0 and truth.box.right == 0.0
    assert "genghis" not in sensors and truth.alive == [True, False]


def test_sensing_again_within_a_tick_reads_the_same_draws():
    """A fault at a barrier makes a live world sense again within a tick (each control
    invalidates the readings); `swarm sim` senses fewer times. With sensor misses and noise
    on, the extra senses must neither change that tick's sensors nor shift later ticks'
    (the chaos property test found A diverge after a replace while another robot had misses)."""
    sc = swarm_bus.load_scenario("cmommt-paper").with_overrides(**{
        "world.sensor_miss_probability": 0.5, "world.sensor_noise_range": 20.0, "world.sensor_noise_bearing": 0.1})
    once, again = make_world(sc), make_world(sc)
    once.reset(3)
    again.reset(3)
    ids = list(once.possible_agents)
    seen = 0
    for tick in range(1, 60):
        a = once.step({})
        b = again.step({})
        if tick % 5 == 0:  # what a control at a barrier does: the readings are taken again
            for _ in range(3):
                again.degrade(ids[0], {})
                assert again.observe()[1] == b[1]
        assert a == b, tick
        seen += sum(len(x.targets) for x in a[1].values())
    assert seen > 0  # detections to miss and to blur: else the draws would not matter
