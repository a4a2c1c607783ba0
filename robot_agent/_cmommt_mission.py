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

import numpy as np

from swarm_bus import Command, RobotSpec, Scenario, Sensors, TaskCompletion

from ._mission import TeamView
from .controllers import Action, Observation, controller_params_fields, make_controller

TRACK, SEARCH = "track", "search"
_EMPTY = np.zeros((0, 2))


def cmommt_behaviour_sets() -> list:
    from robot_agent.alliance import BehaviourSet

    return [BehaviourSet(name=TRACK, task=TRACK), BehaviourSet(name=SEARCH, task=SEARCH)]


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
        self._cache: dict[str, tuple[object, np.ndarray, np.ndarray | None]] = {}
        # (team view, its present_version, present ids, teammate_targets, teammate_positions)
        self._view: tuple | None = None

    def feedback(self, sensors: Sensors, team: TeamView) -> dict[str, bool]:
        seen = len(sensors.targets) > 0
        return {TRACK: seen, SEARCH: not seen}

    def observation(self, sensors: Sensors, team: TeamView) -> Observation:
        mates_targets, mates_pos = self._teammates(team)
        rs = sensors.sensing_range
        return Observation(
            tick=sensors.tick, time=sensors.time, pose=np.asarray(sensors.pose, dtype=float),
            targets=np.asarray(sensors.targets, dtype=float).reshape(-1, 2),
            robots=np.asarray(sensors.robots, dtype=float).reshape(-1, 2),
            target_ring=np.asarray(sensors.target_ring, dtype=float) if sensors.target_ring else np.full(16, rs),
            robot_ring=np.asarray(sensors.robot_ring, dtype=float) if sensors.robot_ring else np.full(16, rs),
            sensing_range=rs, max_speed=self.max_speed, max_turn_rate=self.max_turn_rate,
            teammate_targets=dict(mates_targets), teammate_positions=dict(mates_pos))  # copies: ours are kept

    def _teammates(self, team: TeamView) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Present teammates' broadcast targets and positions as arrays, in robot-id order
        (arrival order differs between processes and the sim, and the controller's sums,
        predictive_range and weights, must not depend on it). With the brain's change feed
        (TeamView.present_version, .changed) only the teammates whose broadcast changed are
        redone while the membership stays; the dicts are the same as a rebuild would give."""
        view = self._view
        if team.present_version is not None and view is not None and view[0] is team \
                and view[1] == team.present_version:
            _, _, present, mates_targets, mates_pos = view
            for rid in team.changed:
                if rid not in present:
                    continue
                act = team.last_activity.get(rid)
                if act is None or rid not in mates_targets:
                    break  # a member with no broadcast yet (gossip) or gone: rebuild
                tg, pos = self._arrays(rid, act)
                if (pos is None) != (rid not in mates_pos):
                    break  # a position came or went: its place in mates_pos changes
                mates_targets[rid] = tg
                if pos is not None:
                    mates_pos[rid] = pos
            else:
                return mates_targets, mates_pos
        mates_targets = {}
        mates_pos = {}
        for rid, act in sorted(team.present().items()):
            tg, pos = self._arrays(rid, act)
            mates_targets[rid] = tg
            if pos is not None:
                mates_pos[rid] = pos
        self._view = (team, team.present_version, frozenset(team.robots_present), mates_targets, mates_pos)
        return mates_targets, mates_pos

    def _arrays(self, rid: str, act) -> tuple[np.ndarray, np.ndarray | None]:
        cached = self._cache.get(rid)
        if cached is None or cached[0] is not act:  # arrays only rebuilt when a new broadcast arrived
            tg = np.asarray(act.observed_targets, dtype=float).reshape(-1, 2) if act.observed_targets else _EMPTY
            pos = np.asarray(act.position, dtype=float) if act.position is not None else None
            cached = (act, tg, pos)
            self._cache[rid] = cached
        return cached[1], cached[2]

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
