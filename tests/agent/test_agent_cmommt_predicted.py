"""Predictive range: a target several teammates broadcast pulls once, and the teammates'
order in the observation does not change the command."""

import math

import numpy as np
import pytest

from robot_agent.controllers import Observation, make_controller

PARAMS = {"do1": 250, "do2": 600, "dr1": 300, "dr2": 1000, "predictive_range": 2000.0, "match_radius": 50.0}


def obs(mates):
    return Observation(tick=0, time=0.0, pose=np.zeros(3), targets=np.zeros((0, 2)), robots=np.zeros((0, 2)),
                       target_ring=np.full(16, 1000.0), robot_ring=np.full(16, 1000.0), sensing_range=1000.0,
                       max_speed=40.0, max_turn_rate=math.pi, teammate_targets=mates, teammate_positions={})


def controller():
    c = make_controller("local", PARAMS)
    c.reset(np.random.default_rng(0), obs({}))
    return c


def test_a_target_reported_by_three_teammates_is_predicted_once():
    c = controller()
    same = {rid: np.array([[1500.0 + dx, 0.0]]) for rid, dx in (("b", 0.0), ("c", 10.0), ("d", -20.0))}
    other = {"e": np.array([[0.0, 1500.0]])}
    predicted = c._predicted(0.0, 0.0, obs({**same, **other}).teammate_lists()[0], 1000.0, 2000.0)
    assert len(predicted) == 2
    fx, fy, _ = c.forces(obs({**same, **other}))
    assert fx == pytest.approx(fy)  # both targets pull alike: the thrice-reported one is not over-weighted


def test_targets_further_apart_than_the_match_radius_both_stay():
    c = controller()
    mates = {"b": np.array([[1500.0, 0.0]]), "c": np.array([[1500.0, 100.0]])}
    assert len(c._predicted(0.0, 0.0, obs(mates).teammate_lists()[0], 1000.0, 2000.0)) == 2


def test_teammate_order_does_not_change_the_forces():
    mates = {"b": np.array([[1500.0, 0.0]]), "c": np.array([[1510.0, 30.0]]), "a": np.array([[-1200.0, 900.0]])}
    reordered = dict(reversed(list(mates.items())))
    assert controller().forces(obs(mates)) == controller().forces(obs(reordered))


def test_a_sensing_range_of_zero_attracts_to_nothing_instead_of_raising():
    """do3 defaults to the sensing range; a blinded body (degrade sensing_range 0) or a driver
    that says 0 makes the force profile degenerate. The controller used to raise, so the robot
    sent no command that tick (make chaos's long fuzzing drew it)."""
    c = make_controller("a-cmommt", {})
    blind = Observation(tick=0, time=0.0, pose=np.zeros(3), targets=np.array([[0.0, 0.0]]), robots=np.zeros((0, 2)),
                        target_ring=np.zeros(16), robot_ring=np.zeros(16), sensing_range=0.0, max_speed=40.0,
                        max_turn_rate=math.pi, teammate_targets={}, teammate_positions={})
    c.reset(np.random.default_rng(0), blind)
    assert c.forces(blind) == (0.0, 0.0, False)
    c.act(blind)  # a command, not an exception
