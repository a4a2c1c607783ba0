"""The scenario file's schema: msgspec Structs, the same library as the wire messages.

The Structs *are* the schema: msgspec checks types, ranges, choices and unknown
keys while it converts a parsed TOML/JSON file, and ``scenario_json_schema()``
publishes the same thing as a JSON Schema for editors (taplo, Even Better TOML).
What one table cannot say about another (a fault naming a robot, a start pose
inside the arena) is checked by swarm_bus._scenario after the conversion.

Limits that the wire format imposes (coordinates, ids, speeds, times, how many
robots a Sensors message can list) are read from the message classes of
swarm_bus._messages, not copied, so the scenario can never ask for a value
every receiver would drop.

Controllers and missions are plugins (swarm_bus._plugins: entry points, ours
included, or "package.module:factory"); each declares its parameters as its
factory's ``Params`` Struct, which the validator converts a group's parameters to
and ``scenario_json_schema`` joins in. ``register_controller_params(name, schema)``
declares one in this process only (a Struct, a table of Param-like specs, or a
"module:attribute" string naming either).
"""

import math
from typing import Annotated, Any, Literal, Union

import msgspec
from msgspec import UNSET, Meta, UnsetType, field

from . import _fields
from . import _impairment
from . import _keys
from . import _messages as wire
from ._fields import PATTERN_HELP  # noqa: F401  (_schema_doc reads it here)
from ._fields import NAME_PATTERN, Probability, Table, described, integer, number, string
from ._params import Burst, DegradeParams


# --- limits from the wire format ---------------------------------------------
def _field_info(cls: type, name: str) -> Any:
    info = msgspec.inspect.type_info(cls)
    for f in info.fields:
        if f.name == name:
            t = f.type
            while isinstance(t, msgspec.inspect.UnionType):
                t = next(x for x in t.types if not isinstance(x, msgspec.inspect.NoneType))
            return t
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def _upper(cls: type, name: str) -> float:
    return _field_info(cls, name).le


def _max_length(cls: type, name: str) -> int:
    return _field_info(cls, name).max_length


MAX_COORD = wire.MAX_COORD  # every position on the wire is within +-MAX_COORD
ID_LENGTH = _max_length(wire.Sensors, "robot")  # a robot id, as every message carries it
BODY_NAME_LENGTH = _max_length(wire.Activity, "body")
MAX_SPEED = _upper(wire.Command, "speed")  # distance per tick a Command can carry
MAX_TURN_RATE = _upper(wire.Command, "turn_rate")
MAX_SENSING_RANGE = _upper(wire.Sensors, "sensing_range")
MAX_TIME = _upper(wire.Sensors, "time")  # run-clock seconds a Sensors/Activity can carry
MAX_TARGETS = _max_length(wire.Truth, "targets")
MAX_ROBOTS = _max_length(wire.Sensors, "activity_seqs")  # Sensors lists every robot's last activity seq
MAX_THRESHOLD = _upper(wire.Activity, "threshold")
MAX_FAULT_TARGET = _max_length(wire.Fault, "target")
MAX_DEGRADE = _upper(wire.FaultParams, "push_strength")
POLICY_LENGTH = _max_length(wire.FaultParams, "policy")
MAX_PARTITION_GROUPS = _max_length(wire.FaultParams, "groups")
MAX_PAYLOAD = wire.MAX_PAYLOAD  # bytes: receivers drop a bigger sample unread
# Robots are placed inside the arena; odometry noise and offsets to what they see must
# stay on the wire too, hence half the coordinate bound.
MAX_ARENA_RADIUS = MAX_COORD / 2
MAX_NOISE = _fields.MAX_NOISE  # noise std: 50 of them still stay on the wire
MAX_DELAY = _impairment.MAX_DELAY  # impairment latency/jitter (ticks in lockstep, seconds in realtime)
MAX_TICKS = 10_000_000
CHUNK_PATTERN = _keys.CHUNK_PATTERN  # one key chunk: robot ids, group and body names
NAME_LENGTH = 128


# --- field types (swarm_bus._fields: the wire's vocabulary too) ------------------------
Distance = number(0.0, MAX_COORD)
Seconds = number(0.0, MAX_TIME)
RobotId = string(ID_LENGTH, CHUNK_PATTERN, min_length=1)
Chunk = string(ID_LENGTH, CHUNK_PATTERN, min_length=1)
StartPose = Annotated[list[number(-MAX_ARENA_RADIUS, MAX_ARENA_RADIUS)], Meta(min_length=2, max_length=3)]
# a comma list "r0,r1" or a list ["r0", "r1"] of robot ids; '' = every robot (where allowed)
RobotList = Union[string(MAX_FAULT_TARGET), Annotated[list[string(ID_LENGTH + 6)], Meta(max_length=MAX_ROBOTS)]]


# --- [world] --------------------------------------------------------------------
class Obstacle(Table):
    x: number(-MAX_ARENA_RADIUS, MAX_ARENA_RADIUS)
    y: number(-MAX_ARENA_RADIUS, MAX_ARENA_RADIUS)
    radius: number(0.0, MAX_ARENA_RADIUS)


class World(Table):
    kind: Literal["cmommt", "boxpush"] = "cmommt"
    arena_radius: number(1.0, MAX_ARENA_RADIUS, "radius of the disc arena (half the wire's coordinate bound at most)") = 5000.0
    sensing_range: number(0.0, MAX_SENSING_RANGE, "targets and robots within it are sensed (360 degrees)") = 1000.0
    targets: integer(0, MAX_TARGETS) = 10
    target_speed: number(0.0, MAX_SPEED, "distance per tick (at most a robot's command limit, so a step past the wall stays on the wire)") = 20.0
    target_motion: Literal["random", "linear", "evasive"] = "random"
    heading_change_probability: described(Probability, "random motion: chance per tick of a new uniform heading") = 0.05
    evasion_range: Distance = 1000.0
    obstacles: list[Obstacle] = field(default_factory=list)
    sensor_noise_range: number(0.0, MAX_NOISE, "std of range noise, distance units") = 0.0
    sensor_noise_bearing: number(0.0, 2 * math.pi, "std of bearing noise, radians") = 0.0
    sensor_miss_probability: Probability = 0.0
    odometry_noise: number(0.0, MAX_NOISE, "std of the position a robot believes, distance units") = 0.0
    lockstep_deadline: number(0.001, 3600.0, "wall seconds the world waits for a tick's commands") = 2.0
    on_missing_command: Literal["hold", "stop"] = "hold"
    realtime_hz: number(0.01, 1000.0) = 10.0
    start_timeout: number(0.0, 86400.0, "wall seconds the world waits for the expected robots before tick 0") = 60.0
    external_pose_timeout: number(0.01, 3600.0, "wall seconds an external body's latest pose stays usable; "
                               "older, the world sends its robot no sensors (its agent's sensor timeout stops it)") = 1.0
    box_length: Distance = 100.0
    box_misalignment_limit: Distance = 20.0
    box_goal: number(0.0, MAX_COORD, "box pushing: progress at which the box has crossed the room") = 1000.0


# --- [bodies.NAME] ----------------------------------------------------------------
class Body(Table):
    max_speed: number(0.0, MAX_SPEED, "distance per tick (a Command carries at most this)") = 40.0
    max_turn_rate: number(0.0, MAX_TURN_RATE, "radians per tick") = math.pi
    push_strength: number(0.0, MAX_COORD, "box displacement per second of pushing") = 1.0
    push_duration: number(0.0, MAX_TIME, "seconds one push lasts") = 2.0
    can_switch_ends: bool = True
    travel_time: number(0.0, MAX_TIME, "seconds to move from one box end to the other") = 5.0
    sensing_range: number(-1.0, MAX_SENSING_RANGE, "-1 = the world's sensing range") = -1.0
    sensor_noise_range: number(-1.0, MAX_NOISE, "std of range noise; -1 = the world's") = -1.0
    sensor_miss_probability: number(-1.0, 1.0, "-1 = the world's") = -1.0


# Built-in body types; a scenario's [bodies.NAME] adds or overrides.
DEFAULT_BODIES: dict[str, dict] = {
    "cmommt": {},
    "r2": {"push_strength": 1.0, "push_duration": 2.0, "can_switch_ends": True, "travel_time": 5.0},
    "genghis": {"max_speed": 10.0, "push_strength": 0.4, "push_duration": 5.0, "can_switch_ends": False, "travel_time": 0.0},
}


# --- [alliance] -------------------------------------------------------------------
class Alliance(Table):
    tau: number(0.0, MAX_TIME, "seconds of silence before a teammate is presumed dead") = 3.0
    rho: number(1e-6, 1e6, "activity broadcasts per second") = 1.0
    theta: number(1e-9, MAX_THRESHOLD, "activation threshold (an Activity carries it)") = 1.0
    mu: integer(1, 10_000, "trials kept per robot and task") = 10
    strategy: Literal["I", "II", "III"] = "III"
    phase: described(Literal["active", "adaptive", "none"], "none = plain ALLIANCE, no learning") = "adaptive"
    min_delay: number(0.0, MAX_TIME, "seconds; at most max_delay") = 1.0
    max_delay: number(0.0, MAX_TIME, "seconds; at least min_delay") = 10.0
    boredom_rate: number(0.0, MAX_COORD) = 0.0
    boredom_threshold: number(0.0, 1e300) = 1e9
    lambda_factor: number(0.0, MAX_COORD, "lambda = lambda_factor x own task_time") = 3.0
    initial_task_time: number(0.0, MAX_TIME, "task_time before any trial, seconds") = 5.0
    fixed_delta_fast: number(0.0, MAX_COORD, "plain ALLIANCE: impatience rate per second (0 = theta/min_delay)") = 0.0
    fixed_delta_slow: number(0.0, MAX_COORD, "plain ALLIANCE: slow impatience rate per second") = 0.0
    random_increment_period: number(0.0, MAX_TIME, "active learning: seconds per theta*U(0,1) increment (0 = 1/rho)") = 0.0
    fixed_psi: number(0.0, MAX_TIME, "plain ALLIANCE: seconds active before yielding (0 = initial_task_time)") = 0.0
    fixed_lambda: number(0.0, MAX_TIME, "plain ALLIANCE: seconds active before giving up (0 = lambda_factor x initial_task_time)") = 0.0
    sensor_timeout: number(0.0, MAX_TIME, "seconds without a sensor message before the robot stops") = 1.0
    liveness: described(Literal["tau", "gossip"], "presumed dead: tau = the seed's rule (not heard by this robot within tau); gossip = not heard by anyone within tau (broadcasts carry last-heard ticks)") = "tau"
    learn_teammates: described(bool, "ablation: false = teammates' trials are not learned (each keeps initial_task_time)") = True
    broadcast_phase: described(Literal["aligned", "staggered"], "aligned = every robot's cadence of 1/rho starts at its first tick (robots that start together broadcast in the same tick); staggered = robot i of N shifts its cadence, first broadcast included, by i/N of 1/rho, spreading the N-squared fan-out over the period (our option, not the seed's)") = "aligned"


def _all_optional(cls: type, name: str) -> type:
    """The same table with every field optional (unset = inherit): a group's overrides."""
    fields = [(f.name, Union[f.type, UnsetType], UNSET) for f in msgspec.structs.fields(cls)]
    return msgspec.defstruct(name, fields, bases=(Table,), module=__name__)


GroupAlliance = _all_optional(Alliance, "GroupAlliance")


# --- [[robots]] ---------------------------------------------------------------------
class Group(Table):
    name: described(Chunk, "ids are NAME0, NAME1, ... unless ids is given") = "robot"
    count: integer(0, MAX_ROBOTS) = 1
    ids: Annotated[list[RobotId], Meta(max_length=MAX_ROBOTS, description="explicit robot ids (then count is their number)")] = field(default_factory=list)
    body: string(BODY_NAME_LENGTH, CHUNK_PATTERN, "a built-in body (cmommt, r2, genghis) or one of [bodies]") = "cmommt"
    controller: string(256, help="an installed controller (entry point alliance_swarm.controllers) or 'package.module:factory'") = "a-cmommt"
    policy: string(4096, help="file of a learned policy (lazyq, vqql); must exist") = ""
    start: Annotated[list[StartPose], Meta(max_length=MAX_ROBOTS, description="start poses [[x, y, heading], ...] inside the arena; default uniform in the disc from the seed")] = field(default_factory=list)
    box_end: described(Literal["left", "right", "none"], "box pushing: the end the robot starts at") = "none"
    external: described(bool, "the body is outside the world (a real robot, or one another simulator runs): its "
                        "driver reports its pose on robot/<id>/body, the world places it there and senses from it "
                        "(realtime CMOMMT only; docs/porting.md)") = False
    alliance: GroupAlliance = field(default_factory=GroupAlliance)  # type: ignore[valid-type]
    controller_params: described(dict[str, Any], "overrides of [controllers.NAME] for this group; the controller's parameters") = field(default_factory=dict)
    mission: string(256, help="an installed mission (entry point alliance_swarm.missions) or 'package.module:factory'; "
                  "default: the one the controller names, else cmommt") = ""
    mission_params: described(dict[str, Any], "the mission's parameters, checked against the schema it declares") = field(default_factory=dict)


# --- [bus] ----------------------------------------------------------------------------
Patterns = Union[string(256, min_length=1), Annotated[list[string(256, min_length=1)], Meta(min_length=1)]]
Delay = number(0.0, MAX_DELAY, "ticks in lockstep, seconds in realtime")


class ImpairmentRule(Table):
    """One rule of docs/protocol.md "Impairment rules"; unset fields take the engine's defaults."""

    id: Union[string(128), UnsetType] = UNSET
    src: Union[Patterns, UnsetType] = UNSET
    dst: Union[Patterns, UnsetType] = UNSET
    key: Union[string(512, min_length=1), UnsetType] = UNSET
    loss: Union[Probability, UnsetType] = UNSET
    burst: Union[Burst, UnsetType] = UNSET
    latency: Union[Delay, UnsetType] = UNSET
    jitter: Union[Delay, UnsetType] = UNSET
    duplicate: Union[Probability, UnsetType] = UNSET
    block: Union[bool, UnsetType] = UNSET


class BusTable(Table):
    lease_ms: integer(100, 600_000) = 1000
    impairments: described(list[ImpairmentRule], "link rules in force from the start (docs/protocol.md)") = field(default_factory=list)
    router: bool = False


# --- [monitor] --------------------------------------------------------------------------
class MonitorTable(Table):
    fsync_interval: number(0.0, 60.0) = 1.0
    plots: bool = True
    barrier_timeout: number(0.0, 86400.0, "wall seconds the world waits for the monitor at a barrier; longer than "
                         "fault_timeout, because a restart applied at a barrier can take seconds to show liveliness on "
                         "a loaded machine. The world waits only while the monitor is alive") = 30.0
    fault_timeout: number(0.0, 3600.0, "wall seconds the monitor waits for the supervisor's report on a process fault") = 10.0
    status_interval: number(0.01, 60.0, "wall seconds between MonitorStatus messages") = 0.5
    max_missed_share: number(0.0, 1.0, "realtime: the share of robot-ticks that may run without that tick's command (a "
                          "missed deadline: the machine or the robot did not keep up) before the run fails; a process "
                          "fault's robot's misses do not count, and with link or router faults misses are only a note") = 0.05
    crashes: described(Literal["problem", "note"], "a process that exits, or a plugin that raises, with no fault to "
                       "explain it: problem = the run fails (process_crashed); note = crashes are part of the "
                       "experiment, the run's verdict only notes them") = "problem"
    lockstep_misses: described(Literal["problem", "note"], "lockstep: a robot-tick that waited out world.lockstep_deadline "
                               "and ran without its command makes the run differ from the deterministic one `swarm sim` "
                               "computes: problem = the run fails (lockstep_diverged, naming the ticks); note = the "
                               "scenario accepts wall-clock deadlines on purpose") = "problem"
    # Each robot's sensors and commands in the trace: what `swarm replay-robot` feeds through a
    # robot's brain offline (it needs every tick), what MCAP's /sensors and /command show.
    # Off by default: about 0.8 kB per robot and recorded tick (docs/usage.md, "The trace").
    record_io_every: integer(0, 10**9, "record each robot's sensors and commands every k-th tick in trace.rec "
                             "(1 = every tick, as `swarm replay-robot` needs; 0 = off)") = 0
    record_io_robots: Annotated[list[RobotId], Meta(max_length=MAX_ROBOTS, description=(
        "only these robots' sensors and commands (empty = every robot)"))] = field(default_factory=list)


# --- [[faults]] -----------------------------------------------------------------------------
# One Struct per kind, tagged on `kind`, made from the table FAULT_KINDS_SPEC below: each kind
# has its own params (unknown ones refused), says what its target names, and only kinds that
# can be undone take a duration. swarm_bus._scenario checks what one fault cannot say alone
# (the robots it names exist, at < ticks); monitor/_faults.validate_fault runs the same two
# steps on a run-time request. A new kind is one row here (and one in the wire's FAULT_KINDS).
Tick = number(0.0, MAX_TICKS, "tick (lockstep) or tick of the realtime run; 0 <= at < ticks")
Duration = number(0.0, MAX_TICKS, "> 0 schedules the undoing fault at at + duration")


class NoParams(Table):
    pass


class FaultBase(Table, tag_field="kind", kw_only=True):
    at: Tick
    target: string(MAX_FAULT_TARGET) = ""


class Undoable(FaultBase):
    duration: Duration = 0.0


class ReplaceParams(Table):
    body: Union[string(BODY_NAME_LENGTH, CHUNK_PATTERN), UnsetType] = UNSET
    controller: Union[string(256, min_length=1), UnsetType] = UNSET
    policy: Union[string(POLICY_LENGTH, min_length=1), UnsetType] = UNSET


class ServiceParams(Table):
    restart_after: Union[number(0.0, 86400.0, "wall seconds until the service is started again"), UnsetType] = UNSET


# A router outage holds a lockstep run at its barrier (docs/architecture.md "Router faults"), so
# it is measured in wall seconds, and bounded well inside the world's barrier_timeout.
MAX_ROUTER_DOWN = 10.0


class RouterParams(Table):
    restart_after: number(0.0, MAX_ROUTER_DOWN, "wall seconds the router stays down before it is started again on "
                       "the same endpoint (0 = a restart)") = 0.0


class LossParams(Table):
    probability: Union[Probability, UnsetType] = UNSET
    burst: Union[Burst, UnsetType] = UNSET
    dst: Union[RobotList, UnsetType] = UNSET


class LatencyParams(Table):
    latency: Delay
    jitter: Union[Delay, UnsetType] = UNSET
    dst: Union[RobotList, UnsetType] = UNSET


class PartitionParams(Table):
    groups: Annotated[list[RobotList], Meta(min_length=1, max_length=MAX_PARTITION_GROUPS)]
    oneway: Union[bool, UnsetType] = UNSET


class FaultKind(msgspec.Struct, frozen=True):
    """One row of FAULT_KINDS_SPEC: what a fault kind takes."""

    params: type  # its params Struct
    target: str  # "robot" (exactly one id), "robots" (ids, '' = all), "none", or a service name
    undoable: bool = False  # takes a duration (the undoing fault is monitor/_faults.UNDO[kind])
    params_required: bool = False  # params has required fields: no default table
    help: str = ""


FAULT_KINDS_SPEC: dict[str, FaultKind] = {
    "kill": FaultKind(NoParams, "robot", undoable=True, help="SIGKILL"),
    "stop": FaultKind(NoParams, "robot", undoable=True, help="SIGTERM"),
    "pause": FaultKind(NoParams, "robot", undoable=True, help="SIGSTOP (resume: SIGCONT)"),
    "resume": FaultKind(NoParams, "robot"),
    "restart": FaultKind(NoParams, "robot", help="the same id, a new process"),
    "replace": FaultKind(ReplaceParams, "robot", help="the same id with a new body and/or controller"),
    "loss": FaultKind(LossParams, "robots", undoable=True),
    "latency": FaultKind(LatencyParams, "robots", undoable=True, params_required=True),
    "partition": FaultKind(PartitionParams, "none", undoable=True, params_required=True),
    "heal": FaultKind(NoParams, "none"),
    "degrade": FaultKind(DegradeParams, "robot", undoable=True),
    "world-kill": FaultKind(ServiceParams, "world"),
    "monitor-kill": FaultKind(ServiceParams, "monitor"),
    "router": FaultKind(RouterParams, "router", help="kill the Zenoh router, start it again on the same endpoint"),
    "join": FaultKind(NoParams, "robot", help="start a robot declared in [[robots]] that does not run from tick 0 (once)"),
}


def _fault_struct(kind: str, spec: FaultKind) -> type:
    name = "".join(p.capitalize() for p in kind.split("-")) + "Fault"
    params = ("params", spec.params) if spec.params_required else ("params", spec.params, field(default_factory=spec.params))
    return msgspec.defstruct(name, [params], bases=(Undoable if spec.undoable else FaultBase,),
                             tag=kind, kw_only=True, module=__name__)


FAULT_TYPES: dict[str, type] = {kind: _fault_struct(kind, spec) for kind, spec in FAULT_KINDS_SPEC.items()}
if set(FAULT_TYPES) != set(wire.FAULT_KINDS):
    raise TypeError(f"scenario fault kinds {sorted(FAULT_TYPES)} differ from the wire's {sorted(wire.FAULT_KINDS)}")
AnyFault = Union[tuple(FAULT_TYPES.values())]


# --- [hosts.NAME] ------------------------------------------------------------------------
# Where each process runs when a swarm spans several machines (`swarm node`, `swarm up
# --connect`, `swarm compose --hosts`). An entry is a group name, a robot id, "world" or
# "monitor"; whatever no host lists runs where `swarm up` runs.
HostEntry = string(ID_LENGTH + 6, min_length=1)  # "robot/" + a robot id at most


class Host(Table):
    run: Annotated[list[HostEntry], Meta(min_length=1, max_length=MAX_ROBOTS + 2,
                                         description="what runs on this host: group names, robot ids, world, monitor")]


# --- the file ----------------------------------------------------------------------------------
def _default_robots() -> list:
    return [Group(name="robot", count=10)]


class ScenarioFile(Table):
    """A scenario file (TOML, or the resolved JSON a run folder holds)."""

    name: string(NAME_LENGTH, NAME_PATTERN, min_length=1) = "unnamed"
    description: string(4096) = ""
    mode: Literal["lockstep", "realtime"] = "lockstep"
    ticks: integer(1, MAX_TICKS) = 1000
    seed: integer(0, 2**63 - 1) = 0
    tick_seconds: number(1e-4, 60.0, "run-clock seconds per tick (lockstep: simulated; realtime: wall period)") = 0.1
    world: World = field(default_factory=World)
    bodies: Annotated[dict[Chunk, Body], Meta(description="body types by name; built-ins cmommt, r2, genghis can be overridden")] = field(default_factory=dict)
    robots: Annotated[list[Group], Meta(min_length=1, description="robot groups; at least one robot in all")] = field(default_factory=_default_robots)
    alliance: Alliance = field(default_factory=Alliance)
    controllers: Annotated[dict[str, dict[str, Any]], Meta(description="parameters per controller name, each checked against the schema the controller declares")] = field(default_factory=dict)
    bus: BusTable = field(default_factory=BusTable)
    monitor: MonitorTable = field(default_factory=MonitorTable)
    faults: list[AnyFault] = field(default_factory=list)  # type: ignore[valid-type]
    hosts: Annotated[dict[Chunk, Host], Meta(description="hosts by name and what runs on each (`swarm node --host NAME`); "
                                             "what no host lists runs with `swarm up`")] = field(default_factory=dict)


# --- controller parameter schemas -----------------------------------------------------------------
class BoxpushParams(Table):
    pass


def _opt(t: Any, help: str) -> Any:
    return Union[described(t, help), UnsetType]


class LazyqParams(Table):
    policy: _opt(string(4096, min_length=1), "policy file (default: the shipped one)") = UNSET
    neighbours: _opt(integer(1, 100_000), "k of the k-nearest situations looked up (default: the policy's, else 8)") = UNSET
    bound_neighbours: _opt(integer(1, 100_000), "bound on the neighbours counted (default: the policy's)") = UNSET
    utility: _opt(Literal["reinforcement", "return"], "utility of a stored step (default: the policy's)") = UNSET
    tie_break: _opt(Literal["nearest", "mean"], "among equally near situations: the nearest one's action, or the mean utility (default: the policy's, else nearest)") = UNSET
    blind: _opt(Literal["wander", "memory"], "what to do with no target in view (default: the policy's, else memory)") = UNSET
    arena_radius: _opt(number(0.0, MAX_ARENA_RADIUS), "wall avoidance (the mission fills it in)") = UNSET
    wall_margin: _opt(number(1.0, MAX_COORD), "distance from the wall at which it turns back (default 300)") = UNSET
    heading_change_probability: _opt(Probability, "wander: chance per tick of a new heading (default 0.05)") = UNSET
    pair_ticks: _opt(integer(1, 1000), "ticks one memory pair covers: a chosen speed is held that long (default: the policy's, else 1)") = UNSET


class VqqlParams(Table):
    policy: _opt(string(4096, min_length=1), "policy file (default: the shipped one for the attribute count)") = UNSET
    attributes: _opt(Literal[2, 6], "state attributes; must match the policy's") = UNSET
    blind: _opt(Literal["stay", "wander"], "what to do with no target in view (default: the policy's, else stay)") = UNSET
    max_macro_ticks: _opt(integer(1, MAX_TICKS), "ticks one macro action may last (default: the policy's, else 100)") = UNSET
    unvisited: _opt(Literal["random", "nearest", "first"], "action in a state never visited in training (default random)") = UNSET
