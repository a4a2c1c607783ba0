"""Force magnitudes at and between every breakpoint, weights, and each controller's command."""

import math

import numpy as np
import pytest

from robot_agent.controllers import (FixedController, ForceController, Observation, RandomController, make_controller,
                                     register_controller, robot_repulsion, steer, target_attraction, target_weights)
from robot_agent.controllers._cmommt import SHARED_WEIGHT

DO = (250.0, 600.0, 1000.0)
DR = (300.0, 1000.0)


@pytest.mark.parametrize("d,want", [
    (0.0, -1.0), (125.0, -0.5), (250.0, 0.0),            # d <= do1: d/do1 - 1
    (425.0, 0.5), (600.0, 1.0),                          # do1 < d <= do2: rising to 1
    (800.0, 0.5), (1000.0, 0.0),                         # do2 < d <= do3: falling to 0
    (1000.1, 0.0), (5000.0, 0.0),                        # beyond do3
])
def test_target_attraction_breakpoints(d, want):
    assert float(target_attraction(d, *DO)) == pytest.approx(want, abs=1e-12)


def test_target_attraction_is_continuous_at_breakpoints():
    for b in DO:
        lo, hi = target_attraction([b - 1e-6, b + 1e-6], *DO)
        assert abs(lo - hi) < 1e-6


@pytest.mark.parametrize("d,want", [(0.0, -1.0), (300.0, -1.0), (650.0, -0.5), (1000.0, 0.0), (1500.0, 0.0)])
def test_robot_repulsion_breakpoints(d, want):
    assert float(robot_repulsion(d, *DR)) == pytest.approx(want, abs=1e-12)


def test_bad_breakpoints_are_rejected():
    with pytest.raises(ValueError, match="do1 < do2"):
        target_attraction(1.0, 600, 250, 1000)
    with pytest.raises(ValueError, match="dr1 < dr2"):
        robot_repulsion(1.0, 500, 500)


def test_weights_rules():
    me = np.array([0.0, 0.0])
    targets = np.array([[500.0, 0.0], [-500.0, 0.0]])
    mates = {"b": np.array([[510.0, 5.0]]), "c": np.array([[505.0, 0.0]])}
    far_mate = {"b": np.array([1200.0, 0.0]), "c": np.array([0.0, 800.0])}  # farther from target 0 than me
    near_mate = {"b": np.array([600.0, 0.0]), "c": np.array([900.0, 0.0])}
    w = target_weights(me, targets, mates, far_mate, "shared", 0.25, 100.0)
    assert w.tolist() == [0.25, 1.0]
    assert target_weights(me, targets, mates, far_mate, "closer", 0.25, 100.0).tolist() == [1.0, 1.0]
    assert target_weights(me, targets, mates, near_mate, "closer", 0.25, 100.0).tolist() == [0.25, 1.0]
    assert target_weights(me, targets, mates, far_mate, "count", 0.5, 100.0).tolist() == [0.25, 1.0]
    # outside the match radius: a different target
    assert target_weights(me, targets, mates, far_mate, "shared", 0.25, 4.0).tolist() == [1.0, 1.0]
    # nearby (the literal w_lk): only teammates within sensing range of me count
    assert target_weights(me, targets, mates, far_mate, "nearby", 0.25, 100.0, 1000.0).tolist() == [0.25, 1.0]
    out_of_range = {"b": np.array([1200.0, 0.0]), "c": np.array([0.0, 1100.0])}
    assert target_weights(me, targets, mates, out_of_range, "nearby", 0.25, 100.0, 1000.0).tolist() == [1.0, 1.0]
    assert target_weights(me, targets, mates, {}, "nearby", 0.25, 100.0, 1000.0).tolist() == [1.0, 1.0]


def obs(targets=(), robots=(), pose=(0.0, 0.0, 0.0), mates=None, mate_pos=None):
    return Observation(tick=0, time=0.0, pose=np.array(pose, float), targets=np.array(targets, float).reshape(-1, 2),
                       robots=np.array(robots, float).reshape(-1, 2), target_ring=np.full(16, 1000.0),
                       robot_ring=np.full(16, 1000.0), sensing_range=1000.0, max_speed=40.0, max_turn_rate=math.pi,
                       teammate_targets=mates or {}, teammate_positions=mate_pos or {})


PARAMS = {"do1": 250, "do2": 600, "dr1": 300, "dr2": 1000}


def test_acmommt_moves_towards_a_drifting_target():
    c = make_controller("a-cmommt", PARAMS)
    c.reset(np.random.default_rng(0), obs())
    a = c.act(obs(targets=[[0.0, 600.0]]))  # straight left of the heading, peak attraction
    assert a.turn_rate == pytest.approx(math.pi / 2)
    assert a.speed == pytest.approx(40.0)
    a = c.act(obs(targets=[[100.0, 0.0]]))  # too close: back away (turn round, no forward speed yet)
    assert abs(a.turn_rate) == pytest.approx(math.pi)


def test_acmommt_repelled_by_a_close_teammate():
    c = make_controller("a-cmommt", PARAMS)
    c.reset(np.random.default_rng(0), obs())
    a = c.act(obs(targets=[[250.0, 0.0]], robots=[[-100.0, 0.0]]))  # target at do1: only the repulsion acts
    assert a.turn_rate == pytest.approx(0.0) and a.speed == pytest.approx(40.0)


def test_weight_lowers_attraction_only_for_acmommt():
    # two targets at peak attraction, one up (+y) one down (-y, observed by a nearer teammate)
    o = obs(targets=[[0.0, 600.0], [0.0, -600.0]], mates={"b": np.array([[0.0, -610.0]])},
            mate_pos={"b": np.array([0.0, -700.0])})
    coop = make_controller("a-cmommt", PARAMS)
    local = make_controller("local", PARAMS)
    for c in (coop, local):
        c.reset(np.random.default_rng(0), o)
    fx, fy, _ = coop.forces(o)
    assert fy == pytest.approx(1.0 - SHARED_WEIGHT)  # the literal w_lk for the target a nearby robot sees
    fx, fy, _ = local.forces(o)
    assert fy == pytest.approx(0.0)
    assert coop.act(o).turn_rate > 0  # towards the uncovered target


def test_search_wanders_when_no_target():
    c = make_controller("a-cmommt", {**PARAMS, "search_turn_probability": 0.0})
    c.reset(np.random.default_rng(0), obs(pose=(0, 0, 1.0)))
    a = c.act(obs(pose=(0, 0, 1.0)))
    assert a.speed == pytest.approx(40.0) and a.turn_rate == pytest.approx(0.0)


def test_wall_turns_robot_inwards():
    c = make_controller("random", {"arena_radius": 5000.0, "heading_change_probability": 0.0})
    c.reset(np.random.default_rng(0), obs(pose=(4990.0, 0.0, 0.0)))
    a = c.act(obs(pose=(4990.0, 0.0, 0.0)))
    assert abs(a.turn_rate) > 1.0  # heading out of the arena: turn back


def test_random_changes_heading_with_given_probability():
    c = make_controller("random", {"heading_change_probability": 1.0})
    c.reset(np.random.default_rng(1), obs())
    turns = [c.act(obs()).turn_rate for _ in range(20)]
    assert len(set(round(t, 6) for t in turns)) > 10
    c = make_controller("random", {"heading_change_probability": 0.0})
    c.reset(np.random.default_rng(1), obs())
    assert all(c.act(obs()).turn_rate == 0.0 for _ in range(5))


def test_fixed_holds_position():
    c = make_controller("fixed", {})
    c.reset(np.random.default_rng(0), obs())
    a = c.act(obs(targets=[[0.0, 600.0]]))
    assert (a.speed, a.turn_rate) == (0.0, 0.0)


def test_unknown_controller_and_parameter_are_named():
    with pytest.raises(ValueError, match="'nope'"):
        make_controller("nope", {})
    with pytest.raises(ValueError, match="'do9'"):
        make_controller("a-cmommt", {"do9": 1})
    with pytest.raises(ValueError, match="weight_rule"):
        make_controller("a-cmommt", {"weight_rule": "max"})
    with pytest.raises(ValueError, match="'x'"):
        make_controller("fixed", {"x": 1})


def test_register_controller():
    register_controller("test-still", lambda params, policy: FixedController(params))
    assert isinstance(make_controller("test-still", {}), FixedController)


def test_steer_slows_when_facing_away():
    a = steer(-1.0, 0.0, 0.0, 40.0, math.pi / 4, 40.0)
    assert abs(a.turn_rate) == pytest.approx(math.pi / 4) and a.speed == 0.0
    assert steer(0.0, 0.0, 0.0, 40.0, 1.0, 40.0).speed == 0.0
    assert steer(0.1, 0.0, 0.0, 40.0, 1.0, 40.0).speed == pytest.approx(4.0)  # goal = size x force


def test_covered_targets_release_the_robot_to_search():
    # the only target in view is observed by a nearer teammate: A-CMOMMT adds a search pull, Local does not
    o = obs(targets=[[250.0, 0.0]], pose=(0.0, 0.0, math.pi / 2), mates={"b": np.array([[250.0, 0.0]])},
            mate_pos={"b": np.array([300.0, 0.0])})
    coop = make_controller("a-cmommt", {**PARAMS, "search_turn_probability": 0.0, "covered_search": 1.0,
                                        "shared_weight": 0.25})
    local = make_controller("local", {**PARAMS, "search_turn_probability": 0.0, "covered_search": 1.0})
    for c in (coop, local):
        c.reset(np.random.default_rng(0), o)
    assert coop.act(o).speed == pytest.approx(40.0 * 0.75)  # pull (1 - 0.25) along the wander heading
    assert local.act(o).speed == pytest.approx(0.0)  # target at do1: no force
    off = make_controller("a-cmommt", {**PARAMS, "covered_search": 0.0})
    off.reset(np.random.default_rng(0), o)
    assert off.act(o).speed == pytest.approx(0.0)
    default = make_controller("a-cmommt", PARAMS)  # the option is off by default
    default.reset(np.random.default_rng(0), o)
    assert default.act(o).speed == pytest.approx(0.0)


# --- the default A-CMOMMT is the literal formula; every option is off until named ---
def literal_resultant(o, do=(250.0, 600.0, 1000.0), dr=(300.0, 1000.0), w_low=SHARED_WEIGHT):
    """sum_k w_lk f_lk + sum_i g_li by hand: w_lk lowered when a teammate within sensing range sees o_k."""
    pos = o.pose[:2]
    total = np.zeros(2)
    for off in o.targets:
        d = np.hypot(*off)
        w = 1.0
        for rid, seen in o.teammate_targets.items():
            mate = o.teammate_positions.get(rid)
            if mate is not None and np.hypot(*(mate - pos)) <= o.sensing_range and \
                    (np.hypot(*(seen - (pos + off)).T) <= 300.0).any():
                w = w_low
        total += w * float(target_attraction(d, *do)) * off / d
    for off in o.robots:
        d = np.hypot(*off)
        total += float(robot_repulsion(d, *dr)) * off / d
    return total


# one target seen by a teammate 800 away (nearby) and nearer to it than me: the literal rule
# lowers it, and so does closer; a second target only a teammate 1500 away (not nearby) sees
HAND = dict(targets=[[0.0, 500.0], [450.0, 0.0]], robots=[[-350.0, 0.0]],
            mates={"near": np.array([[0.0, 520.0]]), "far": np.array([[455.0, 0.0]])},
            mate_pos={"near": np.array([0.0, 800.0]), "far": np.array([1500.0, 0.0])})


def test_default_acmommt_is_the_literal_formula_on_a_hand_case():
    o = obs(**HAND)
    c = make_controller("a-cmommt", PARAMS)
    c.reset(np.random.default_rng(0), o)
    fx, fy, tracking = c.forces(o)
    want = literal_resultant(o)
    assert (fx, fy) == pytest.approx(tuple(want)) and tracking
    assert c.params["weight_rule"] == "nearby" and c.params["covered_search"] == 0.0
    assert c.params["predictive_range"] == 0.0
    a = c.act(o)
    ref = steer(*want, 0.0, 40.0, math.pi, c.params["robot_size"])
    assert (a.speed, a.turn_rate) == pytest.approx((ref.speed, ref.turn_rate))


def test_local_is_the_unweighted_formula():
    o = obs(**HAND)
    c = make_controller("local", PARAMS)
    c.reset(np.random.default_rng(0), o)
    assert c.forces(o)[:2] == pytest.approx(tuple(literal_resultant(o, w_low=1.0)))


@pytest.mark.parametrize("option", [
    {"weight_rule": "shared"},  # the far teammate counts too
    {"weight_rule": "count", "shared_weight": 0.25},
    {"covered_search": 1.0},
    {"predictive_range": 1500.0},
])
def test_each_named_option_changes_the_action_on_a_case_built_for_it(option):
    if "covered_search" in option:  # the only target in view is covered by a nearby teammate
        case = dict(targets=[[250.0, 0.0]], pose=(0.0, 0.0, math.pi / 2), mates={"b": np.array([[250.0, 0.0]])},
                    mate_pos={"b": np.array([300.0, 0.0])})
    elif "predictive_range" in option:  # a teammate reports a target beyond my range
        case = dict(targets=[[0.0, 600.0]], mates={"b": np.array([[1300.0, 0.0]])},
                    mate_pos={"b": np.array([1400.0, 0.0])})
    elif option.get("weight_rule") == "count":  # two nearby teammates see the same target
        case = dict(targets=[[0.0, 600.0], [600.0, 0.0]], mates={"b": np.array([[0.0, 600.0]]),
                                                                 "c": np.array([[0.0, 610.0]])},
                    mate_pos={"b": np.array([0.0, 900.0]), "c": np.array([100.0, 900.0])})
    else:
        case = HAND
    o = obs(**case)
    base = make_controller("a-cmommt", {**PARAMS, "search_turn_probability": 0.0})
    on = make_controller("a-cmommt", {**PARAMS, "search_turn_probability": 0.0, **option})
    for c in (base, on):
        c.reset(np.random.default_rng(0), o)
    a, b = base.act(o), on.act(o)
    assert (a.speed, a.turn_rate) != pytest.approx((b.speed, b.turn_rate))


def test_closer_option_changes_the_action():
    # a nearby teammate sees my target but is farther from it than I am: literal lowers w, closer does not
    o = obs(targets=[[0.0, 600.0], [600.0, 0.0]], mates={"b": np.array([[0.0, 600.0]])},
            mate_pos={"b": np.array([0.0, -300.0])})
    base = make_controller("a-cmommt", PARAMS)
    closer = make_controller("a-cmommt", {**PARAMS, "weight_rule": "closer"})
    for c in (base, closer):
        c.reset(np.random.default_rng(0), o)
    assert base.act(o).turn_rate != pytest.approx(closer.act(o).turn_rate)


# --- local-blind: Figure 5's robot-unaware centre-of-gravity policy ---
def test_local_blind_heads_for_the_centre_of_gravity():
    c = make_controller("local-blind", {})
    o = obs(targets=[[0.0, 600.0], [0.0, 200.0]])  # centre of gravity (0, 400), to the left
    c.reset(np.random.default_rng(0), o)
    a = c.act(o)
    assert a.turn_rate == pytest.approx(math.pi / 2) and a.speed == pytest.approx(40.0)
    near = obs(targets=[[10.0, 0.0]])  # goal = the centre of gravity: slow down on it
    assert c.act(near).speed == pytest.approx(10.0)


def test_local_blind_is_unaffected_by_teammates():
    rng = np.random.default_rng(7)
    for _ in range(50):
        t = rng.uniform(-700, 700, (int(rng.integers(0, 4)), 2))
        pose = (*rng.uniform(-4900, 4900, 2), rng.uniform(-3, 3))
        alone = obs(targets=t, pose=pose)
        crowded = obs(targets=t, pose=pose, robots=rng.uniform(-900, 900, (3, 2)),
                      mates={"b": rng.uniform(-900, 900, (2, 2))}, mate_pos={"b": rng.uniform(-900, 900, 2)})
        crowded.robot_ring = np.full(16, 200.0)
        a, b = make_controller("local-blind", {"arena_radius": 5000.0}), make_controller("local-blind", {"arena_radius": 5000.0})
        a.reset(np.random.default_rng(1), alone)
        b.reset(np.random.default_rng(1), crowded)
        for _ in range(3):
            x, y = a.act(alone), b.act(crowded)
            assert (x.speed, x.turn_rate) == (y.speed, y.turn_rate)


def test_local_is_affected_by_teammates_unlike_local_blind():
    # the ablation: the robot-aware Local does react to the same teammate
    alone, crowded = obs(targets=[[0.0, 600.0]]), obs(targets=[[0.0, 600.0]], robots=[[0.0, 350.0]])
    c = make_controller("local", PARAMS)
    c.reset(np.random.default_rng(0), alone)
    assert c.act(alone).speed != pytest.approx(c.act(crowded).speed)
