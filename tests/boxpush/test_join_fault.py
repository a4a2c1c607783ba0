"""The join fault on its own: a robot declared in the scenario, absent from tick 0, started at its
join (PettingZoo's possible_agents vs agents), in the scenario, the world, the monitor's planner
and deploy.sim."""

import pytest

import swarm_bus
from boxpush_checks import SCEN


def _scenario():
    s = swarm_bus.load_scenario(SCEN / "boxpush-heterogeneity.toml")
    return s


def test_scenario_lists_joiners_apart_from_the_robots_at_start():
    s = _scenario()
    assert s.robot_ids == ["GREEN", "BLUE", "GENGHIS"]
    assert s.joining_ids == ["GENGHIS"] and s.robot_ids_at_start == ["GREEN", "BLUE"]


@pytest.mark.parametrize("target, message", [("NOBODY", "declared"), ("GENGHIS", "joins twice")])
def test_a_bad_join_is_a_clear_scenario_error(target, message):
    raw = dict(_scenario().raw)
    raw["faults"] = list(raw["faults"]) + [{"at": 900, "kind": "join", "target": target}]
    with pytest.raises(swarm_bus.ScenarioError, match=message):
        swarm_bus.parse_scenario(raw)


def test_world_has_no_live_body_of_a_joiner_until_it_joins():
    from world_service import make_world

    s = _scenario()
    world = make_world(s)
    _, sensors = world.reset(s.seed)
    assert set(sensors) == {"GREEN", "BLUE"} and world.agents == ["GREEN", "BLUE"]
    world.set_alive("GENGHIS", True)
    _, sensors = world.observe()
    assert "GENGHIS" in sensors and sensors["GENGHIS"].box.end == "left"


def test_monitor_plans_a_join_as_a_supervisor_start():
    from monitor import FaultSchedule

    s = _scenario()
    schedule = FaultSchedule(s.robot_ids, "lockstep", s.faults, bodies=list(s.bodies))
    join = [f for f in schedule.pending() if f["kind"] == "join"][0]
    plan = schedule.plan(join, 850)
    assert plan.process.action == "start" and plan.process.target == "robot/GENGHIS" and plan.undo is None
    with pytest.raises(ValueError, match="params.body: unknown key"):
        schedule.add({"kind": "join", "target": "GENGHIS", "params": {"body": "r2"}})


def test_sim_starts_the_joiner_at_its_barrier_with_incarnation_0():
    from deploy.sim import simulate

    s = _scenario()
    run = simulate(s, ticks=900, keep_truths=False)
    genghis = [a for acts in run.activities for a in acts if a.robot == "GENGHIS"]
    assert genghis and genghis[0].tick == 850 and {a.incarnation for a in genghis} == {0}
    assert [f["kind"] for f in run.faults] == ["kill", "join"]
