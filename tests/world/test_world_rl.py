"""world_service.rl: the CMOMMT world as a PettingZoo ParallelEnv. PettingZoo's own API
and seed tests, the seed's eq. 4 reward against the world's truth, terminations and
truncation, bad input, docs/rl.md's training example, and a policy that drives the
swarm's brains (deploy.sim.simulate) exactly as it drove the env."""

from __future__ import annotations

import re
import tomllib
import warnings

import msgspec
import numpy as np
import pytest

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test, parallel_seed_test  # noqa: E402

import swarm_bus  # noqa: E402
from tests.helpers import REPO  # noqa: E402
from world_service.rl import OBSERVATION_SIZE, CmommtParallelEnv, eq4_reward, observation_vector  # noqa: E402

SMALL = {"name": "rl-small", "ticks": 120, "seed": 1000,
         "world": {"kind": "cmommt", "arena_radius": 2000.0, "targets": 4},
         "robots": [{"name": "r", "count": 4, "controller": "random"}]}


def scenario(**extra) -> swarm_bus.Scenario:
    return swarm_bus.parse_scenario({**SMALL, **extra}, "test")


def paper_with_faults(faults) -> swarm_bus.Scenario:
    raw = tomllib.loads((REPO / "deploy" / "scenarios" / "cmommt-paper.toml").read_text())
    raw["faults"] = faults
    return swarm_bus.parse_scenario(raw, "test")


def test_pettingzoos_own_api_and_seed_tests_pass_without_a_warning():
    sc = paper_with_faults([{"at": 20, "kind": "kill", "target": "r3"}, {"at": 30, "kind": "stop", "target": "r1"},
                            {"at": 10, "kind": "loss", "target": "r0", "params": {"probability": 0.5}},
                            {"at": 5, "kind": "degrade", "target": "r2", "duration": 10, "params": {"max_speed": 5.0}}])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(CmommtParallelEnv(sc), num_cycles=200)
        parallel_seed_test(lambda: CmommtParallelEnv(scenario(), max_cycles=40))


def test_reward_is_eq4_of_the_worlds_truth_and_the_robots_sensors():
    env = CmommtParallelEnv(scenario(), max_cycles=60)
    obs, infos = env.reset(seed=1001)
    assert set(obs) == set(env.possible_agents) == set(env.agents)
    checked = penalised = 0
    while env.agents:
        live = list(env.agents)
        obs, rewards, term, trunc, infos = env.step({a: env.action_space(a).sample() for a in live})
        truth, sensors = env.world.observe()
        for a in live:
            i = env.possible_agents.index(a)
            b = len(truth.observing[i])  # targets within the robot's sensing range (ground truth)
            k = 1 if sensors[a].robots else 0  # it sees another robot
            assert rewards[a] == b - k == eq4_reward(b, bool(k))
            assert env.observation_space(a).contains(obs[a])
            assert infos[a]["sensors"] is sensors[a]
            checked += 1
            penalised += k
    assert checked == 60 * 4 and penalised > 0  # the robot term of eq. 4 was exercised


def test_kills_terminate_and_the_mission_truncates():
    sc = paper_with_faults([{"at": 3, "kind": "kill", "target": "r3"}])
    env = CmommtParallelEnv(sc, max_cycles=5)
    env.reset(seed=1002)
    for step in range(1, 6):
        _, rewards, term, trunc, _ = env.step({a: [10.0, 0.0] for a in env.agents})
        if step < 3:
            assert not any(term.values()) and "r3" in env.agents
        if step == 3:
            assert term["r3"] and not trunc["r3"] and rewards["r3"] == 0.0 and "r3" not in env.agents
        if step > 3:
            assert "r3" not in term
    assert all(trunc.values()) and not any(term.values()) and env.agents == []


def test_reward_every_k_steps_is_given_only_then():
    env = CmommtParallelEnv(scenario(), max_cycles=40, reward_every=4)
    env.reset(seed=1003)
    step = withheld = 0
    while env.agents:
        _, r, _, _, infos = env.step({a: [40.0, 0.05] for a in env.agents})
        step += 1
        for a, v in r.items():
            due = eq4_reward(infos[a]["targets_observed"], infos[a]["sees_robot"])
            assert v == (due if step % 4 == 0 else 0.0)
            withheld += step % 4 != 0 and due != 0
    assert withheld > 0  # steps where eq. 4 was not zero and was held back


def test_bad_input_is_refused_with_a_clear_error():
    env = CmommtParallelEnv(scenario(), max_cycles=5)
    env.reset(seed=1)
    with pytest.raises(ValueError, match="expected \\[speed, turn_rate\\]"):
        env.step({"r0": [1.0]})
    with pytest.raises(ValueError, match="finite"):
        env.step({"r0": [float("nan"), 0.0]})
    with pytest.raises(KeyError, match="not in this world"):
        env.observation_space("r9")
    with pytest.raises(ValueError, match="cannot be revived"):
        CmommtParallelEnv("cmommt-chaos")
    with pytest.raises(ValueError, match="CMOMMT world"):
        CmommtParallelEnv("boxpush-failure")
    with pytest.raises(ValueError, match="not a shipped scenario"):
        CmommtParallelEnv("no-such-scenario")


def test_docs_training_example_runs(tmp_path, monkeypatch):
    text = (REPO / "docs" / "rl.md").read_text()
    code = re.findall(r"```python\n(.*?)```", text, re.S)[0]
    code = code.replace("ITERATIONS, CANDIDATES, ELITE, STEPS = 10, 12, 3, 200", "ITERATIONS, CANDIDATES, ELITE, STEPS = 2, 3, 2, 20")
    assert "STEPS = 2, 3, 2, 20" in code  # the doc's sizes line is still the one this test shrinks
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/rl.md", "exec"), {})
    w = np.load(tmp_path / "linear-policy.npz")["weights"]
    assert w.shape == (2, OBSERVATION_SIZE + 1) and np.isfinite(w).all()


# --- the policy in the swarm -------------------------------------------------------------------
@pytest.fixture
def linear_policy_controller():
    """tests/world/rl_policy.py registered as controller "linear-policy" in this process: as a
    plugin (swarm_bus._plugins, docs/plugins.md) where plugins exist, else in the older
    in-process tables (register_controller and its parameter schema)."""
    from tests.world import rl_policy

    try:
        from swarm_bus import _plugins
    except ImportError:
        _plugins = None
    if _plugins is not None:
        _plugins.register("controller", "linear-policy", rl_policy.factory)
        try:
            yield rl_policy
        finally:
            _plugins.unregister("controller", "linear-policy")
        return
    from robot_agent import controllers
    from swarm_bus import _plugins as _schema

    controllers.register_controller("linear-policy",
                                    lambda params, policy: rl_policy.factory(msgspec.convert(params, rl_policy.Params)))
    _schema.register_controller_params("linear-policy", rl_policy.Params)
    try:
        yield rl_policy
    finally:  # the tables have no unregister: other tests list the known controllers in their messages
        controllers._FACTORIES.pop("linear-policy", None)
        _schema._CONTROLLER_SCHEMAS.pop("linear-policy", None)
        _schema._resolved.pop("linear-policy", None)


def run_env(sc: swarm_bus.Scenario, weights: np.ndarray, seed: int, steps: int):
    from tests.world.rl_policy import linear_action

    env = CmommtParallelEnv(sc, max_cycles=steps)
    obs, _ = env.reset(seed=seed)
    truths = [env.world.observe()[0]]
    while env.agents:
        obs, *_ = env.step({a: linear_action(weights, obs[a], *env.body_limits(a)) for a in env.agents})
        truths.append(env.world.observe()[0])
    return truths


def test_the_policy_drives_the_swarms_robots_as_it_drove_the_env(linear_policy_controller, tmp_path):
    from deploy.sim import simulate

    weights = np.random.default_rng(1004).normal(0, 1.0, (2, OBSERVATION_SIZE + 1))
    np.savez(tmp_path / "w.npz", weights=weights)
    sc = scenario(robots=[{"name": "r", "count": 4, "controller": "linear-policy",
                           "controller_params": {"weights": str(tmp_path / "w.npz"), "arena_radius": 2000.0}}])
    steps = 80
    env_truths = run_env(sc, weights, seed=7, steps=steps)
    run = simulate(sc, seed=7, ticks=steps + 1)
    assert len(run.truths) == len(env_truths) == steps + 1
    for a, b in zip(env_truths, run.truths):
        assert a.poses == b.poses and a.targets == b.targets, a.tick
    moved = np.hypot(*(np.array(env_truths[-1].poses)[:, :2] - np.array(env_truths[0].poses)[:, :2]).T)
    assert (moved > 100).all()  # the policy really drove every robot
    # the comparison can fail: other weights in the env give another trajectory
    other = run_env(sc, weights * -1.0, seed=7, steps=steps)
    assert other[-1].poses != run.truths[-1].poses


def test_observation_vector_is_the_envs_from_a_controllers_observation():
    env = CmommtParallelEnv(scenario(), max_cycles=3)
    obs, infos = env.reset(seed=5)
    for a in env.agents:
        s = infos[a]["sensors"]
        v = observation_vector(np.asarray(s.target_ring), np.asarray(s.robot_ring), np.asarray(s.pose),
                               s.sensing_range, 2000.0)
        assert np.array_equal(v, obs[a]) and v.dtype == np.float32 and v.shape == (OBSERVATION_SIZE,)
