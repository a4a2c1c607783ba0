"""Issue 8's claims on real multi-process runs (`swarm up`, lockstep): the same box as `swarm sim`
with the same seed, Experiments 1 and 2 from DIR/report.json and DIR/trace.rec, and the plots."""

import pytest

import swarm_bus
from boxpush_checks import SCEN, check_experiment_1, check_experiment_2, up_run

pytestmark = [pytest.mark.integration, pytest.mark.timeout(240)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for name in ("boxpush-failure", "boxpush-heterogeneity"):
        d = tmp_path_factory.mktemp(name)
        acts, report = up_run(name, d / "run")
        out[name] = (d / "run", acts, report)
    return out


def _sim_box(name):
    from deploy.sim import simulate

    return simulate(swarm_bus.load_scenario(SCEN / f"{name}.toml"), keep_truths=False).score


@pytest.mark.parametrize("name", ["boxpush-failure", "boxpush-heterogeneity"])
def test_up_gives_the_same_box_as_sim(runs, name):
    _, _, report = runs[name]
    sim = _sim_box(name)
    box = report["box"]
    assert report["ticks"] == sim["ticks"]
    assert box["progress"] == pytest.approx(sim["progress"], abs=1e-9)
    assert box["pushes_per_robot"] == sim["pushes_per_robot"]
    assert box["pushes_per_end"] == sim["pushes_per_end"]


def test_experiment_1_from_the_trace(runs):
    _, acts, report = runs["boxpush-failure"]
    check_experiment_1(swarm_bus.load_scenario(SCEN / "boxpush-failure.toml"), acts, report["box"])
    # the monitor's own account of it: BLUE takes GREEN's end after the kill at tick 800
    assert [(t["task"], t["taken_by"], t["fault_tick"]) for t in report["takeovers"]] == [("push_left", "BLUE", 800)]


def test_experiment_2_from_the_trace(runs):
    _, acts, report = runs["boxpush-heterogeneity"]
    check_experiment_2(swarm_bus.load_scenario(SCEN / "boxpush-heterogeneity.toml"), acts, report["box"])


@pytest.mark.parametrize("name", ["boxpush-failure", "boxpush-heterogeneity"])
def test_motivation_plots_in_the_run_folder(runs, name):
    d, _, _ = runs[name]
    pngs = sorted(p.name for p in (d / "plots").glob("*.png"))
    assert any("motivation" in p for p in pngs), pngs
    assert all((d / "plots" / p).stat().st_size > 5000 for p in pngs)
