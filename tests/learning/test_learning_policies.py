"""Policy files, determinism, controller conformance and a tiny training run."""

import math

import numpy as np
import pytest

from robot_agent.controllers import Action, Observation, make_controller
from robot_agent.learning import (DEFAULT_POLICIES, POLICY_DIR, LazyQController, PolicyError, VqqlConfig,
                                  VqqlController, explore_lazy_memory, load_policy, make_lazyq, make_vqql,
                                  save_policy, train_lazyq, train_vqql)
from robot_agent.learning._evaluate import RandomWalk, evaluate
from robot_agent.learning._features import ring_from_offsets

TINY = dict(trials=64, batch=16, samples=2000)


def random_observation(rng, max_turn_rate=math.pi):
    k, m = rng.integers(0, 6), rng.integers(0, 4)
    ang, rad = rng.uniform(-np.pi, np.pi, k + m), 1000 * np.sqrt(rng.random(k + m))
    off = np.stack([rad * np.cos(ang), rad * np.sin(ang)], -1)
    t, r = off[:k], off[k:]
    return Observation(tick=0, time=0.0, pose=np.array([*rng.uniform(-5000, 5000, 2), rng.uniform(-7, 7)]),
                       targets=t, robots=r, target_ring=ring_from_offsets(t, np.ones(k, bool), 1000.0),
                       robot_ring=ring_from_offsets(r, np.ones(m, bool), 1000.0), sensing_range=1000.0,
                       max_speed=40.0, max_turn_rate=max_turn_rate)


def test_save_load_round_trip_and_errors(tmp_path):
    f = save_policy(tmp_path / "p.npz", "vqql", {"attributes": 2}, codebook=np.eye(2), q_values=np.ones((2, 8)))
    params, arrays = load_policy(f, "vqql")
    assert params == {"attributes": 2} and np.array_equal(arrays["codebook"], np.eye(2))
    with pytest.raises(PolicyError, match="expected 'lazyq'"):
        load_policy(f, "lazyq")
    with pytest.raises(PolicyError, match="does not exist"):
        load_policy(tmp_path / "none.npz", "vqql")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(PolicyError, match="not a readable policy"):
        load_policy(tmp_path / "junk.npz", "vqql")


def test_training_is_deterministic_from_the_seed(tmp_path):
    a, b, c = (explore_lazy_memory(200, seed=s) for s in (5, 5, 6))
    assert np.array_equal(a.situations, b.situations) and np.array_equal(a.actions, b.actions)
    assert not np.array_equal(a.situations, c.situations)
    cfg = VqqlConfig.experiment(1, **TINY)
    train_vqql(tmp_path / "x.npz", cfg, seed=3, progress=None)
    train_vqql(tmp_path / "y.npz", cfg, seed=3, progress=None)
    _, x = load_policy(tmp_path / "x.npz", "vqql")
    _, y = load_policy(tmp_path / "y.npz", "vqql")
    assert np.array_equal(x["codebook"], y["codebook"]) and np.array_equal(x["q_values"], y["q_values"])


def test_lazyq_policy_file_round_trip_drives_the_same_choices(tmp_path):
    train_lazyq(tmp_path / "l.npz", memory_size=150, seed=2, neighbours=4, runs=1, run_ticks=None, event_share=None,
                progress=None)
    c = make_lazyq({}, str(tmp_path / "l.npz"))
    assert c.policy.neighbours == 4 and c.policy.memory.size == 150
    memory = explore_lazy_memory(150, seed=2)
    assert np.allclose(c.policy.memory.situations, memory.situations, atol=1e-6)
    assert np.array_equal(c.policy.memory.utilities, memory.utilities)
    assert c.policy.memory.returns is not None and c.policy.utility == "reinforcement"


@pytest.mark.parametrize("name", ["lazyq", "vqql"])
def test_controllers_conform_on_random_observations(name):
    rng = np.random.default_rng(11)
    c = make_controller(name, {}, "")  # through the registry, with the shipped default policy
    assert c.name == name
    c.reset(np.random.default_rng(0), random_observation(rng))
    for _ in range(300):
        obs = random_observation(rng, max_turn_rate=float(rng.choice([math.pi, 0.3])))
        a = c.act(obs)
        assert isinstance(a, Action) and math.isfinite(a.speed) and math.isfinite(a.turn_rate)
        assert 0.0 <= a.speed <= obs.max_speed and abs(a.turn_rate) <= obs.max_turn_rate + 1e-12


def test_shipped_policies_load_and_are_small():
    for kind, path in DEFAULT_POLICIES.items():
        assert path.is_file() and path.stat().st_size < 1_000_000
    assert isinstance(make_lazyq({}, ""), LazyQController)
    v = make_vqql({}, "")
    assert isinstance(v, VqqlController) and v.attributes == 2 and len(v.codebook) == 16
    six = make_vqql({"attributes": 6}, "")  # the shipped experiment-2 policy
    assert six.attributes == 6 and len(six.codebook) == 2048
    for f in POLICY_DIR.glob("*.npz"):
        assert f.stat().st_size < 1_000_000, f


def test_bad_parameters_name_the_field():
    with pytest.raises(ValueError, match="blind"):
        make_vqql({"blind": "run"}, "")
    with pytest.raises(ValueError, match="attributes"):
        make_vqql({"attributes": 6}, str(DEFAULT_POLICIES["vqql"]))


def test_vqql_macro_action_lasts_until_the_state_changes():
    codebook = np.array([[1000.0, 1000.0], [500.0, 0.0], [-500.0, 0.0]])
    q = np.zeros((3, 8))
    q[1, 2] = 1.0  # state 1 (target to the east): go East
    q[2, 6] = 1.0  # state 2 (target to the west): go West
    c = VqqlController(codebook, q, attributes=2)
    rng = np.random.default_rng(0)

    def obs(target):
        t = np.array([target]) if target is not None else np.zeros((0, 2))
        return Observation(0, 0.0, np.array([0.0, 0.0, np.pi / 2]), t, np.zeros((0, 2)), np.full(16, 1000.0),
                           np.full(16, 1000.0), 1000.0, 40.0, math.pi)

    c.reset(rng, obs(None))
    a = c.act(obs([400.0, 10.0]))
    assert a.speed == 40.0 and a.turn_rate == pytest.approx(-np.pi / 2)  # heading north -> turn to east
    c.q_values[1] = 0.0  # the greedy choice is made on entering a state, not every tick
    assert c.act(obs([420.0, 10.0])).turn_rate == pytest.approx(-np.pi / 2)
    assert c.act(obs([-400.0, 0.0])).turn_rate == pytest.approx(np.pi / 2)  # new state: go West
    assert c.act(obs(None)) == Action(0.0, 0.0)  # blind: stays, as in the paper


def test_tiny_vqql_training_beats_a_random_walk(tmp_path):
    cfg = VqqlConfig.experiment(1, trials=256, batch=32, samples=4000)
    train_vqql(tmp_path / "v.npz", cfg, seed=1, progress=None)
    seeds = (101, 102)
    learned = [evaluate(lambda: make_vqql({}, str(tmp_path / "v.npz")), s, ticks=300) for s in seeds]
    reference = [evaluate(RandomWalk, s, ticks=300) for s in seeds]
    assert np.mean(learned) > np.mean(reference) + 0.05, (learned, reference)


def test_pooled_exploration_keeps_the_gains_and_losses():
    literal = explore_lazy_memory(300, seed=4)
    pooled = explore_lazy_memory(300, seed=4, runs=8, event_share=0.25)
    assert literal.size == pooled.size == 300
    n = pooled.counts()
    assert n["gains"] + n["losses"] > 2 * (literal.counts()["gains"] + literal.counts()["losses"])
    assert n["gains"] <= 75 and n["losses"] <= 75
    with pytest.raises(ValueError, match="event_share"):
        explore_lazy_memory(100, event_share=0.9)


def _lazy_obs(pose, targets):
    t = np.asarray(targets, float).reshape(-1, 2)
    return Observation(0, 0.0, np.asarray(pose, float), t, np.zeros((0, 2)),
                       ring_from_offsets(t, np.ones(len(t), bool), 1000.0), np.full(16, 1000.0), 1000.0, 40.0,
                       math.pi)


def test_lazyq_wanders_with_no_target_in_view_and_turns_back_at_the_wall():
    c = make_lazyq({"arena_radius": 5000.0, "blind": "wander"}, "")  # the named option
    c.reset(np.random.default_rng(0), _lazy_obs([0, 0, 0.0], []))
    a = c.act(_lazy_obs([0, 0, 0.0], []))
    assert a.speed == 40.0 and c.last_memory_index == -1  # the memory is not probed
    c._wander_heading = 0.0  # heading straight out of the arena from near its edge
    a = c.act(_lazy_obs([4900.0, 0.0, 0.0], []))
    assert abs(a.turn_rate) > math.pi / 2 - 1e-9  # turned back inwards
    c.act(_lazy_obs([0, 0, 0.0], [[500.0, 0.0]]))
    assert c.last_memory_index >= 0  # a target in view: the pessimistic choice
    literal = make_lazyq({}, "")  # the default probes the memory, as the algorithm read literally does
    assert literal.blind == "memory"
    literal.reset(np.random.default_rng(0), _lazy_obs([0, 0, 0.0], []))
    literal.act(_lazy_obs([0, 0, 0.0], []))
    assert literal.last_memory_index >= 0
    with pytest.raises(ValueError, match="blind"):
        make_lazyq({"blind": "stay"}, "")


def test_small_lazyq_memory_beats_a_random_walk(tmp_path):
    train_lazyq(tmp_path / "l.npz", memory_size=400, seed=1, neighbours=16, runs=12, run_ticks=900,
                event_share=0.25, progress=None)
    seeds = (201, 202, 203)
    options = {"arena_radius": 5000.0, "blind": "wander", "tie_break": "mean"}  # the named options it needs
    learned = [evaluate(lambda: make_lazyq(options, str(tmp_path / "l.npz")), s, ticks=300) for s in seeds]
    reference = [evaluate(RandomWalk, s, ticks=300) for s in seeds]
    assert np.mean(learned) > np.mean(reference) + 0.05, (learned, reference)


def test_a_file_that_is_no_npz_says_so_in_one_line_without_numpys_pickle_advice(tmp_path):
    (tmp_path / "bad.npz").write_bytes(b"not a zip at all")
    with pytest.raises(PolicyError) as e:
        load_policy(tmp_path / "bad.npz", "vqql")
    assert "not a whole .npz file" in str(e.value) and "pickle" not in str(e.value)


def test_lazyq_pair_ticks_holds_each_chosen_speed_for_that_many_ticks_without_turning():
    c = make_lazyq({"pair_ticks": 3}, "")  # one memory pair covers 3 ticks (the option beyond the seed)
    obs = _lazy_obs([0, 0, 0.0], [[500.0, 0.0]])
    c.reset(np.random.default_rng(0), obs)
    first = c.act(obs)
    probed = c.last_memory_index
    held = [c.act(obs) for _ in range(2)]
    assert all(a.speed == first.speed and a.turn_rate == 0.0 for a in held)
    assert c.last_memory_index == probed  # not probed again inside the pair's ticks
    c.act(obs)
    assert c.last_memory_index >= 0 and make_lazyq({}, "").pair_ticks == 1  # default: a pair per tick
    with pytest.raises(ValueError, match="pair_ticks"):
        make_lazyq({"pair_ticks": 0}, "")
