"""CMOMMT under ALLIANCE: two behaviour sets, one controller driving the body.

- ``track`` (task ``track``): sensory feedback = at least one target in view.
- ``search`` (task ``search``): sensory feedback = no target in view.

The core picks between them from feedback and teammates' broadcasts; either
way the same controller drives the body (the force controllers themselves add
a wandering pull when no target exerts a force, which is the search
behaviour), so the ALLIANCE state is what the robot tells its team: what it
is doing, where it is and which targets it sees. Neither task ever
completes: observation goes on for the whole mission.

The Observation the controller gets is built from the robot's own sensors and
the broadcasts of teammates in robots_present only, never the world's truth.
"""

from __future__ import annotations

import weakref

import numpy as np

from swarm_bus import Command, RobotSpec, Scenario, Sensors, TaskCompletion

from ._mission import TeamView
from .controllers import Action, Observation, controller_params_fields, make_controller

TRACK, SEARCH = "track", "search"


def _ring(ring: list, sensing_range: float) -> np.ndarray:
    return np.asarray(ring, dtype=float) if ring else np.full(16, sensing_range)


# SensorObservation's array fields: name -> build(sensors, (teammate targets, teammate positions))
_FIELDS = {
    "pose": lambda s, m: np.asarray(s.pose, dtype=float),
    "targets": lambda s, m: np.asarray(s.targets, dtype=float).reshape(-1, 2),
    "robots": lambda s, m: np.asarray(s.robots, dtype=float).reshape(-1, 2),
    "target_ring": lambda s, m: _ring(s.target_ring, s.sensing_range),
    "robot_ring": lambda s, m: _ring(s.robot_ring, s.sensing_range),
    "teammate_targets": lambda s, m: {k: np.asarray(v, dtype=float).reshape(-1, 2) for k, v in m[0].items()},
    "teammate_positions": lambda s, m: {k: np.asarray(v, dtype=float) for k, v in m[1].items()},
}


class SensorObservation(Observation):
    """The Observation the mission hands its controller, made from the Sensors message and
    the present teammates' broadcasts. Each array field is built from those lists on its
    first read, and lists() / teammate_lists() hand over the lists themselves: a controller
    that reads only the lists (ForceController) costs no numpy call here. The values are the
    same either way; the lists are the message's, read only."""

    def __init__(self, sensors: Sensors, max_speed: float, max_turn_rate: float,
                 mates_targets: dict[str, list], mates_pos: dict[str, list]):
        self.tick = sensors.tick
        self.time = sensors.time
        self.sensing_range = sensors.sensing_range
        self.max_speed = max_speed
        self.max_turn_rate = max_turn_rate
        self._sensors = sensors
        self._mates = (mates_targets, mates_pos)

    def __getattr__(self, name: str):  # only reached for a field not built yet
        build = _FIELDS.get(name)
        if build is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        value = build(self._sensors, self._mates)
        setattr(self, name, value)
        return value

    def lists(self) -> tuple[list, list, list]:
        s = self._sensors
        return s.pose, s.targets, s.robots

    def teammate_lists(self) -> tuple[dict[str, list], dict[str, list]]:
        return self._mates


def cmommt_behaviour_sets() -> list:
    from robot_agent.alliance import BehaviourSet

    # per-robot: a teammate's track is of the targets in its view, never this robot's
    return [BehaviourSet(name=TRACK, task=TRACK, per_robot=True), BehaviourSet(name=SEARCH, task=SEARCH, per_robot=True)]


def controller_params_for(controller: str, params: dict, scenario: Scenario) -> dict:
    """The controller's parameters as the mission hands them over: a controller that
    declares ``arena_radius`` and was not given one gets the scenario's."""
    params = dict(params)
    if "arena_radius" not in params and "arena_radius" in controller_params_fields(controller):
        params["arena_radius"] = float(scenario.world["arena_radius"])
    return params


class CmommtMission:
    """Mission plugin ``cmommt`` (no parameters of its own): the group's controller drives."""

    def __init__(self, spec: RobotSpec, scenario: Scenario, rng: np.random.Generator, params: object = None, *,
                 controller: str | None = None, policy: str | None = None):
        self.robot = spec.id
        self.controller_name = controller or spec.controller
        params = controller_params_for(self.controller_name, spec.controller_params, scenario)
        self.controller = make_controller(self.controller_name, params, spec.policy if policy is None else policy)
        self.behaviour_sets = cmommt_behaviour_sets()
        self.max_speed = float(spec.body_params["max_speed"])
        self.max_turn_rate = float(spec.body_params["max_turn_rate"])
        self.rng = rng
        self._started = False
        # (team view, its present_version, present ids, teammate_targets, teammate_positions)
        self._view: tuple | None = None
        self._handed: weakref.ref | None = None  # the latest observation (holding the view's dicts)

    def feedback(self, sensors: Sensors, team: TeamView) -> dict[str, bool]:
        seen = len(sensors.targets) > 0
        return {TRACK: seen, SEARCH: not seen}

    def observation(self, sensors: Sensors, team: TeamView) -> Observation:
        mates_targets, mates_pos = self._teammates(team)
        obs = SensorObservation(sensors, self.max_speed, self.max_turn_rate, mates_targets, mates_pos)
        self._handed = weakref.ref(obs)
        return obs

    def _teammates(self, team: TeamView) -> tuple[dict[str, list], dict[str, list]]:
        """Present teammates' broadcast targets and positions (the broadcasts' own lists), in
        robot-id order (arrival order differs between processes and the sim, and the
        controller's sums, predictive_range and weights, must not depend on it). With the
        brain's change feed (TeamView.present_version, .changed) only the teammates whose
        broadcast changed are redone while the membership stays; the dicts are the same as a
        rebuild would give. A dict an observation still holds is never changed (one a
        controller kept stays as it was): then a change is made in a copy."""
        view = self._view
        if team.present_version is not None and view is not None and view[0] is team \
                and view[1] == team.present_version:
            _, _, present, mates_targets, mates_pos = view
            if not team.changed:
                return mates_targets, mates_pos
            handed = self._handed
            if handed is not None and handed() is not None:
                mates_targets, mates_pos = dict(mates_targets), dict(mates_pos)
            for rid in team.changed:
                if rid not in present:
                    continue
                act = team.last_activity.get(rid)
                if act is None or rid not in mates_targets:
                    break  # a member with no broadcast yet (gossip) or gone: rebuild
                pos = act.position
                if (pos is None) != (rid not in mates_pos):
                    break  # a position came or went: its place in mates_pos changes
                mates_targets[rid] = act.observed_targets or []
                if pos is not None:
                    mates_pos[rid] = pos
            else:
                self._view = (team, team.present_version, present, mates_targets, mates_pos)
                return mates_targets, mates_pos
        mates_targets = {}
        mates_pos = {}
        for rid, act in sorted(team.present().items()):
            mates_targets[rid] = act.observed_targets or []
            if act.position is not None:
                mates_pos[rid] = act.position
        self._view = (team, team.present_version, frozenset(team.robots_present), mates_targets, mates_pos)
        return mates_targets, mates_pos

    def act(self, active: str | None, sensors: Sensors, team: TeamView) -> Command:
        obs = self.observation(sensors, team)
        if not self._started:
            self.controller.reset(self.rng, obs)
            self._started = True
        a: Action = self.controller.act(obs)
        return Command(robot=self.robot, tick=sensors.tick, speed=float(a.speed), turn_rate=float(a.turn_rate))

    def completions(self) -> list[TaskCompletion]:
        return []

    def on_teammate_completion(self, teammate: str, completion: TaskCompletion) -> None:
        pass
