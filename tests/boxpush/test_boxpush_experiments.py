"""The seed's box-pushing experiments in-process (deploy.sim.simulate on the real RobotBrain), each
beside its ablation twin (teammates' task times not learned): the learning twin shows the seed's
behaviour, the ablation does not."""

import pytest

import swarm_bus
from boxpush_checks import (SCEN, check_experiment_1, check_experiment_2, check_experiment_2_ablation,
                            experiment_1_pause, sim_broadcasts, sim_truths)


def _run(name, **overrides):
    from deploy.sim import simulate

    s = swarm_bus.load_scenario(SCEN / f"{name}.toml")
    if overrides:
        s = s.with_overrides(**overrides)
    run = simulate(s)
    return s, sim_broadcasts(run), run.score, sim_truths(run)


def test_experiment_1_pause_set_by_learned_delta_slow_then_both_ends_then_return():
    s, acts, box, _ = _run("boxpush-failure")
    fig = check_experiment_1(s, acts, box)
    # delta_slow(BLUE, GREEN) = theta / GREEN's learned push time (4 s): the pause is that long
    assert fig["delta_slow"] == pytest.approx(s.alliance["theta"] / s.bodies["r2"]["push_duration"])
    assert fig["pause_after_heard"] == pytest.approx(s.alliance["theta"] / fig["delta_slow"], abs=s.tick_seconds + 1e-9)


@pytest.mark.parametrize("initial", [4.0, 6.0])
def test_experiment_1_ablation_pause_follows_its_delta_slow(initial):
    # Not learned, delta_slow(BLUE, GREEN) = theta / initial_task_time: the pause moves with it.
    s, acts, box, _ = _run("boxpush-failure-nolearning", **{"alliance.initial_task_time": initial})
    fig = check_experiment_1(s, acts, box, with_return=False)
    assert fig["delta_slow"] == pytest.approx(s.alliance["theta"] / initial)
    assert fig["pause_after_heard"] == pytest.approx(initial, abs=s.tick_seconds + 1e-9)


def test_experiment_1_check_fails_when_delta_slow_is_not_the_one_in_force():
    s, acts, box, _ = _run("boxpush-failure-nolearning", **{"alliance.initial_task_time": 6.0})
    with pytest.raises(AssertionError):
        check_experiment_1(s, acts, box, delta_slow=s.alliance["theta"] / 4.0, with_return=False)


def test_experiment_2_learning_twin_seed_behaviour():
    s, acts, box, truths = _run("boxpush-heterogeneity")
    check_experiment_2(s, acts, box, truths)


def test_experiment_2_ablation_loses_it():
    s, acts, box, truths = _run("boxpush-heterogeneity-nolearning")
    fig = check_experiment_2_ablation(s, acts, box, truths)
    with pytest.raises(AssertionError):
        check_experiment_2(s, acts, box, truths)
    assert fig["blue_takeovers_while_genghis_pushes"] >= 2


def test_twins_differ_only_in_alliance():
    import tomllib

    for name in ("boxpush-failure", "boxpush-heterogeneity"):
        a = tomllib.loads((SCEN / f"{name}.toml").read_text())
        b = tomllib.loads((SCEN / f"{name}-nolearning.toml").read_text())
        for raw in (a, b):
            raw.pop("alliance")
            raw.pop("name")
            raw.pop("description")
        assert a == b, name
