"""The mission interface: what a robot does, under ALLIANCE, with its body.

A mission owns the behaviour sets the ALLIANCE core arbitrates between, says
each tick which of them have their sensory feedback satisfied, turns the
active set (or none) into a body command, and reports the tasks it completed.
The brain (robot_agent._brain) glues core and mission together; a mission
never touches the bus, the clock or the world's truth.

Missions are looked up by controller name (``make_mission``): the CMOMMT
controllers (a-cmommt, local, random, fixed, lazyq, vqql) run
``CmommtMission``; ``boxpush`` runs ``robot_agent.boxpush.BoxPushMission``,
constructed as ``BoxPushMission(spec, scenario, rng)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Protocol, runtime_checkable

import numpy as np

from swarm_bus import Activity, Command, RobotSpec, Scenario, Sensors, TaskCompletion

if TYPE_CHECKING:  # the ALLIANCE core lands in robot_agent.alliance
    from robot_agent.alliance import BehaviourSet


@dataclass
class TeamView:
    """A robot's view of its teammates, built only from their activity broadcasts."""

    robot: str  # this robot's id
    time: float  # run-clock seconds of the tick being handled
    robots_present: list[str] = field(default_factory=list)  # from the ALLIANCE core (heard within tau)
    last_activity: dict[str, Activity] = field(default_factory=dict)  # teammate id -> its latest broadcast

    def present(self) -> dict[str, Activity]:
        """The latest broadcast of every teammate the core holds present."""
        present = set(self.robots_present)  # a set: a list's `in` made this N^2 per tick
        return {rid: a for rid, a in self.last_activity.items() if rid in present and rid != self.robot}


@runtime_checkable
class Mission(Protocol):
    behaviour_sets: list["BehaviourSet"]

    def feedback(self, sensors: Sensors, team: TeamView) -> dict[str, bool]:
        """Behaviour set name -> its sensory feedback is satisfied now."""
        ...

    def act(self, active: str | None, sensors: Sensors, team: TeamView) -> Command:
        """The body command for this tick, given the set the core activated (None = idle)."""
        ...

    def completions(self) -> list[TaskCompletion]:
        """Tasks completed since the last call (drained). The brain tells the core and
        broadcasts them at once."""
        ...

    def on_teammate_completion(self, teammate: str, completion: TaskCompletion) -> None:
        """A teammate reported finishing a task (for missions whose tasks are shared)."""
        ...


MissionFactory = Callable[[RobotSpec, Scenario, np.random.Generator], Mission]
_MISSIONS: dict[str, MissionFactory] = {}


def register_mission(controller: str, factory: MissionFactory) -> None:
    """Make `controller` (a scenario controller name) run the mission `factory` builds."""
    _MISSIONS[controller] = factory


def make_mission(spec: RobotSpec, scenario: Scenario, rng: np.random.Generator, controller: str | None = None,
                 policy: str | None = None) -> Mission:
    name = controller or spec.controller
    if name == "boxpush" and name not in _MISSIONS:
        from robot_agent.boxpush import BoxPushMission  # H3's mission; imported only when asked for

        register_mission("boxpush", BoxPushMission)
    if name in _MISSIONS:
        return _MISSIONS[name](spec, scenario, rng)
    from ._cmommt_mission import CmommtMission

    return CmommtMission(spec, scenario, rng, controller=name, policy=spec.policy if policy is None else policy)
