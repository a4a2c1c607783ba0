"""Issue 8's claims, in-process (deploy.sim.simulate on the real RobotBrain): Experiments 1 and 2."""

import swarm_bus
from boxpush_checks import SCEN, check_experiment_1, check_experiment_2, sim_broadcasts


def test_experiment_1_takeover_bound_and_return():
    from deploy.sim import simulate

    s = swarm_bus.load_scenario(SCEN / "boxpush-failure.toml")
    run = simulate(s)
    check_experiment_1(s, sim_broadcasts(run), run.score)


def test_experiment_2_heterogeneity_rate_alignment_no_takeover_go_home():
    from deploy.sim import simulate

    s = swarm_bus.load_scenario(SCEN / "boxpush-heterogeneity.toml")
    run = simulate(s)
    check_experiment_2(s, sim_broadcasts(run), run.score)
