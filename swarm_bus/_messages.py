"""Typed messages of the wire protocol and their one msgpack codec.

Every message is a msgpack map ``{"v": SCHEMA_VERSION, "k": kind, "src": sender,
"seq": n, ...fields}``. Decoding validates every field (type, range,
finiteness); anything off raises :class:`InvalidMessage` so that the bus can
drop and count it. A different ``v`` raises :class:`SchemaVersionError`, which
names both versions.

The classes are msgspec Structs: their annotations *are* the schema, and
msgspec's C decoder checks them while it parses (the receive path of every
process runs through it, so validation may not cost Python bytecode per
field). A bound on every float (``ge``/``le``) also rejects NaN and +-inf,
since NaN fails every comparison; the few free-form fields (``plain``: params,
event fields, rules) get one Python pass for finiteness and key types.

The field lists here and docs/protocol.md say the same thing; change both.
"""

import math
from typing import Annotated, Any, ClassVar, Literal, Union

import msgspec
from msgspec import Meta, field

from ._fields import MAX_COORD, MAX_DEGRADE  # noqa: F401  (receiver bounds: swarm_bus's, docs/protocol.md)
from ._fields import ID, MAX_SPEED, MAX_TURN_RATE, dict_of, integer, list_of, number, point, string
# The free-form maps with a schema (fault params, BarrierAck.applied, impairment rules, WorldControl
# params): decode() converts each with msgspec, and keeps the map (swarm_bus._params).
from ._params import AppliedFault, DegradeParams, FaultParams, ImpairmentRuleSpec
from ._explain import explain, path_text
from ._present import MAX_MASK_CHARS, present_from_mask

SCHEMA_VERSION = 2  # 2: Activity.present_mask (docs/protocol.md, "Versions")
RING_SECTORS = 16
PLAIN_DEPTH = 8  # how deep free-form data may nest
# Receivers' bounds (docs/protocol.md, "Receiver checks"):
MAX_PAYLOAD = 1 << 20  # bytes; a sample above it is dropped before it is decoded
TICK_WINDOW = 5  # ticks: a tick further ahead of the receiver's own is refused, never "latest wins"
INCARNATION_STEP = 2  # an incarnation may rise by at most this much from the last one heard
BARRIER_STRIDE = 10  # ticks: BarrierAck.next_barrier lies at most this far past the acked tick


class InvalidMessage(ValueError):
    """A message that failed to decode or validate. ``kind`` is what it claimed to be."""

    def __init__(self, kind: str, reason: str):
        super().__init__(f"invalid {kind} message: {reason}")
        self.kind = kind
        self.reason = reason


class SchemaVersionError(InvalidMessage):
    def __init__(self, kind: str, got: Any):
        super().__init__(kind, f"schema version {got!r} received, this process speaks version {SCHEMA_VERSION}")
        self.got = got


# --- field types (swarm_bus._fields: the same vocabulary as the scenario file's) ---
HeardTick = tuple[ID, integer()]  # [robot id, tick]
Point = point(2)
Pose = point(3)
NonNegative = number(0)
# Free-form data (params, event fields, rules): nested maps/lists of strings, bools,
# ints, finite floats and nil. msgspec decodes it as Any; _check_plain does the rest.
Plain = Any
PlainMap = dict_of(Any)


def _check_plain(x: Any, depth: int = 0) -> None:
    """Raise ValueError unless x is plain data (see Plain); the reason names where."""
    t = type(x)
    if t is str or t is int or t is bool or x is None:
        return
    if t is float:
        if not math.isfinite(x):
            raise ValueError(f"{x} is not finite")
        return
    if depth > PLAIN_DEPTH:
        raise ValueError("nested too deep")
    if t is list:
        for i, item in enumerate(x):
            try:
                _check_plain(item, depth + 1)
            except ValueError as e:
                raise ValueError(f"[{i}]: {e}") from None
        return
    if t is dict:
        for k, item in x.items():
            if type(k) is not str:
                raise ValueError(f"map key {k!r} is not a string")
            try:
                _check_plain(item, depth + 1)
            except ValueError as e:
                raise ValueError(f"[{k!r}]: {e}") from None
        return
    raise ValueError(f"unsupported value of type {t.__name__}")

# --- base ------------------------------------------------------------------
class _VersionNotRead(int):
    """The default of `v`: reads as SCHEMA_VERSION, but decode can tell it from a `v`
    that was on the wire (msgspec leaves a missing field at its default object)."""

    __slots__ = ()


_UNREAD_VERSION = _VersionNotRead(SCHEMA_VERSION)
_ENVELOPE = ("v", "src", "seq")


class _Struct(msgspec.Struct):
    """Validated fields: the annotations are the schema (see the module docstring)."""

    def to_fields(self) -> dict:
        """The fields as plain data (nested structs as maps), the envelope left out."""
        out = msgspec.to_builtins(self, enc_hook=_enc_hook)
        for name in ("k",) + _ENVELOPE:
            out.pop(name, None)
        return out

    @classmethod
    def from_fields(cls, raw: dict, kind: str | None = None):
        """Validate `raw` (a map of this class's fields) into an instance; raises InvalidMessage."""
        kind = kind or getattr(cls, "KIND", cls.__name__)
        try:
            if issubclass(cls, Message):
                data = _encoder.encode({**raw, "v": SCHEMA_VERSION, "k": cls.KIND})
                return decode(data, cls)
            return msgspec.convert(raw, cls)
        except InvalidMessage:
            raise
        except Exception as e:
            raise InvalidMessage(kind, str(e)) from None


class Message(_Struct, tag_field="k", kw_only=True):
    """A wire message: its fields plus the envelope (v, src, seq; k is the struct tag).
    The envelope fields are keyword-only, so positional arguments stay the fields'."""

    KIND: ClassVar[str] = ""
    # Any other version is a decode error (explained as SchemaVersionError); a missing one
    # leaves the default object, which decode tells apart by identity.
    v: Annotated[int, Meta(ge=SCHEMA_VERSION, le=SCHEMA_VERSION)] = _UNREAD_VERSION
    src: string(128) = ""
    seq: integer() = 0


# --- messages --------------------------------------------------------------
class BoxSensing(_Struct):
    """What a box-pushing robot senses of the box (never the box's pose)."""

    end: Literal["left", "right", "none"] = "none"  # the end it is at (none: away, or travelling)
    travelling: bool = False
    pushing: bool = False
    push_completed: bool = False  # its own push finished at this tick


class Sensors(Message, tag="sensors"):
    """world (or a real robot's driver) -> robot i, once per tick."""

    KIND: ClassVar[str] = "sensors"
    robot: ID
    tick: integer()
    time: NonNegative
    pose: Pose  # [x, y, heading] as the robot believes it (odometry), heading in radians
    sensing_range: NonNegative
    targets: list_of(Point) = field(default_factory=list)  # [[dx, dy], ...] world-frame offsets to targets in range
    robots: list_of(Point) = field(default_factory=list)  # [[dx, dy], ...] to teammates in range
    # 16 distances, sector s covers [s, s+1) * 2pi/16 from +x; sensing_range = none
    target_ring: list_of(NonNegative, RING_SECTORS) = field(default_factory=list)
    robot_ring: list_of(NonNegative, RING_SECTORS) = field(default_factory=list)
    box: BoxSensing | None = None
    # Lockstep only (a realtime world sends it empty): robot id -> seq of the last activity
    # message it published before this tick, as the world saw it. A robot waits (bounded)
    # until it has received those, so every process sees teammates' broadcasts of tick t from
    # tick t+1 on: a rerun replays.
    activity_seqs: dict_of(integer()) = field(default_factory=dict)


class BodyPose(Message, tag="body_pose"):
    """a real (external) body's driver -> world, at the driver's rate: where the body is, in the
    world's frame (robots[].external; docs/porting.md "A real robot among simulated ones"). The
    world places the body there at its next tick and senses from it."""

    KIND: ClassVar[str] = "body_pose"
    robot: ID
    tick: integer()  # the driver's own counter (judged per source, like a driver's sensors)
    pose: Pose  # [x, y, heading] in the world's frame, heading in radians


BOX_ACTIONS = ("none", "push", "goto_left", "goto_right", "go_home")


class Command(Message, tag="command"):
    """robot i -> world, once per sensor message; `tick` is the tick it answers."""

    KIND: ClassVar[str] = "command"
    robot: ID
    tick: integer()
    speed: number(-MAX_SPEED, MAX_SPEED) = 0.0  # distance per tick, clipped by the world to the body's limit
    turn_rate: number(-MAX_TURN_RATE, MAX_TURN_RATE) = 0.0  # radians per tick, counter-clockwise positive, clipped likewise
    box_action: Literal[BOX_ACTIONS] = "none"  # type: ignore[valid-type]
    # Lockstep: seq of the last Activity this robot published before this command (0: none, or a
    # driver that does not say). The world lists it in the next Sensors.activity_seqs: what was
    # sent, not what happened to arrive (a command can overtake its activity on another key).
    activity_seq: integer() = 0
    # Lockstep: the robot has no sensors for this tick (its sensors link lost or delayed them,
    # docs/protocol.md "Impairments in lockstep"): it did not act, and the world applies the
    # body's on_missing_command rule without waiting. A driver never sets it.
    skipped: bool = False


class TaskCompletion(_Struct):
    task: ID
    started: NonNegative  # run-clock seconds
    finished: NonNegative


class Activity(Message, tag="activity"):
    """robot i -> everyone, every 1/rho of the run clock, and at once when a task completes."""

    KIND: ClassVar[str] = "activity"
    robot: ID
    tick: integer()
    time: NonNegative
    task: string(64) = ""  # the task of the active behaviour set; "" when idle
    behaviour: string(64) = ""  # the active behaviour set; "" when idle
    body: string(64) = ""
    incarnation: integer() = 0  # 0 at first start, +1 at every restart
    position: Point | None = None  # [x, y] as the robot believes it
    observed_targets: list_of(Point) = field(default_factory=list)  # [[x, y], ...] world frame, as it believes
    robots_present: list_of(ID) = field(default_factory=list)  # ids
    # robots_present as a bitmap over the scenario's robot list (swarm_bus/_present.py); a receiver's
    # ActivityGuard turns it back into robots_present
    present_mask: Annotated[str, Meta(max_length=MAX_MASK_CHARS, pattern="^[0-9a-f]*$")] = ""
    motivation: dict_of(NonNegative) = field(default_factory=dict)  # behaviour set -> level
    impatience: dict_of(NonNegative) = field(default_factory=dict)  # behaviour set -> rate in force (per second)
    acquiescence: dict_of(integer(0, 1)) = field(default_factory=dict)  # behaviour set -> 0/1 (0 = acquiescing)
    category: dict_of(integer(1, 2)) = field(default_factory=dict)  # behaviour set -> 1/2
    boredom: NonNegative = 0.0
    threshold: NonNegative = 1.0
    sensor_timeout: bool = False  # no sensor message within the safety timeout; commanding a stop
    completed: list_of(TaskCompletion) = field(default_factory=list)  # since the previous broadcast
    task_times: dict_of(NonNegative) = field(default_factory=dict)  # "robot:task" -> learned task_time (seconds)
    # alliance.liveness = "gossip": [[teammate, tick of its newest broadcast known to the sender], ...];
    # receivers use at most one entry per robot of the scenario (robot_agent/alliance/_liveness.py)
    heard: list_of(HeardTick, 10_000) = field(default_factory=list)


class TeammateActivity(Activity, tag="activity"):
    """An Activity as a teammate's robot process decodes it: the same message, with
    `robots_present` kept as its undecoded msgpack (a msgspec.Raw slice of the sample).
    That list is the sender's view of *its* teammates: the monitor scores it, no robot acts
    on it (a robot's own robots_present comes from its own ALLIANCE core). At 100 robots its
    99 ids were about three quarters of a broadcast's decode, ten broadcasts a tick per
    robot. Every field a robot reads is decoded and validated as in Activity; the raw part
    is still parsed as msgpack (a malformed one is a decode error) and bounded by
    MAX_PAYLOAD. present() decodes and validates it for whoever needs it."""

    KIND: ClassVar[str] = "activity"
    robots_present: msgspec.Raw = field(default_factory=lambda: _EMPTY_LIST)  # type: ignore[assignment]

    def present(self, order=None) -> list[str]:
        """The sender's robots_present, decoded and validated (InvalidMessage if it is not a list of ids);
        `order`: the scenario's robot list, for a broadcast that sent it as its present_mask."""
        try:
            if self.present_mask and order is not None:
                return present_from_mask(self.present_mask, order)
            return _present_decoder.decode(self.robots_present)
        except Exception as e:
            raise InvalidMessage("activity", f"field 'robots_present': {_lower(str(e))}") from None


class BoxTruth(_Struct):
    left: number()  # how far the left end has moved (distance units)
    right: number()
    progress: number()  # (left + right) / 2
    misalignment: NonNegative  # |left - right|
    pushes: dict_of(dict_of(integer())) = field(default_factory=dict)  # robot -> {"left": n, "right": n}
    ends: dict_of(Literal["left", "right", "none"]) = field(default_factory=dict)  # robot -> end
    pushing: dict_of(Literal["left", "right"]) = field(default_factory=dict)  # robot -> end it is pushing now (pushers only)


class Truth(Message, tag="truth"):
    """world -> monitor, once per tick. Robots never subscribe to it."""

    KIND: ClassVar[str] = "truth"
    tick: integer()
    time: NonNegative
    robot_ids: list_of(ID) = field(default_factory=list)
    poses: list_of(Pose) = field(default_factory=list)  # [[x, y, heading], ...] in robot_ids order
    alive: list_of(bool) = field(default_factory=list)  # [bool, ...]: the body's agent is running
    targets: list_of(Point) = field(default_factory=list)  # [[x, y], ...]
    # per robot: target indices in its true sensing range (B(t) rows)
    observing: list_of(list_of(integer())) = field(default_factory=list)
    box: BoxTruth | None = None
    # realtime, robots with an external body: robot id -> wall seconds between its driver's pose
    # that the world used for this tick and the tick (-1: no pose yet, the body not placed)
    pose_age: dict_of(number(-1.0, 1e9)) = field(default_factory=dict)


CLOCK_PHASES = ("barrier", "tick", "paused", "end")


class Clock(Message, tag="clock"):
    """world -> everyone. In lockstep, 'barrier' precedes each tick (the monitor applies
    faults due at that tick and answers BarrierAck), then 'tick' as sensors go out."""

    KIND: ClassVar[str] = "clock"
    tick: integer()
    time: NonNegative
    phase: Literal[CLOCK_PHASES] = "tick"  # type: ignore[valid-type]
    mode: Literal["lockstep", "realtime"] = "lockstep"
    ticks_total: integer() = 0


FAULT_KINDS = (
    "kill", "stop", "pause", "resume", "restart", "replace",
    "loss", "latency", "partition", "heal", "degrade",
    "world-kill", "monitor-kill",
    "router",  # kill the Zenoh router process of the run, start it again on the same endpoint
    "join",  # start a robot declared in the scenario but not running from tick 0
)


class Fault(Message, tag="fault"):
    """A fault: in the scenario's schedule, sent at run time to the monitor, and echoed
    in BarrierAck once applied. `at` is a tick (lockstep) or run-clock seconds / ticks (realtime)."""

    KIND: ClassVar[str] = "fault"
    kind: Literal[FAULT_KINDS]  # type: ignore[valid-type]
    target: string(256) = ""  # robot id, 'world', 'monitor', or a comma list / group spec in params
    at: NonNegative = 0.0
    duration: NonNegative = 0.0  # 0 = until undone by another fault
    params: PlainMap = field(default_factory=dict)
    ident: integer() = 0


class BarrierAck(Message, tag="barrier_ack"):
    """monitor -> world: every fault due at `tick` has been applied; `applied` lists them."""

    KIND: ClassVar[str] = "barrier_ack"
    tick: integer()
    applied: list_of(Plain) = field(default_factory=list)  # [Fault fields]
    # The next tick the world holds a barrier for: nothing is due at the ticks between (0, or
    # tick + 1: the next one). One round trip then covers several ticks.
    next_barrier: integer() = 0


PROCESS_ACTIONS = ("kill", "stop", "pause", "resume", "restart", "replace", "start")


class ProcessControl(Message, tag="process_control"):
    """monitor -> supervisor: act on an OS process (the supervisor refuses it from anyone else)."""

    KIND: ClassVar[str] = "process_control"
    action: Literal[PROCESS_ACTIONS]  # type: ignore[valid-type]
    target: string(128)  # process name: 'robot/r3', 'world', 'monitor'
    params: PlainMap = field(default_factory=dict)
    request: integer() = 0


class ProcessReport(Message, tag="process_report"):
    """supervisor -> everyone: a request done (or failed), or a process exited by itself."""

    KIND: ClassVar[str] = "process_report"
    target: string(128)
    event: Literal["done", "failed", "exited", "started"]
    request: integer() = 0
    pid: integer() = 0
    returncode: integer(-1024, 1024) | None = None
    detail: string(4096) = ""
    incarnation: integer() = 0  # of the process the report is about (0 = first start)
    expected: bool = False  # exited: true when a request or the shutdown asked for it
    # failed: the target was not in the state the action acts on (a signal to a process that is
    # not running, a start of one that is): nothing changed, as deploy/sim.py has it too
    moot: bool = False


class ImpairmentControl(Message, tag="impairment"):
    """monitor -> every process: change link impairments. Never impaired itself."""

    KIND: ClassVar[str] = "impairment"
    op: Literal["set", "add", "remove", "clear"]  # set (replace all rules) | add | remove (by rule id) | clear
    rules: list_of(Plain) = field(default_factory=list)  # rule maps, see swarm_bus.impairment
    tick: integer() = 0  # lockstep: takes effect for messages of this tick on


class WorldControl(Message, tag="world_control"):
    """monitor -> world: a capability change of a body, or a request about the run."""

    KIND: ClassVar[str] = "world_control"
    op: Literal["degrade", "restore", "pause", "resume", "stop"]
    robot: string(64) = ""
    params: PlainMap = field(default_factory=dict)
    tick: integer() = 0


class MonitorStatus(Message, tag="monitor_status"):
    """monitor -> launcher: one-line live status."""

    KIND: ClassVar[str] = "monitor_status"
    tick: integer()
    observed_fraction: number(0, 1) = 0.0
    robots_alive: integer() = 0
    faults_applied: integer() = 0
    text: string(1024) = ""
    done: bool = False


class Event(Message, tag="event"):
    """any -> log: something worth recording (a fault applied, a timeout, a decision)."""

    KIND: ClassVar[str] = "event"
    source: string(128)
    name: string(64)
    level: Literal["debug", "info", "warning", "error"] = "info"
    text: string(4096) = ""
    tick: integer() = 0
    time: NonNegative = 0.0
    fields: PlainMap = field(default_factory=dict)


MESSAGE_TYPES: dict[str, type[Message]] = {}
for _cls in Message.__subclasses__():
    if _cls.__struct_config__.tag != _cls.KIND:
        raise TypeError(f"{_cls.__name__}: the struct tag must be its KIND {_cls.KIND!r}")
    MESSAGE_TYPES[_cls.KIND] = _cls

# Counters and the once-per-kind logs of a Bus are keyed by these names only: a sender inventing
# kinds cannot grow them or defeat the throttle (everything else is "other").
_KNOWN_KINDS = frozenset(MESSAGE_TYPES) | {"unknown", "oversize"}


def bounded_kind(kind: str) -> str:
    return kind if kind in _KNOWN_KINDS else "other"


# The fields typed Plain, per class: msgspec only parses them, _check_plain validates.
_PLAIN_FIELDS: dict[type, tuple[str, ...]] = {Event: ("fields",)}
# The free-form maps with a schema: decode() converts them with msgspec (see _Typed) and keeps the map.
_TYPED_FIELDS: dict[type, tuple[tuple[str, Any], ...]] = {
    Fault: (("params", FaultParams),), BarrierAck: (("applied", list[AppliedFault]),),
    ProcessControl: (("params", FaultParams),), WorldControl: (("params", DegradeParams),),
    ImpairmentControl: (("rules", list[Union[string(128), ImpairmentRuleSpec]]),),
}




# --- codec -----------------------------------------------------------------
def _enc_hook(obj: Any) -> Any:
    # Called by msgspec only for what it cannot encode itself.
    if type(obj) is _VersionNotRead:
        return SCHEMA_VERSION
    item = getattr(obj, "item", None)  # numpy scalar
    if item is not None and getattr(obj, "ndim", None) == 0:
        return item()
    tolist = getattr(obj, "tolist", None)  # numpy array
    if tolist is not None:
        return tolist()
    raise TypeError(f"cannot encode a {type(obj).__name__}")


# msgspec's Encoder and Decoder hold no per-call state: one of each serves every thread.
_encoder = msgspec.msgpack.Encoder(enc_hook=_enc_hook)
_decoder = msgspec.msgpack.Decoder(Union[tuple(MESSAGE_TYPES.values())])  # tagged on "k"
_untyped = msgspec.msgpack.Decoder()
_EMPTY_LIST = msgspec.Raw(b"\x90")  # msgpack's empty array
_present_decoder = msgspec.msgpack.Decoder(list_of(ID))
# expect= classes decoded by a decoder of their own (a narrower view of one kind; see TeammateActivity)
_NARROW = {TeammateActivity: msgspec.msgpack.Decoder(TeammateActivity)}


def encode(msg: Message, src: str | None = None, seq: int | None = None) -> bytes:
    """One message -> msgpack bytes: its fields plus the envelope (v, k, src, seq)."""
    if src is not None or seq is not None:
        msg = msgspec.structs.replace(msg, src=msg.src if src is None else src, seq=msg.seq if seq is None else seq)
    if msg.v is _UNREAD_VERSION:
        # One attribute store here saves msgspec a call of _enc_hook per message.
        msg.v = SCHEMA_VERSION
    return _encoder.encode(msg)


def decode(data: bytes, expect: type[Message] | tuple[type[Message], ...] | None = None) -> Message:
    """Decode and validate one message. Raises InvalidMessage (SchemaVersionError for a
    version mismatch); never anything else."""
    narrow = _NARROW.get(expect)  # type: ignore[arg-type]
    try:
        msg = (narrow or _decoder).decode(data)
    except Exception as e:  # msgspec's DecodeError/ValidationError, OverflowError for huge ints, ...
        if narrow is not None:
            # The same explanation as without the narrow view: another kind is "expected <kind>".
            raise _narrow_refusal(data, expect, e) from None  # type: ignore[arg-type]
        raise _refusal(data, e) from None
    cls = msg.__class__
    if msg.v is _UNREAD_VERSION:
        raise SchemaVersionError(cls.KIND, None)
    if expect is not None and cls is not expect and (type(expect) is not tuple or cls not in expect):
        allowed = expect if isinstance(expect, tuple) else (expect,)
        raise InvalidMessage(cls.KIND, f"expected {'/'.join(c.KIND for c in allowed)}")
    typed = _TYPED_FIELDS.get(cls)
    if typed is not None:
        for name, schema in typed:
            value = getattr(msg, name)
            try:
                msgspec.convert(value, schema)
            except msgspec.ValidationError as e:
                raise _field_refusal(cls.KIND, [name], e, schema, value) from None
    plain = _PLAIN_FIELDS.get(cls)
    if plain is not None:
        for name in plain:
            try:
                _check_plain(getattr(msg, name))
            except ValueError as e:
                raise InvalidMessage(cls.KIND, f"field {name!r}: {e}") from None
    return msg


def _narrow_refusal(data: bytes, expect: type[Message], error: Exception) -> InvalidMessage:
    """The InvalidMessage the full decoder gives for what a narrow view refused."""
    try:
        other = _decoder.decode(data)
    except Exception as e:
        return _refusal(data, e)
    if other.__class__.KIND == expect.KIND:  # valid in full but not in the view: cannot happen, say so
        return InvalidMessage(expect.KIND, f"{type(error).__name__}: {error}")
    return InvalidMessage(other.__class__.KIND, f"expected {expect.KIND}")


def _lower(text: str) -> str:
    return text[:1].lower() + text[1:]


# --- explaining a rejection (the cold path) ----------------------------------
def _refusal(data: bytes, error: Exception) -> InvalidMessage:
    """The InvalidMessage for `data`, which the typed decoder rejected with `error`:
    which kind it claimed, and which field failed how."""
    try:
        return _refusal_unsafe(data, error)
    except Exception as e:  # never anything but InvalidMessage out of decode
        return InvalidMessage("unknown", f"{error} ({type(e).__name__} while explaining)")


def _refusal_unsafe(data: bytes, error: Exception) -> InvalidMessage:
    try:
        raw = _untyped.decode(data)
    except Exception as e:
        return InvalidMessage("unknown", f"not msgpack ({type(e).__name__}: {e})")
    if type(raw) is not dict:
        return InvalidMessage("unknown", "not a map")
    kind = raw.get("k")
    cls = MESSAGE_TYPES.get(kind) if type(kind) is str else None
    if cls is None:
        return InvalidMessage(str(kind)[:32] if kind is not None else "unknown", f"unknown kind {kind!r}")
    version = raw.get("v")
    if type(version) is not int or version != SCHEMA_VERSION:
        return SchemaVersionError(kind, version)
    if not isinstance(error, msgspec.ValidationError):
        return InvalidMessage(kind, f"{type(error).__name__}: {error}")
    return _field_refusal(kind, [], error, cls, raw)


def _field_refusal(kind: str, prefix: list, error: msgspec.ValidationError, root: Any, raw: Any) -> InvalidMessage:
    """The field and what is wrong with it, as the scenario's checks say it (swarm_bus._explain)."""
    try:
        steps, detail = explain(error, root, raw)
    except Exception as e:  # never anything but InvalidMessage out of decode
        return InvalidMessage(kind, f"{error} ({type(e).__name__} while explaining)")
    steps = prefix + steps
    # where: 'tick', 'pose[1]', 'box.end', 'completed[0].finished', 'activity_seqs[...]' (a map value)
    return InvalidMessage(kind, f"field {path_text(steps)!r}: {detail}" if steps else detail)
