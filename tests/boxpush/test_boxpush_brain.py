"""RobotBrain after a replace fault: the mission runs the new body, not the scenario's."""

from pathlib import Path

import swarm_bus
from robot_agent import RobotBrain

SCEN = Path(__file__).resolve().parents[2] / "deploy" / "scenarios"


def test_replaced_body_reaches_spec_and_mission():
    s = swarm_bus.load_scenario(SCEN / "boxpush-heterogeneity.toml")
    spec = s.robot("GREEN")
    brain = RobotBrain(spec, s, swarm_bus.SimClock(s.tick_seconds), s.seed, incarnation=1, body="genghis")
    assert brain.spec.body == "genghis" and brain.spec.body_params == s.bodies["genghis"]
    assert brain.body == "genghis"
    assert [b.name for b in brain.mission.behaviour_sets] == ["push", "go_home"]
    assert brain.mission.can_switch_ends is False
    plain = RobotBrain(spec, s, swarm_bus.SimClock(s.tick_seconds), s.seed)
    assert [b.name for b in plain.mission.behaviour_sets] == ["push_left", "push_right"]


def test_restarted_core_accrues_nothing_before_its_first_tick():
    # A process restarted at tick 1800 builds its brain while its clock still reads 0.
    s = swarm_bus.load_scenario(SCEN / "boxpush-failure.toml")
    clock = swarm_bus.SimClock(s.tick_seconds)
    brain = RobotBrain(s.robot("GREEN"), s, clock, s.seed, incarnation=1)
    from world_service import make_world

    _, sensors = make_world(s).reset(s.seed)
    clock.on_tick(1800)
    brain.on_sensors(sensors["GREEN"])
    # dt of the first step is 0: no 180 s of boredom or impatience from before it existed
    assert brain.state.boredom == 0.0
    assert all(v == 0.0 for v in brain.state.motivation.values()), brain.state.motivation
    assert brain.core.active is None
