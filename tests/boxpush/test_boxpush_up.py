"""The seed's box-pushing experiments on real multi-process runs (`swarm up`, lockstep), both twins
of both experiments: the same box as `swarm sim` with the same seed (every push, by robot, end and
tick), the learning twins' checks from DIR/trace.rec and DIR/report.json, the ablations' loss of
the seed's behaviour, the join reported like the other process faults, and the plots."""

import pytest

import swarm_bus
from boxpush_checks import SCEN, check_experiment_1, check_experiment_2, check_experiment_2_ablation, experiment_1_pause

from deploy.pytest_plugin import Swarm

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.timeout(600),
              pytest.mark.xdist_group("boxpush-up")]  # one worker makes the four runs, not each

NAMES = ("boxpush-failure", "boxpush-failure-nolearning", "boxpush-heterogeneity", "boxpush-heterogeneity-nolearning")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The four runs through the pytest plugin's Swarm (deploy/pytest_plugin.py): real
    processes, every one gone at the end of the module."""
    out = {}
    with Swarm(tmp_path_factory.mktemp("boxpush-up")) as swarm:
        for name in NAMES:
            run = swarm.up(SCEN / f"{name}.toml", timeout=180)
            acts = sorted(run.trace.activities, key=lambda a: (a["tick"], a["robot"]))
            out[name] = (run.out, acts, run.report.raw, run.trace.truths, run)
        yield out


def _scenario(name):
    return swarm_bus.load_scenario(SCEN / f"{name}.toml")


@pytest.mark.parametrize("name", NAMES)
def test_up_gives_the_same_box_as_sim(runs, name):
    from deploy.sim import simulate

    _, _, report, _, _ = runs[name]
    sim = simulate(_scenario(name), keep_truths=False).score
    box = report["box"]
    assert report["ticks"] == sim["ticks"]
    assert box["progress"] == pytest.approx(sim["progress"], abs=1e-9)
    assert box["pushes"] == sim["pushes"]  # every push: robot, end, tick_start, tick_end
    assert box["pushes_per_robot"] == sim["pushes_per_robot"]
    assert box["ticks_over_misalignment_limit"] == sim["ticks_over_misalignment_limit"]


def test_experiment_1_from_the_trace(runs):
    _, acts, report, _, run = runs["boxpush-failure"]
    s = _scenario("boxpush-failure")
    check_experiment_1(s, acts, report["box"])
    kill = next(f for f in s.faults if f["kind"] == "kill")["at"]
    # the monitor's own account of it: BLUE takes GREEN's end after the kill
    assert [(t["task"], t["taken_by"], t["fault_tick"]) for t in report["takeovers"]] == [("push_left", "BLUE", kill)]
    # and the trace's, read independently of the monitor: within the seed's tau of the kill
    (took,) = run.trace.assert_task_taken_over(within_s=s.alliance["tau"] + 1.0)
    assert (took.task, took.taken_by, took.taken_tick) == ("push_left", "BLUE", report["takeovers"][0]["taken_tick"])
    run.trace.assert_no_body_driven_after_death()


def test_experiment_1_ablation_pause_from_its_delta_slow(runs):
    _, acts, report, _, _ = runs["boxpush-failure-nolearning"]
    s = _scenario("boxpush-failure-nolearning")
    fig = check_experiment_1(s, acts, report["box"], with_return=False)
    assert fig["pause_after_heard"] == pytest.approx(s.alliance["initial_task_time"], abs=s.tick_seconds + 1e-9)
    learning = experiment_1_pause(_scenario("boxpush-failure"), runs["boxpush-failure"][1])
    assert learning["pause_after_heard"] == pytest.approx(fig["pause_after_heard"], abs=s.tick_seconds + 1e-9)


def test_experiment_2_from_the_trace(runs):
    _, acts, report, truths, _ = runs["boxpush-heterogeneity"]
    s = _scenario("boxpush-heterogeneity")
    check_experiment_2(s, acts, report["box"], truths)
    # GENGHIS joined as its own robot, reported like the other process faults
    joins = [f for f in report["faults"] if f["kind"] == "join"]
    assert [(f["target"], f["tick"], f["result"]) for f in joins] == [("GENGHIS", 850, "ok")]
    assert report["broadcasts"]["GENGHIS"]["body"] == "genghis" and report["broadcasts"]["BLUE"]["body"] == "r2"


def test_experiment_2_ablation_from_the_trace(runs):
    _, acts, report, truths, _ = runs["boxpush-heterogeneity-nolearning"]
    s = _scenario("boxpush-heterogeneity-nolearning")
    fig = check_experiment_2_ablation(s, acts, report["box"], truths)
    assert fig["blue_takeovers_while_genghis_pushes"] >= 2
    with pytest.raises(AssertionError):
        check_experiment_2(s, acts, report["box"], truths)


@pytest.mark.parametrize("name", ["boxpush-failure", "boxpush-heterogeneity"])
def test_motivation_plots_in_the_run_folder(runs, name):
    d, _, _, _, _ = runs[name]
    pngs = sorted(p.name for p in (d / "plots").glob("*.png"))
    assert any("motivation" in p for p in pngs), pngs
    assert all((d / "plots" / p).stat().st_size > 5000 for p in pngs)
