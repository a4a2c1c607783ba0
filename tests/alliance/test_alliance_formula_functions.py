"""Each of the seed's formulas (section 3.1.3) as robot_agent.alliance.formulas computes it, on plain
numbers worked out by hand from the paper's equations."""

import math

import pytest

from robot_agent.alliance import formulas as f


def test_task_time_is_mean_plus_population_std():
    assert f.task_time([3.0]) == 3.0  # one trial: std 0
    assert f.task_time([4.0, 6.0]) == 6.0  # 5 + 1
    assert f.task_time([1.0, 2.0, 3.0, 4.0]) == pytest.approx(2.5 + math.sqrt(1.25))


def test_sensory_feedback_and_activity_suppression():
    assert f.sensory_feedback({"x": True}, "x") == 1
    assert f.sensory_feedback({"x": False}, "x") == 0 and f.sensory_feedback({}, "x") == 0
    assert f.activity_suppression("x", "y") == 0  # another set is active
    assert f.activity_suppression("x", "x") == 1 and f.activity_suppression("x", None) == 1


def test_learning_impatience_and_impatience_reset():
    assert f.learning_impatience(True) == 0 and f.learning_impatience(False) == 1
    assert f.impatience_reset(True) == 0 and f.impatience_reset(False) == 1


def test_boredom_accrues_while_idle_and_resets_while_active():
    assert f.boredom(0.5, 0.2, 2.0, any_active=False) == pytest.approx(0.9)
    assert f.boredom(0.5, 0.2, 2.0, any_active=True) == 0.0


@pytest.mark.parametrize("own, others_min, performed, no_knowledge, expected", [
    (5.0, 6.0, False, False, 1),  # the least task time
    (5.0, 5.0, False, False, 1),  # a tie counts as the minimum
    (5.0, None, False, False, 1),  # no other robot able to do it
    (5.0, 4.0, False, False, 2),  # a teammate is quicker
    (5.0, 6.0, True, False, 2),  # a teammate performs it
    (5.0, 6.0, False, True, 2),  # no learned knowledge yet
])
def test_task_category(own, others_min, performed, no_knowledge, expected):
    assert f.task_category(own, others_min, performed, no_knowledge) == expected


@pytest.mark.parametrize("category, bored, performed, teammate_able, expected", [
    (2, False, False, True, 0),
    (2, True, False, True, 1),  # bored: ignores the others
    (1, False, False, True, 1),
    (2, False, True, True, 1),  # performed: impatience and acquiescence decide
    (2, False, False, False, 1),  # nobody else could do it
])
def test_learned_robot_influence(category, bored, performed, teammate_able, expected):
    assert f.learned_robot_influence(category, bored, performed, teammate_able) == expected


def test_scale_factor_and_delta_fast_by_category():
    scale = f.scale_factor(1.0, 10.0, high=9.0, low=3.0)
    assert scale == 1.5  # (10 - 1) / (9 - 3)
    assert f.delta_fast(1.0, 2, own=5.0, low=3.0, scale=scale, min_delay=1.0, max_delay=10.0) == 0.25  # 1 / (1 + 2 * 1.5)
    assert f.delta_fast(1.0, 1, own=5.0, low=3.0, scale=scale, min_delay=1.0, max_delay=10.0) == pytest.approx(1 / 7)  # 1 / (10 - 3)
    assert f.scale_factor(1.0, 10.0, high=5.0, low=5.0) == 0.0  # all task times equal
    assert f.delta_fast(2.0, 2, 5.0, 5.0, 0.0, 1.0, 10.0) == 2.0 and f.delta_fast(2.0, 1, 5.0, 5.0, 0.0, 1.0, 10.0) == 0.2


def test_phi_delta_slow_and_impatience():
    assert f.phi("III", teammate_time=8.0, own=4.0) == 8.0
    assert f.phi("II", teammate_time=8.0, own=4.0) == 4.0 and f.phi("I", 8.0, 4.0) == 4.0
    assert f.delta_slow(1.0, 4.0) == 0.25
    assert f.delta_slow(1.0, 0.0) == pytest.approx(1e9)  # a zero phi is guarded, not a ZeroDivisionError
    assert f.impatience(0.5, [0.2, 0.1]) == 0.1  # min_k delta_slow
    assert f.impatience(0.5, []) == 0.5  # delta_fast: nobody's attempt is young enough


def test_psi_lambda_and_acquiescence():
    assert f.psi("II", own=5.0, teammate_times=[4.0, 3.0]) == 3.0
    assert f.psi("II", own=5.0, teammate_times=[]) == 5.0 and f.psi("III", 5.0, [3.0]) == 5.0
    assert f.give_up_time(3.0, 5.0) == 15.0 and f.give_up_time(0.0, 5.0) == math.inf
    assert f.acquiescence(6.0, psi_ij=5.0, lambda_ij=15.0, performed=True) == 0  # yields to the teammate
    assert f.acquiescence(6.0, psi_ij=5.0, lambda_ij=15.0, performed=False) == 1
    assert f.acquiescence(5.0, psi_ij=5.0, lambda_ij=15.0, performed=True) == 1  # "more than" psi
    assert f.acquiescence(16.0, psi_ij=5.0, lambda_ij=15.0, performed=False) == 0  # gives up


def test_random_increment_and_motivation_product():
    assert f.random_increment(2.0, 0.25, 0.5, 1.0) == 0.25  # theta * U * dt / period
    assert f.motivation(0.4, 0.1) == 0.5
    assert f.motivation(0.4, 0.1, 1, 1, 1, 1) == 0.5
    assert f.motivation(0.4, 0.1, 1, 0, 1) == 0.0  # any factor 0 zeroes it


def test_action_selection():
    assert f.action_selection([("a", 2, 3.0), ("b", 1, 4.0), ("c", 1, 6.0)]) == "c"  # category 1, longest first
    assert f.action_selection([("a", 2, 6.0), ("b", 2, 3.0)]) == "b"  # category 2, shortest first
    assert f.action_selection([("a", 2, 3.0), ("b", 2, 3.0)]) == "a"  # then the declared order
