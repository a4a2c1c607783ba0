"""swarm_bus: the wire contract every process of the swarm shares.

Public API (everything else is private and may change):
- keys: ``swarm_bus.keys`` (functions that build every key expression)
- messages: Sensors, Command, Activity, Truth, Clock, Fault, BarrierAck, BodyPose,
  ProcessControl, ProcessReport, ImpairmentControl, WorldControl,
  MonitorStatus, Event; ``encode``/``decode``; ``to_fields``/``from_fields`` (a message's fields as
  plain data, and back validated); InvalidMessage, SchemaVersionError
- sessions: SessionOptions, add_session_arguments, options_from_args, open_session
- identity: ``swarm_bus.security`` (principals, grants, the ACL config, credential files)
- the bus: Bus (typed publish/subscribe, validation, impairment, liveliness)
- impairments: ImpairmentEngine, Rule, validate_rule(s), partition_rules; TickLink and
  restamped (lockstep sensors and command links, decided at physical arrival)
- liveliness: AliveSet (fed by Bus.watch_alive / Bus.alive_set)
- clocks: Clock, WallClock, SimClock, ManualClock
- scenarios: load_scenario (a file or a shipped name), parse_scenario, Scenario, RobotSpec,
  ScenarioError, dump_scenario, scenario_json_schema, register_controller_params, apply_sets,
  parse_set, parse_path, set_path, canonical_path (one override path syntax: robots[0].count, robots.0.count too),
  scenario_digest (what a checkpoint or a trace is of), scenario_markdown_table (docs/usage.md's
  table); checked_convert (msgspec.convert, its error a ScenarioError naming the field);
  ``swarm_bus.schema`` (the scenario file's msgspec Structs and field tables)
- shipped scenarios: find_scenario, shipped_scenarios, add_scenario_dir; the folders are package
  data named by the entry-point group alliance_swarm.scenarios (ours: deploy's), importlib.resources
- plugins: controller_names, mission_names (installed controllers and missions: entry points
  alliance_swarm.controllers / alliance_swarm.missions, docs/plugins.md); PluginError;
  ``swarm_bus.plugins`` (the registry itself: load, names, struct_from_specs)
- receiver checks: BARRIER_STRIDE, TICK_AHEAD (the refusal of a tick ahead of the window);
  enc_hook (what msgspec needs to encode a message's numpy values)
- run folders: ``swarm_bus.disk`` (a full disk: DISK_FULL_EXIT, is_disk_full, write_atomic),
  ``swarm_bus.counters`` (a process's bus_stats), ``swarm_bus.denials`` (refused logins);
- the runtime kit: ``swarm_bus.runtime`` (die_with_parent, write_json_atomic, wait_until on a
  clock, process_pool);
  DeprecatedSpelling (an old flag name that still works)
"""

from . import _keys as keys
from . import _plugins as plugins
from . import _schema as schema
from . import _security as security
from . import counters, denials, disk, runtime
from ._bus import Bus, open_bus
from ._clock import Clock, ManualClock, SimClock, WallClock
from ._guards import TICK_AHEAD, ActivityGuard, TickWindow, tick_window
from ._impairment import ImpairmentEngine, Rule, partition_rules, validate_rule, validate_rules
from ._liveliness import AliveSet
from ._tick_link import TickLink, deliver_all, restamped
from ._present import MAX_MASK_CHARS, present_from_mask, present_mask, wire_activity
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
from ._messages import _enc_hook as enc_hook
from ._explain import ScenarioError
from ._scenario import RobotSpec, Scenario, apply_sets, dump_scenario, load_scenario, parse_scenario, scenario_json_schema
from ._rules import parse_fault
from ._overrides import canonical_path, parse_path, parse_set, set_path
from ._explain import checked_convert
from ._scenario import add_scenario_dir, find_scenario, scenario_digest, shipped_scenarios
from ._schema_doc import markdown_table as scenario_markdown_table
from ._plugins import PluginError
from ._plugins import controller_names, mission_names, register_controller_params
from ._session import (DeprecatedSpelling, SessionOptions, add_session_arguments, impairment_rules_from_args, open_session,
                       options_from_args)

__all__ = [
    "keys", "security", "plugins", "schema", "counters", "denials", "disk", "runtime", "Bus", "open_bus", "impairment_rules_from_args", "Clock", "ManualClock", "SimClock", "WallClock", "ImpairmentEngine",
    "Rule", "partition_rules", "validate_rule", "validate_rules", "TickLink", "deliver_all", "restamped", "AliveSet",
    "BOX_ACTIONS", "FAULT_KINDS", "RING_SECTORS", "SCHEMA_VERSION",
    "Activity", "BarrierAck", "BodyPose", "BoxSensing", "BoxTruth", "ClockMessage", "Command", "Event", "Fault",
    "ImpairmentControl", "InvalidMessage", "Message", "MonitorStatus", "ProcessControl", "ProcessReport",
    "SchemaVersionError", "Sensors", "TaskCompletion", "TeammateActivity", "Truth", "WorldControl", "decode", "encode",
    "RobotSpec", "Scenario", "ScenarioError", "dump_scenario", "load_scenario", "parse_scenario",
    "parse_fault", "apply_sets", "parse_set", "parse_path", "set_path", "canonical_path", "scenario_json_schema", "register_controller_params", "controller_names",
    "mission_names", "PluginError", "checked_convert", "scenario_digest", "scenario_markdown_table",
    "add_scenario_dir", "find_scenario", "shipped_scenarios", "enc_hook", "DeprecatedSpelling",
    "SessionOptions", "add_session_arguments", "open_session", "options_from_args",
    "ActivityGuard", "TickWindow", "TickProfile", "SectionTimer", "profiler_for", "tick_window", "MAX_DEGRADE", "MAX_PAYLOAD", "TICK_WINDOW", "INCARNATION_STEP",
    "BARRIER_STRIDE", "TICK_AHEAD", "MAX_COORD",
    "MAX_MASK_CHARS", "present_mask", "present_from_mask", "wire_activity",
]
from ._messages import BARRIER_STRIDE, INCARNATION_STEP, MAX_COORD, MAX_DEGRADE, MAX_PAYLOAD, TICK_WINDOW  # noqa: E402  (receiver bounds, docs/protocol.md)
