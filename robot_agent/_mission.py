"""The mission interface: what a robot does, under ALLIANCE, with its body.

A mission owns the behaviour sets the ALLIANCE core arbitrates between, says
each tick which of them have their sensory feedback satisfied, turns the
active set (or none) into a body command, and reports the tasks it completed.
The brain (robot_agent._brain) glues core and mission together; a mission
never touches the bus, the clock or the world's truth.

Missions are plugins (``make_mission``; docs/plugins.md): a group's ``mission``,
else the one its controller names (controller ``boxpush`` names ``boxpush``,
robot_agent.boxpush.BoxPushMission), else ``cmommt`` (CmommtMission, which
drives the group's controller). A factory is called as
``factory(spec, scenario, rng, params)`` with ``params`` typed by its ``Params``.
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
    # teammate id -> its latest broadcast, as a TeammateActivity in a robot process: its
    # robots_present is undecoded there (call .present() for the ids; docs/protocol.md)
    last_activity: dict[str, Activity] = field(default_factory=dict)
    # A change feed for missions that keep per-teammate work between ticks (CmommtMission):
    # the brain sets present_version (the core's: it changes whenever robots_present's
    # membership does) and keeps in `changed` the teammates whose last_activity it replaced
    # since the previous tick (a set, so bounded by the team; emptied after each tick). None:
    # no feed (a view built by hand), every tick is read from scratch.
    present_version: int | None = None
    changed: set[str] = field(default_factory=set)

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


# factory(spec, scenario, rng, params) -> Mission; params is an instance of factory.Params
MissionFactory = Callable[[RobotSpec, Scenario, np.random.Generator, object], Mission]
_MISSIONS: dict[str, MissionFactory] = {}  # in-process registrations, before the plugins


def register_mission(name: str, factory: MissionFactory) -> None:
    """A mission in this process, by name (a group's ``mission``). Another process (a robot)
    finds a mission only as a plugin (entry point ``alliance_swarm.missions``)."""
    _MISSIONS[name] = factory


def mission_name(spec: RobotSpec) -> str:
    """The group's ``mission``, else the one its controller names, else cmommt."""
    from swarm_bus import plugins as _plugins

    if spec.mission:
        return spec.mission
    try:
        return _plugins.load("controller", spec.controller).mission
    except _plugins.PluginError:  # an in-process controller (register_controller)
        return _plugins.DEFAULT_MISSION


def make_mission(spec: RobotSpec, scenario: Scenario, rng: np.random.Generator, controller: str | None = None,
                 policy: str | None = None) -> Mission:
    """The robot's mission (its controller inside, for missions that drive one). `controller`
    and `policy` replace the spec's (a replace fault's)."""
    import dataclasses

    from swarm_bus import plugins as _plugins

    if controller and controller != spec.controller:
        spec = dataclasses.replace(spec, controller=controller)
    if policy is not None:
        spec = dataclasses.replace(spec, policy=policy)
    name = mission_name(spec)
    factory = _MISSIONS.get(name)
    if factory is not None:
        return factory(spec, scenario, rng, None)
    plugin = _plugins.load("mission", name)
    from .controllers import _typed_params

    typed = _typed_params(name, plugin.params, dict(spec.mission_params), kind="mission")
    try:
        return plugin.factory(spec, scenario, rng, typed)
    except (ValueError, OSError):
        raise
    except Exception as e:  # a plugin's own failure: name the plugin (the cause stays chained)
        raise _plugins.PluginError("mission", name, f"its factory raised {type(e).__name__}: {e}") from e
