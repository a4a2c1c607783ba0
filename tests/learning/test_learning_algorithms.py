"""The pure learning algorithms against hand-made inputs."""

import numpy as np
import pytest

from robot_agent.learning import (LazyMemory, PessimisticPolicy, QTable, design_codebook, lloyd, nearest_code,
                                  nearest_indices, situation, transition_utility, vq_features)


def clusters(rng, centres, per=200, spread=0.05):
    return np.concatenate([c + spread * rng.standard_normal((per, len(c))) for c in centres])


def test_gla_finds_four_synthetic_clusters():
    rng = np.random.default_rng(1)
    centres = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    data = clusters(rng, centres)
    result = design_codebook(data, 4)
    found = result.codebook[np.lexsort((result.codebook[:, 1], result.codebook[:, 0]))]
    assert np.allclose(found, centres[np.lexsort((centres[:, 1], centres[:, 0]))], atol=0.05)
    assert result.distortion < 0.01  # about 2 * spread^2
    assert [lv for lv, _ in result.history] == [1, 2, 4]
    # distortion never grows as the codebook grows
    d = [x for _, x in result.history]
    assert all(a >= b - 1e-12 for a, b in zip(d, d[1:]))


def test_gla_levels_not_a_power_of_two_and_bad_input():
    rng = np.random.default_rng(2)
    data = clusters(rng, np.array([[0.0], [5.0], [9.0]]), per=50)
    assert design_codebook(data, 3).codebook.shape == (3, 1)
    with pytest.raises(ValueError, match="levels"):
        design_codebook(data, 0)
    with pytest.raises(ValueError, match="levels"):
        design_codebook(data[:2], 3)


def test_lloyd_fills_an_empty_cell_by_splitting_the_worst_one():
    data = np.array([[0.0], [0.1], [10.0], [10.1]])
    # the code vector at 100 attracts no data: it must be replaced, not left empty
    codebook, distortion, _ = lloyd(data, np.array([[5.0], [100.0]]), epsilon=0.01)
    index, _ = nearest_code(codebook, data)
    assert set(index.tolist()) == {0, 1}
    assert distortion < 0.01


def test_nearest_code_matches_brute_force():
    rng = np.random.default_rng(3)
    cb, x = rng.standard_normal((37, 6)), rng.standard_normal((5000, 6))
    idx, d2 = nearest_code(cb, x)
    brute = ((x[:, None, :] - cb[None]) ** 2).sum(-1)
    assert np.array_equal(idx, brute.argmin(1))
    assert np.allclose(d2, brute.min(1))


def test_q_update_against_hand_computation():
    q = QTable(3, 2, alpha=0.05, gamma=0.6)
    q.values[1] = [2.0, 4.0]
    # (1 - 0.05) * 0 + 0.05 * (1 + 0.6 * 4) = 0.17
    assert q.update(0, 1, 1.0, 1) == pytest.approx(0.17)
    # terminal: 0.95 * 0.17 + 0.05 * 3 = 0.3115
    assert q.update(0, 1, 3.0, None) == pytest.approx(0.3115)
    assert q.visits[0, 1] == 2 and q.greedy(0) == 1
    with pytest.raises(ValueError, match="alpha"):
        QTable(2, 2, alpha=0.0)


def test_epsilon_greedy_explores_and_exploits():
    q = QTable(1, 4)
    q.values[0] = [0, 0, 5, 0]
    rng = np.random.default_rng(0)
    picks = [q.epsilon_greedy(0, 0.2, rng) for _ in range(2000)]
    share = np.mean(np.array(picks) == 2)
    assert 0.8 < share < 0.9  # 0.8 greedy + 0.2 / 4 random


def test_transition_utility_signs():
    assert transition_utility([0, 2, 2, 3], [1, 1, 2, 0]).tolist() == [1, -1, 0, -1]


def test_nearest_matcher_has_no_maximum_distance_and_breaks_ties():
    memory = np.array([[0.0, 0.0], [1.0, 0.0], [100.0, 100.0], [0.0, 0.0]])
    assert nearest_indices(memory, np.array([1000.0, 1000.0]), 1).tolist() == [2]  # far, still matched
    assert nearest_indices(memory, np.array([0.0, 0.0]), 2).tolist() == [0, 3]
    assert nearest_indices(memory, np.array([0.9, 0.0]), 3).tolist() == [1, 0, 3]
    picks = {tuple(nearest_indices(memory, np.zeros(2), 1, np.random.default_rng(s)).tolist()) for s in range(20)}
    assert picks == {(0,), (3,)}  # rows tied at the cut are drawn at random with a generator


def test_pessimistic_algorithm_picks_the_action_with_the_best_lower_bound():
    # 1-D situations. From s=0 two recorded actions: a=7 led to s=1 (a region where
    # a loss was also seen: LB = -1), a=5 led to s=3 (a region of gains and no change: LB = 0).
    situations = np.array([[0.0], [1.0], [1.1], [0.05], [3.0], [3.1], [3.05]])
    actions = np.array([7, 1, 2, 5, 1, 1])
    observed = np.array([1, 2, 1, 1, 2, 2, 2])  # U(1..6) = +1, -1, 0, +1, 0, 0
    memory = LazyMemory.from_run(situations, actions, observed)
    assert memory.utilities.tolist() == [1, -1, 0, 1, 0, 0]
    policy = PessimisticPolicy(memory, neighbours=2)
    # followers of sources 0 and 3 are s(1)=1.0 and s(4)=3.0
    assert policy.lower_bound[0] == -1  # neighbours of 1.0: s(1)=+1 and s(2)=-1
    assert policy.lower_bound[3] == 0  # neighbours of 3.0: s(4)=+1 and s(6)=0 -> min 0
    action, k = policy.choose(np.array([0.01]))
    assert (action, k) == (5, 3)


def test_situation_is_body_frame_and_normalised():
    ring = np.full(16, 1000.0)
    ring[4] = 250.0  # a target at 90 degrees world frame
    empty = np.full(16, 1000.0)
    s = situation(ring, empty, np.pi / 2, 1000.0)  # facing it: it is straight ahead
    assert s.shape == (32,) and s[0] == pytest.approx(0.75) and s[1:].sum() == 0


def test_vq_features_masks_and_picks():
    t = np.array([[100.0, 0.0], [0.0, -500.0], [900.0, 900.0]])
    vis = np.array([True, True, False])
    r = np.zeros((0, 2))
    assert vq_features(t, vis, r, np.zeros(0, bool), 1000.0, 2).tolist() == [0.0, -500.0]
    six = vq_features(t, vis, r, np.zeros(0, bool), 1000.0, 6)
    assert six.tolist() == [100.0, 0.0, 0.0, -500.0, 1000.0, 1000.0]
    assert vq_features(t, np.zeros(3, bool), r, np.zeros(0, bool), 1000.0, 2).tolist() == [1000.0, 1000.0]
    with pytest.raises(ValueError, match="attributes"):
        vq_features(t, vis, r, np.zeros(0, bool), 1000.0, 3)


def test_lower_bound_takes_every_situation_tied_at_the_nth_distance():
    # Five identical "empty" followers, one of them reached by a loss: whichever n of
    # them would come first, the pessimistic bound of each must see the loss.
    followers = np.zeros((6, 1))
    followers[5] = 1.0
    utilities = np.array([0.0, 0.0, 0.0, 0.0, -1.0, 1.0])
    memory = LazyMemory(np.arange(6.0)[:, None], np.arange(6), followers, utilities)
    policy = PessimisticPolicy(memory, neighbours=2)
    assert policy.lower_bound[:5].tolist() == [-1.0] * 5
    assert policy.lower_bound[5] == -1.0  # n=2 nearest of 1.0: itself (+1) and the tied zeros
    assert PessimisticPolicy(memory, neighbours=1).lower_bound[5] == 1.0


def test_lazy_memory_pools_runs_and_checks_shapes():
    a = LazyMemory.from_run(np.array([[0.0], [1.0], [2.0]]), np.array([3, 4]), np.array([0, 1, 1]))
    b = LazyMemory.from_run(np.array([[5.0], [6.0]]), np.array([9]), np.array([2, 1]))
    both = LazyMemory.concatenate([a, b])
    # no pair crosses from the end of one run to the start of the next
    assert both.followers[:, 0].tolist() == [1.0, 2.0, 6.0] and both.utilities.tolist() == [1, 0, -1]
    assert both.take([2]).actions.tolist() == [9] and both.counts() == {"gains": 1, "losses": 1, "unchanged": 1}
    with pytest.raises(ValueError, match="followers"):
        LazyMemory(np.zeros((2, 1)), [0, 0], np.zeros((3, 1)), [0, 0])
    with pytest.raises(ValueError, match="utilities"):
        LazyMemory(np.zeros((2, 1)), [0, 0], np.zeros((2, 1)), [0, 2])


def test_discounted_returns_run_backwards_within_one_run():
    m = LazyMemory.from_run(np.zeros((4, 1)), np.zeros(3, int), np.array([0, 1, 1, 0]), discount=0.5)
    assert m.utilities.tolist() == [1, 0, -1]
    assert m.returns.tolist() == [1 + 0.5 * 0 + 0.25 * -1, 0 + 0.5 * -1, -1]
    policy = PessimisticPolicy(m, neighbours=1, utility="return")
    assert policy.lower_bound.tolist() == [-1.0] * 3  # identical followers: the worst return of all of them
    with pytest.raises(ValueError, match="utility"):
        PessimisticPolicy(LazyMemory.from_run(np.zeros((2, 1)), [0], [0, 0]), utility="return")
