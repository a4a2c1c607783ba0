"""The box-pushing mission of seed section 3.1.4, under L-ALLIANCE.

R-2 bodies (can_switch_ends): behaviour sets ``push_left`` and ``push_right``
(tasks of the same names). push_left's sensory feedback is "the right end has
just been pushed": the latest completed push known at the right end (its own,
or a teammate's "push complete" broadcast) is no older than the latest at
the left end (two pushes finishing in the same tick make both ends applicable);
before any push is known, both ends are applicable (the seed's "except for the
first time"). Activating push_left at the right end first acquires the left end
(goto_left: travel), then pushes. Nothing else keeps an R-2 off an end a
teammate pushes: the L-ALLIANCE motivation does (robot_agent/alliance/_core.py):
the far end costs the travel in the learned task time, so it is category 2
beside a teammate at that end, and while the teammate is heard pushing it,
delta_slow toward it (theta / its learned task time) holds the motivation below
theta until its completion arrives.

GENGHIS-like bodies (cannot switch ends): behaviour sets ``push`` (task
push_<its end>, so teammates' monitors compare it with the R-2's push of that
end) and ``go_home``. push: the opposite end has just been pushed. go_home:
nobody is pushing the opposite end, read as "no teammate in robots_present has
been seen pushing it (broadcasting that task or completing it)", and not before
tau seconds after the mission started (time to hear the team). A teammate at the opposite end that falls silent leaves
robots_present after tau, so go_home grows from then on; a live R-2 waiting for
its turn (broadcasting "" between pushes) still counts as pushing it.

Trial time (the seed's): a box push task's L-ALLIANCE trial runs from the
activation of the behaviour set to the completion of the push, acquiring the
end included: TaskCompletion.started = the tick the set was activated, and the
brain hands that start to the core (``complete(set, started=...)``), so the
robot's own monitor and its teammates' monitors (from the completion broadcast)
learn the same number: push_duration at the robot's own end, travel_time +
push_duration at the far end (plus the ticks between activation and command).

Priors: a set at the far end of the box costs the travel first, so its
prior_task_time is initial_task_time + travel_time; a set at the robot's own
end uses initial_task_time. The first trial replaces the prior.
"""

from __future__ import annotations

import math

import numpy as np

from swarm_bus import Command, RobotSpec, Scenario, Sensors, TaskCompletion

from ._mission import TeamView
from .alliance import BehaviourSet

ENDS = ("left", "right")
OPPOSITE = {"left": "right", "right": "left"}


class BoxPushMission:
    """Mission plugin ``boxpush`` (no parameters of its own), the one controller "boxpush" names."""

    def __init__(self, spec: RobotSpec, scenario: Scenario, rng: np.random.Generator, params: object = None):
        self.robot = spec.id
        self.body = spec.body
        body = spec.body_params  # the body in force (after a replace, the new one)
        self.can_switch_ends = bool(body["can_switch_ends"])
        self.travel_time = float(body["travel_time"])
        self.tau = float(spec.alliance["tau"])
        initial = float(spec.alliance["initial_task_time"])
        self.start_end = spec.box_end
        if self.can_switch_ends:
            self.behaviour_sets = [
                BehaviourSet(f"push_{end}", f"push_{end}",
                             prior_task_time=None if end == spec.box_end else initial + self.travel_time)
                for end in ENDS
            ]
        else:
            if spec.box_end not in ENDS:
                raise ValueError(f"robot {spec.id!r}: body {spec.body!r} cannot switch ends, so box_end must be "
                                 f"'left' or 'right', got {spec.box_end!r}")
            self.behaviour_sets = [BehaviourSet("push", f"push_{spec.box_end}"), BehaviourSet("go_home", "go_home")]
        self._last_push = {"left": -math.inf, "right": -math.inf}  # latest known completed push per end
        self._completions: list[TaskCompletion] = []
        self._trial_started: float | None = None  # activation of the set whose push is running or due
        self._active: str | None = None
        self._opposite_pushers: set[str] = set()  # teammates seen pushing the end opposite this robot's
        self._started: float | None = None

    # --- Mission protocol --------------------------------------------------
    def feedback(self, sensors: Sensors, team: TeamView) -> dict[str, bool]:
        now = sensors.time
        if self._started is None:
            self._started = now
        never = all(math.isinf(v) for v in self._last_push.values())

        def just_pushed(end: str) -> bool:  # `end` pushed no earlier than the other end (ties: both ends)
            return never or self._last_push[end] >= self._last_push[OPPOSITE[end]]

        if self.can_switch_ends:
            return {f"push_{end}": just_pushed(OPPOSITE[end]) for end in ENDS}
        opposite = OPPOSITE[self.start_end]
        for rid, act in team.present().items():
            if act.task == f"push_{opposite}":
                self._opposite_pushers.add(rid)
        present = set(team.robots_present)
        # A pusher that fell silent left robots_present after tau already: no second wait.
        nobody = not any(r in present for r in self._opposite_pushers) and now - self._started > self.tau
        return {"push": just_pushed(opposite), "go_home": nobody}

    def act(self, active: str | None, sensors: Sensors, team: TeamView) -> Command:
        box = sensors.box
        now = sensors.time
        action = "none"
        if active is not None and active != self._active and active != "go_home":
            self._trial_started = now  # the activation: the trial starts here, acquiring included
        self._active = active
        if box is not None and box.push_completed and box.end in ENDS:
            self._last_push[box.end] = max(self._last_push[box.end], now)
            # A push the world finishes after a deactivation is still that trial: the start is kept.
            started = now if self._trial_started is None else min(self._trial_started, now)
            self._trial_started = None
            self._completions.append(TaskCompletion(task=f"push_{box.end}", started=started, finished=now))
        elif box is not None and active is not None:
            if active == "go_home":
                action = "go_home"
            else:
                end = self.start_end if active == "push" else active[len("push_"):]
                if box.end == end:
                    action = "none" if box.pushing else "push"
                elif box.travelling or not self.can_switch_ends:
                    action = "none"
                else:
                    action = f"goto_{end}"
        return Command(robot=self.robot, tick=sensors.tick, speed=0.0, turn_rate=0.0, box_action=action)

    def completions(self) -> list[TaskCompletion]:
        out, self._completions = self._completions, []
        return out

    def on_teammate_completion(self, teammate: str, completion: TaskCompletion) -> None:
        task = completion.task
        if task.startswith("push_") and task[5:] in ENDS:
            end = task[5:]
            self._last_push[end] = max(self._last_push[end], completion.finished)
            if not self.can_switch_ends and end == OPPOSITE[self.start_end]:
                self._opposite_pushers.add(teammate)
