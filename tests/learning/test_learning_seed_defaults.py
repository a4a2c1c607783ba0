"""The learners' defaults are the seed's; each addition is a named option that is off until asked for.

Covers the semi-Markov Q update on a hand case, the rule for unvisited VQQL
states, lazy Q's tie rule and blind case, the policy-file header and its
errors, and `swarm train` on a tiny run."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robot_agent.controllers import Observation, make_controller
from robot_agent.learning import (LazyMemory, PessimisticPolicy, PolicyError, QTable, VqqlConfig, VqqlController,
                                  load_policy, save_policy, train_lazyq)
from robot_agent.learning._policy import read_header
from robot_agent.learning._qlearning import smdp_target
from robot_agent.learning._train import learn_q

REPO = Path(__file__).resolve().parents[2]


def test_smdp_update_matches_a_hand_computed_case():
    q = QTable(3, 2, alpha=0.05, gamma=0.6)
    q.values[1] = [0.5, 2.0]
    q.values[0, 1] = 1.0
    # a macro-action that took 2.5 time units: Q = 0.95 * 1 + 0.05 * (0 + 0.6**2.5 * 2)
    got = q.update(0, 1, 0.0, 1, duration=2.5)
    assert got == pytest.approx(0.95 * 1.0 + 0.05 * (0.6 ** 2.5 * 2.0))
    assert got == pytest.approx(0.95 + 0.05 * 0.557710)  # 0.6**2.5 = 0.278855, by hand
    assert q.values[0, 1] == got and q.visits[0, 1] == 1
    # the end of a trial does not bootstrap; duration 1 is eq. 1 as printed
    assert q.update(2, 0, 3.0, None, duration=7.0) == pytest.approx(0.05 * 3.0)
    assert smdp_target(1.0, 0.6, 1.0, 2.0) == pytest.approx(1.0 + 0.6 * 2.0)
    with pytest.raises(ValueError, match="duration"):
        q.update(0, 0, 0.0, 1, duration=-1.0)


def test_macro_duration_is_the_time_it_took_by_default_and_one_with_the_option():
    cfg = VqqlConfig.experiment(1)
    assert cfg.update == "smdp" and cfg.macro_duration(25) == pytest.approx(2.5)  # 25 ticks of 0.1 s
    assert VqqlConfig.experiment(1, update="one-step").macro_duration(25) == 1.0
    with pytest.raises(ValueError, match="update"):
        VqqlConfig.experiment(1, update="two-step")


def test_learning_uses_the_duration(monkeypatch):
    seen = []
    original = QTable.update

    def spy(self, state, action, reward, next_state, duration=1.0):
        seen.append((next_state is None, duration))
        return original(self, state, action, reward, next_state, duration)

    monkeypatch.setattr(QTable, "update", spy)
    cfg = VqqlConfig.experiment(1, trials=4, batch=4, samples=500, levels=4, start_in_view=True)
    from robot_agent.learning._gla import design_codebook
    from robot_agent.learning._train import collect_vq_samples

    rng = np.random.default_rng(3)
    learn_q(cfg, design_codebook(collect_vq_samples(cfg, rng), 4).codebook, rng)
    bootstrapped = [d for end, d in seen if not end]
    assert bootstrapped and all(d > 0 for d in bootstrapped)
    assert any(d != 1.0 for d in bootstrapped)  # durations, not a constant 1
    assert all(abs(d * 10 - round(d * 10)) < 1e-9 for d in bootstrapped)  # whole ticks of 0.1 s


def _obs(target):
    t = np.array([target]) if target is not None else np.zeros((0, 2))
    return Observation(0, 0.0, np.array([0.0, 0.0, 0.0]), t, np.zeros((0, 2)), np.full(16, 1000.0),
                       np.full(16, 1000.0), 1000.0, 40.0, math.pi)


def test_unvisited_states_are_not_a_silent_go_north():
    codebook = np.array([[500.0, 0.0], [-500.0, 0.0]])
    q = np.zeros((2, 8))
    q[0, 2] = 1.0  # the visited state: go East
    visits = np.zeros((2, 8), dtype=int)
    visits[0, 2] = 5  # state 1 (target to the west) was never visited
    picks = set()
    for seed in range(40):
        c = VqqlController(codebook, q, 2, visits=visits)
        c.reset(np.random.default_rng(seed), _obs(None))
        c.act(_obs([-400.0, 0.0]))
        picks.add(c._action)
    assert len(picks) > 4  # default "random": a uniformly random macro-action, as any tie
    first = VqqlController(codebook, q, 2, visits=visits, unvisited="first")
    first.reset(np.random.default_rng(0), _obs(None))
    first.act(_obs([-400.0, 0.0]))
    assert first._action == 0  # the old rule: "go North"
    nearest = VqqlController(codebook, q, 2, visits=visits, unvisited="nearest")
    nearest.reset(np.random.default_rng(0), _obs(None))
    nearest.act(_obs([-400.0, 0.0]))
    assert nearest._action == 2  # borrowed from the nearest visited state
    with pytest.raises(ValueError, match="unvisited"):
        VqqlController(codebook, q, 2, unvisited="north")


def test_lazy_tie_break_is_nearest_by_default_and_mean_by_option():
    # two sources near sit=0: k=0 at distance 0.1, k=1 at 0.2; both followers have LB 0,
    # but k=1's follower neighbourhood has the larger mean utility
    situations = np.array([[0.1], [0.2], [5.0], [5.2], [9.0]])
    followers = np.array([[5.0], [9.0], [5.1], [5.3], [9.1]])
    utilities = np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    memory = LazyMemory(situations, np.array([3, 7, 1, 1, 1]), followers, utilities)
    nearest = PessimisticPolicy(memory, neighbours=2)
    mean = PessimisticPolicy(memory, neighbours=2, tie_break="mean")
    assert nearest.lower_bound[0] == nearest.lower_bound[1] == 0.0
    assert nearest.mean_utility[1] > nearest.mean_utility[0]
    assert nearest.choose(np.array([0.0]))[0] == 3
    assert mean.choose(np.array([0.0]))[0] == 7
    with pytest.raises(ValueError, match="tie_break"):
        PessimisticPolicy(memory, tie_break="random")


def test_lazyq_defaults_are_the_seed_s(tmp_path):
    info = train_lazyq(tmp_path / "l.npz", memory_size=300, seed=1000, progress=None)
    assert info["runs"] == 1 and info["event_share"] is None and info["neighbours"] == 8
    header = read_header(tmp_path / "l.npz")
    assert header["kind"] == "lazyq" and header["seed"] == 1000 and "fixed targets" in header["scenario"]
    assert header["params"]["tie_break"] == "nearest" and header["params"]["targets"] == [15, 25]
    c = make_controller("lazyq", {}, str(tmp_path / "l.npz"))
    assert c.blind == "memory" and c.policy.tie_break == "nearest" and c.policy.utility == "reinforcement"
    assert c.policy.memory.size == 300
    with pytest.raises(ValueError, match="unknown parameter 'wander'"):
        make_controller("lazyq", {"wander": True}, str(tmp_path / "l.npz"))


def test_policy_file_errors_are_typed_and_clear(tmp_path):
    good = save_policy(tmp_path / "v.npz", "vqql", {"attributes": 2}, seed=1000, scenario="s",
                       codebook=np.zeros((4, 2)), q_values=np.zeros((4, 8)))
    assert read_header(good)["seed"] == 1000
    with pytest.raises(PolicyError, match="holds a 'vqql' policy, expected 'lazyq'"):
        load_policy(good, "lazyq")  # wrong method
    bad = save_policy(tmp_path / "a.npz", "vqql", {"attributes": 6}, codebook=np.zeros((4, 2)),
                      q_values=np.zeros((4, 8)))
    with pytest.raises(PolicyError, match="6 attributes but the codebook has shape"):
        load_policy(bad, "vqql")  # wrong attribute count
    rows = save_policy(tmp_path / "q.npz", "vqql", {"attributes": 2}, codebook=np.zeros((4, 2)),
                       q_values=np.zeros((3, 8)))
    with pytest.raises(PolicyError, match="q_values"):
        load_policy(rows, "vqql")
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: len(good.read_bytes()) // 2])
    with pytest.raises(PolicyError, match="truncated or corrupt"):
        load_policy(cut, "vqql")  # truncated
    memory = save_policy(tmp_path / "m.npz", "lazyq", {}, situations=np.zeros((5, 32)), actions=np.zeros(4),
                         followers=np.zeros((5, 32)), utilities=np.zeros(5))
    with pytest.raises(PolicyError, match="inconsistent shapes"):
        load_policy(memory, "lazyq")
    assert isinstance(PolicyError("x"), ValueError)
    with pytest.raises(PolicyError):
        make_controller("vqql", {}, str(cut))


def _swarm(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "deploy.cli", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)


def test_swarm_train_cli_on_a_tiny_run_and_its_errors(tmp_path):
    out = tmp_path / "v.npz"
    r = _swarm("train", "vqql", "--out", str(out), "--trials", "32", "--samples", "1000", "--levels", "8",
               "--seed", "1001", "--no-progress")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout.strip().splitlines()[-1])
    assert info["seed"] == 1001 and info["update"] == "smdp" and info["levels"] == 8
    header = read_header(out)
    assert header["kind"] == "vqql" and header["seed"] == 1001 and header["params"]["trials"] == 32
    assert "1 robot(s), 10 targets" in header["scenario"]
    lz = tmp_path / "l.npz"
    r = _swarm("train", "lazyq", "--out", str(lz), "--memory-size", "200", "--no-progress")
    assert r.returncode == 0, r.stderr
    assert read_header(lz)["params"]["memory_size"] == 200
    r = _swarm("train", "show", str(out))
    assert r.returncode == 0 and json.loads(r.stdout)["kind"] == "vqql"
    # python -m robot_agent.learning is the same CLI (one implementation), the older leading "train" too
    for module_args in (("show",), ("train", "show")):
        m = subprocess.run([sys.executable, "-m", "robot_agent.learning", *module_args, str(out)], cwd=REPO,
                           capture_output=True, text=True, timeout=60)
        assert m.returncode == 0 and m.stdout == r.stdout, m.stderr
    r = _swarm("train", "show", str(out), "--method", "lazyq")
    assert r.returncode == 2 and "expected 'lazyq'" in r.stderr
    cut = tmp_path / "cut.npz"
    cut.write_bytes(out.read_bytes()[:100])
    r = _swarm("train", "show", str(cut))
    assert r.returncode == 2 and "truncated or corrupt" in r.stderr
    r = _swarm("train", "lazyq", "--out", str(tmp_path / "x.npz"), "--targets", "25-15", "--no-progress")
    assert r.returncode == 2 and "--targets" in r.stderr and not (tmp_path / "x.npz").exists()
    r = _swarm("train", "vqql", "--out", str(tmp_path / "y.npz"), "--levels", "0", "--no-progress")
    assert r.returncode == 2 and "levels" in r.stderr and not (tmp_path / "y.npz").exists()


def test_swarm_sim_with_a_mismatched_policy_exits_2(tmp_path):
    lz = save_policy(tmp_path / "l.npz", "lazyq", {}, situations=np.zeros((5, 32)), actions=np.zeros(5),
                     followers=np.zeros((5, 32)), utilities=np.zeros(5))
    scenario = tmp_path / "s.toml"
    text = (REPO / "deploy" / "scenarios" / "cmommt-paper.toml").read_text()
    text = text.replace('controller = "a-cmommt"', f'controller = "vqql"\npolicy = "{lz}"')
    scenario.write_text(text)
    r = _swarm("sim", str(scenario), "--ticks", "5", "--no-progress", "--out", str(tmp_path / "run"))
    assert r.returncode == 2 and "bad policy file" in r.stderr and "expected 'vqql'" in r.stderr
