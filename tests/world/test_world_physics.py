"""Hand-computed cases for the CMOMMT core: kinematics, walls, obstacles, targets, sensing, rings."""

import math

import numpy as np
import pytest

from world_service import BatchedCmommt, CmommtCore, CmommtParams


def core(robots=1, targets=1, **kw) -> CmommtCore:
    c = CmommtCore(CmommtParams(robots=robots, targets=targets, **kw))
    c.reset(0)
    return c


def place(c, robots=(), targets=(), target_headings=None):
    for i, (x, y, h) in enumerate(robots):
        c.robot_pos[0, i] = complex(x, y)
        c.robot_heading[0, i] = h
    for j, (x, y) in enumerate(targets):
        c.target_pos[0, j] = complex(x, y)
    if target_headings is not None:
        c.target_vel[0, :] = np.exp(1j * np.asarray(target_headings, float))


def cmd(*pairs):
    speed = np.array([[p[0] for p in pairs]], float)
    turn = np.array([[p[1] for p in pairs]], float)
    return speed, turn


def test_unicycle_turns_then_moves():
    c = core(targets=0)
    place(c, robots=[(0, 0, 0.0)])
    c.step(*cmd((10, math.pi / 2)))
    assert c.robot_pos[0, 0] == pytest.approx(complex(0, 10))
    assert c.robot_heading[0, 0] == pytest.approx(math.pi / 2)


def test_speed_and_turn_rate_are_clipped_per_robot():
    c = core(robots=2, targets=0)
    c.max_speed[0, 1] = 10.0
    c.max_turn_rate[0, :] = 0.5
    place(c, robots=[(0, 0, 0.0), (100, 0, 0.0)])
    c.step(*cmd((100, 3.0), (-100, -3.0)))
    assert c.robot_heading[0, 0] == pytest.approx(0.5)
    assert c.robot_pos[0, 0] == pytest.approx(40 * complex(math.cos(0.5), math.sin(0.5)))
    assert c.robot_heading[0, 1] == pytest.approx(2 * math.pi - 0.5)  # headings kept in [0, 2pi)
    assert c.robot_pos[0, 1] == pytest.approx(100 - 10 * complex(math.cos(0.5), -math.sin(0.5)))


def test_robot_stops_at_the_wall():
    c = core(targets=0)
    place(c, robots=[(4990, 0, 0.0)])
    c.step(*cmd((40, 0)))
    assert c.robot_pos[0, 0] == pytest.approx(5000)


def test_stuck_and_dead_robots_do_not_move():
    c = core(robots=2, targets=0)
    place(c, robots=[(0, 0, 0.0), (100, 0, 0.0)])
    c.stuck[0, 0] = True
    c.alive[0, 1] = False
    c.alive_changed()
    c.step(*cmd((40, 1), (40, 1)))
    assert c.robot_pos[0].tolist() == [0, 100]
    assert c.robot_heading[0].tolist() == [0, 0]


def test_linear_target_goes_straight_and_reflects_at_the_wall():
    c = core(robots=0, target_motion="linear")
    place(c, targets=[(0, 0)], target_headings=[math.pi / 2])
    c.step(np.zeros((1, 0)), np.zeros((1, 0)))
    assert c.target_pos[0, 0] == pytest.approx(complex(0, 20))
    place(c, targets=[(4990, 0)], target_headings=[0.0])
    c.step(np.zeros((1, 0)), np.zeros((1, 0)))
    # 5010 is 10 past the wall: mirrored to 4990, heading reversed
    assert c.target_pos[0, 0] == pytest.approx(4990)
    assert c.target_vel[0, 0] == pytest.approx(-1)


def test_oblique_reflection_mirrors_the_normal_component():
    c = core(robots=0, target_motion="linear", target_speed=20 * math.sqrt(2))
    place(c, targets=[(4990, 0)], target_headings=[math.pi / 4])
    c.step(np.zeros((1, 0)), np.zeros((1, 0)))
    p, v = c.target_pos[0, 0], c.target_vel[0, 0]
    assert abs(p) <= 5000
    # at the (near-radial) wall the x component flips, the y component stays
    assert v.real < 0 and v.imag > 0
    assert abs(v) == pytest.approx(1)


def test_random_motion_changes_heading_with_its_probability():
    still = core(robots=0, heading_change_probability=0.0)
    place(still, targets=[(0, 0)], target_headings=[0.0])
    for _ in range(10):
        still.step(np.zeros((1, 0)), np.zeros((1, 0)))
    assert still.target_pos[0, 0] == pytest.approx(200)
    always = core(robots=0, targets=50, heading_change_probability=1.0)
    before = always.target_vel.copy()
    always.step(np.zeros((1, 0)), np.zeros((1, 0)))
    assert not np.allclose(before, always.target_vel)
    assert np.allclose(np.abs(always.target_vel), 1)


def test_evasive_target_flees_the_nearest_robot_in_range():
    c = core(robots=2, target_motion="evasive", evasion_range=500)
    place(c, robots=[(100, 0, 0.0), (0, 400, 0.0)], targets=[(0, 0)], target_headings=[math.pi / 2])
    c.step(*cmd((0, 0), (0, 0)))
    assert c.target_pos[0, 0] == pytest.approx(complex(-20, 0))
    far = core(robots=1, target_motion="evasive", evasion_range=50)
    place(far, robots=[(100, 0, 0.0)], targets=[(0, 0)], target_headings=[math.pi / 2])
    far.step(*cmd((0, 0)))
    assert far.target_pos[0, 0] == pytest.approx(complex(0, 20))  # out of range: keeps its heading


def test_obstacles_stop_robots_and_reflect_targets():
    c = core(robots=1, target_motion="linear", obstacles=((1000.0, 0.0, 100.0),))
    place(c, robots=[(880, 0, 0.0)], targets=[(890, 500)], target_headings=[0.0])
    c.step(*cmd((40, 0)))
    assert c.robot_pos[0, 0] == pytest.approx(900)  # put back on the obstacle's edge
    place(c, targets=[(890, 0)], target_headings=[0.0])
    c.step(*cmd((0, 0)))
    assert c.target_pos[0, 0] == pytest.approx(890)  # 910 is 10 inside: mirrored to 890
    assert c.target_vel[0, 0] == pytest.approx(-1)


def test_start_positions_avoid_obstacles_and_stay_in_the_disc():
    c = CmommtCore(CmommtParams(robots=50, targets=50, obstacles=((0.0, 0.0, 3000.0),)))
    c.reset(3)
    for p in np.concatenate([c.robot_pos[0], c.target_pos[0]]):
        assert 3000 < abs(p) <= 5000


def test_sensing_range_is_inclusive_and_per_robot():
    c = core(robots=2, targets=3)
    c.sensing_range[0, 1] = 10.0
    place(c, robots=[(0, 0, 0.0), (0, -3000, 0.0)], targets=[(999, 0), (1000, 0), (0, 1001)])
    r = c.observe()
    assert r.observing[0, 0].tolist() == [True, True, False]
    assert r.observing[0, 1].tolist() == [False, False, False]
    assert r.detected[0, 0, :3].tolist() == [True, True, False]
    assert r.offsets[0, 0, 0] == pytest.approx(999)


def test_rings_hand_computed():
    c = core(robots=2, targets=6)
    place(c, robots=[(0, 0, 0.0), (0, 500, 0.0)],
          targets=[(100, 0), (0, 100), (-100, 0), (0, -100), (100, -1), (300, 1)])
    r = c.observe()
    ring = r.target_ring[0, 0]
    expected = [1000.0] * 16
    expected[0] = 100.0  # bearing 0 (the nearer of 100 and ~300 in sector 0)
    expected[4] = 100.0  # pi/2
    expected[8] = 100.0  # pi
    expected[12] = 100.0  # 3pi/2
    expected[15] = math.hypot(100, 1)  # just below 2pi
    assert ring.tolist() == pytest.approx(expected)
    robot_ring = [1000.0] * 16
    robot_ring[4] = 500.0
    assert r.robot_ring[0, 0].tolist() == pytest.approx(robot_ring)
    # robot 1 sees robot 0 straight below it: 3pi/2 -> sector 12
    assert r.robot_ring[0, 1, 12] == pytest.approx(500.0)


def test_sector_boundaries_belong_to_the_sector_that_starts_there():
    c = core(robots=1, targets=2)
    w = 2 * math.pi / 16
    place(c, robots=[(0, 0, 0.0)], targets=[(200 * math.cos(w + 1e-9), 200 * math.sin(w + 1e-9)),
                                            (300 * math.cos(3 * w - 1e-9), 300 * math.sin(3 * w - 1e-9))])
    ring = c.observe().target_ring[0, 0]
    assert ring[1] == pytest.approx(200) and ring[2] == pytest.approx(300)


def test_dead_robots_neither_sense_nor_are_sensed():
    c = core(robots=2, targets=1)
    place(c, robots=[(0, 0, 0.0), (100, 0, 0.0)], targets=[(50, 0)])
    c.alive[0, 1] = False
    c.alive_changed()
    r = c.observe()
    assert not r.detected[0, 1].any() and not r.observing[0, 1].any()
    assert r.robot_ring[0, 0].tolist() == [1000.0] * 16
    assert r.observing[0, 0, 0]


def test_misses_hide_readings_but_not_truth():
    c = core(robots=1, targets=1)
    c.sensor_miss_probability[0, 0] = 1.0
    place(c, robots=[(0, 0, 0.0)], targets=[(10, 0)])
    r = c.observe()
    assert r.observing[0, 0, 0] and not r.detected[0, 0, 0]
    assert r.target_ring[0, 0].tolist() == [1000.0] * 16


def test_range_noise_is_clipped_to_the_sensing_range():
    c = core(robots=1, targets=1)
    c.sensor_noise_range[0, 0] = 1e5
    place(c, robots=[(0, 0, 0.0)], targets=[(500, 0)])
    for _ in range(20):
        r = c.observe()
        assert 0 <= abs(r.offsets[0, 0, 0]) <= 1000
        assert r.target_ring[0, 0].max() <= 1000


def test_same_seed_same_trajectory_and_commands_do_not_move_targets():
    def run(seed, speed):
        c = CmommtCore(CmommtParams(robots=3, targets=5))
        c.reset(seed)
        for _ in range(300):
            c.step(np.full((1, 3), speed), np.full((1, 3), 0.3))
        return c.robot_pos.copy(), c.target_pos.copy()

    a, b = run(1, 40.0), run(1, 40.0)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(run(2, 40.0)[1], a[1])
    assert np.array_equal(run(1, 5.0)[1], a[1])  # random targets ignore what the robots do


def test_batched_world_k_equals_single_world_with_seed_k():
    params = CmommtParams(robots=4, targets=4, sensor_noise_bearing=0.1)
    b = BatchedCmommt(params, worlds=3)
    b.reset([5, 6, 7])
    singles = [CmommtCore(params) for _ in range(3)]
    for k, s in enumerate(singles):
        s.reset(5 + k)
    rng = np.random.default_rng(0)
    for _ in range(100):
        speed, turn = rng.uniform(0, 40, (3, 4)), rng.uniform(-1, 1, (3, 4))
        rb = b.step(speed, turn)
        for k, s in enumerate(singles):
            rs = s.step(speed[k:k + 1], turn[k:k + 1])
            assert np.allclose(rb.target_ring[k], rs.target_ring[0])
    for k, s in enumerate(singles):
        assert np.allclose(b.robot_pos[k], s.robot_pos[0]) and np.allclose(b.target_pos[k], s.target_pos[0])
