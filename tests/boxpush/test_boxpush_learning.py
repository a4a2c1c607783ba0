"""L-ALLIANCE active learning at the box: learned task times converge to the bodies' push durations."""

import pytest

import swarm_bus
from boxpush_checks import SCEN, check_learning, sim_broadcasts, up_run


def test_active_learning_converges_in_process():
    from deploy.sim import simulate

    s = swarm_bus.load_scenario(SCEN / "boxpush-training.toml")
    assert s.alliance["phase"] == "active"
    check_learning(s, sim_broadcasts(simulate(s)))


@pytest.mark.integration
@pytest.mark.timeout(180)
@pytest.mark.slow
def test_active_learning_converges_multi_process(tmp_path):
    s = swarm_bus.load_scenario(SCEN / "boxpush-training.toml")
    acts, report, _ = up_run("boxpush-training", tmp_path / "run")
    check_learning(s, acts)
