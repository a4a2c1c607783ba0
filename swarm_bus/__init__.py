"""swarm_bus: the wire contract every process of the swarm shares.

Public API (everything else is private and may change):
- keys: ``swarm_bus.keys`` (functions that build every key expression)
- messages: Sensors, Command, Activity, Truth, Clock, Fault, BarrierAck, BodyPose,
  ProcessControl, ProcessReport, ImpairmentControl, WorldControl,
  MonitorStatus, Event; ``encode``/``decode``; InvalidMessage, SchemaVersionError
- sessions: SessionOptions, add_session_arguments, options_from_args, open_session
- identity: ``swarm_bus.security`` (principals, grants, the ACL config, credential files)
- the bus: Bus (typed publish/subscribe, validation, impairment, liveliness)
- impairments: ImpairmentEngine, Rule, validate_rule(s), partition_rules; TickLink and
  restamped (lockstep sensors and command links, decided at physical arrival)
- liveliness: AliveSet (fed by Bus.watch_alive / Bus.alive_set)
- clocks: Clock, WallClock, SimClock, ManualClock
- scenarios: load_scenario (a file or a shipped name), parse_scenario, Scenario, RobotSpec,
  ScenarioError, dump_scenario, scenario_json_schema, register_controller_params, apply_sets
- plugins: controller_names, mission_names (installed controllers and missions: entry points
  alliance_swarm.controllers / alliance_swarm.missions, docs/plugins.md); PluginError
"""

from . import _keys as keys
from . import _security as security
from ._bus import Bus, open_bus
from ._clock import Clock, ManualClock, SimClock, WallClock
from ._guards import ActivityGuard, TickWindow, tick_window
from ._impairment import ImpairmentEngine, Rule, partition_rules, validate_rule, validate_rules
from ._liveliness import AliveSet
from ._tick_link import TickLink, restamped
from ._profile import SectionTimer, TickProfile, profiler_for
from ._messages import (
    BOX_ACTIONS,
    FAULT_KINDS,
    RING_SECTORS,
    SCHEMA_VERSION,
    Activity,
    BarrierAck,
    BodyPose,
    BoxSensing,
    BoxTruth,
    Clock as ClockMessage,
    Command,
    Event,
    Fault,
    ImpairmentControl,
    InvalidMessage,
    Message,
    MonitorStatus,
    ProcessControl,
    ProcessReport,
    SchemaVersionError,
    Sensors,
    TaskCompletion,
    TeammateActivity,
    Truth,
    WorldControl,
    decode,
    encode,
)
from ._scenario import (RobotSpec, Scenario, ScenarioError, apply_sets, dump_scenario, load_scenario, parse_fault,
                        parse_scenario, parse_set, scenario_json_schema)
from ._plugins import PluginError
from ._plugins import controller_names, mission_names, register_controller_params
from ._session import SessionOptions, add_session_arguments, impairment_rules_from_args, open_session, options_from_args

__all__ = [
    "keys", "security", "Bus", "open_bus", "impairment_rules_from_args", "Clock", "ManualClock", "SimClock", "WallClock", "ImpairmentEngine",
    "Rule", "partition_rules", "validate_rule", "validate_rules", "TickLink", "restamped", "AliveSet",
    "BOX_ACTIONS", "FAULT_KINDS", "RING_SECTORS", "SCHEMA_VERSION",
    "Activity", "BarrierAck", "BodyPose", "BoxSensing", "BoxTruth", "ClockMessage", "Command", "Event", "Fault",
    "ImpairmentControl", "InvalidMessage", "Message", "MonitorStatus", "ProcessControl", "ProcessReport",
    "SchemaVersionError", "Sensors", "TaskCompletion", "TeammateActivity", "Truth", "WorldControl", "decode", "encode",
    "RobotSpec", "Scenario", "ScenarioError", "dump_scenario", "load_scenario", "parse_scenario",
    "parse_fault", "apply_sets", "parse_set", "scenario_json_schema", "register_controller_params", "controller_names",
    "mission_names", "PluginError",
    "SessionOptions", "add_session_arguments", "open_session", "options_from_args",
    "ActivityGuard", "TickWindow", "TickProfile", "SectionTimer", "profiler_for", "tick_window", "MAX_DEGRADE", "MAX_PAYLOAD", "TICK_WINDOW", "INCARNATION_STEP",
]
from ._messages import INCARNATION_STEP, MAX_DEGRADE, MAX_PAYLOAD, TICK_WINDOW  # noqa: E402  (receiver bounds, docs/protocol.md)
