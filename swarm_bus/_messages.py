"""Typed messages of the wire protocol and their one msgpack codec.

Every message is a msgpack map ``{"v": SCHEMA_VERSION, "k": kind, "src": sender,
"seq": n, ...fields}``. Decoding validates every field (type, range,
finiteness); anything off raises :class:`InvalidMessage` so that the bus can
drop and count it. A different ``v`` raises :class:`SchemaVersionError`, which
names both versions.

The field lists here and docs/protocol.md say the same thing; change both.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar

import msgpack

SCHEMA_VERSION = 1
RING_SECTORS = 16
MAX_COORD = 1e7  # far beyond any arena; a position past it is a corrupt message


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


# --- validators ------------------------------------------------------------
# A validator takes the raw decoded value and returns the value to store, or
# raises ValueError with a short reason. Each one tries the common, valid case
# first with exact type tests (a bool is not a number here; NaN fails every
# range comparison), so that decoding stays cheap; the slow path explains why.
Validator = Callable[[Any], Any]


def _finite(x: Any, lo: float = -MAX_COORD, hi: float = MAX_COORD) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueError(f"expected a number, got {type(x).__name__}")
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{x} is not finite")
    if not lo <= x <= hi:
        raise ValueError(f"{x} is outside [{lo}, {hi}]")
    return x


def _inlined(check: Validator, test: str, **consts: Any) -> Validator:
    # The generated decoders (_build_decoder) inline `test` (an expression over v that is
    # True only for a valid value that is stored unchanged) and call `check` otherwise.
    check._inline = (test, consts)  # type: ignore[attr-defined]
    return check


def number(lo: float = -MAX_COORD, hi: float = MAX_COORD) -> Validator:
    def check(x: Any) -> float:
        if type(x) is float and lo <= x <= hi:
            return x
        return _finite(x, lo, hi)

    return _inlined(check, "type(v) is float and LO <= v <= HI", LO=lo, HI=hi)


def integer(lo: int = 0, hi: int = 2**62) -> Validator:
    def check(x: Any) -> int:
        if type(x) is int and lo <= x <= hi:
            return x
        if isinstance(x, bool) or not isinstance(x, int):
            raise ValueError(f"expected an integer, got {type(x).__name__}")
        if not lo <= x <= hi:
            raise ValueError(f"{x} is outside [{lo}, {hi}]")
        return x

    return _inlined(check, "type(v) is int and LO <= v <= HI", LO=lo, HI=hi)


def boolean(x: Any) -> bool:
    if x is True or x is False:
        return x
    raise ValueError(f"expected a boolean, got {type(x).__name__}")


boolean._inline = ("v is True or v is False", {})  # type: ignore[attr-defined]


def string(max_len: int = 256) -> Validator:
    def check(x: Any) -> str:
        if type(x) is str and len(x) <= max_len:
            return x
        if not isinstance(x, str):
            raise ValueError(f"expected a string, got {type(x).__name__}")
        if len(x) > max_len:
            raise ValueError(f"string longer than {max_len}")
        return x

    return _inlined(check, "type(v) is str and len(v) <= MAXLEN", MAXLEN=max_len)


def one_of(*allowed: str) -> Validator:
    allowed_set = frozenset(allowed)

    def check(x: Any) -> str:
        if type(x) is str and x in allowed_set:
            return x
        raise ValueError(f"{x!r} is not one of {allowed}")

    return _inlined(check, "type(v) is str and v in ALLOWED", ALLOWED=allowed_set)


def optional(inner: Validator) -> Validator:
    return lambda x: None if x is None else inner(x)


def list_of(inner: Validator, max_len: int = 100_000, exact: int | None = None) -> Validator:
    def check(x: Any) -> list:
        if not isinstance(x, (list, tuple)):
            raise ValueError(f"expected a list, got {type(x).__name__}")
        if exact is not None and len(x) != exact:
            raise ValueError(f"expected {exact} items, got {len(x)}")
        if len(x) > max_len:
            raise ValueError(f"more than {max_len} items")
        try:
            return [inner(item) for item in x]
        except ValueError:
            pass
        for i, item in enumerate(x):  # find the bad item, for the message
            try:
                inner(item)
            except ValueError as e:
                raise ValueError(f"[{i}]: {e}") from None
        raise AssertionError("unreachable")

    return check


def point(dims: int = 2) -> Validator:
    """[x, y] (or dims numbers), each finite and within +-MAX_COORD."""
    lo, hi = -MAX_COORD, MAX_COORD
    slow = list_of(number(), exact=dims)

    def check(x: Any) -> list:
        if type(x) is list and len(x) == dims:
            for c in x:
                if type(c) is not float or not lo <= c <= hi:
                    break
            else:
                return x
        return slow(x)

    return check


def dict_of(value: Validator, max_len: int = 10_000) -> Validator:
    def check(x: Any) -> dict:
        if not isinstance(x, dict):
            raise ValueError(f"expected a map, got {type(x).__name__}")
        if len(x) > max_len:
            raise ValueError(f"more than {max_len} entries")
        out = {}
        for k, v in x.items():
            if not isinstance(k, str):
                raise ValueError(f"map key {k!r} is not a string")
            try:
                out[k] = value(v)
            except ValueError as e:
                raise ValueError(f"[{k!r}]: {e}") from None
        return out

    return check


def plain(x: Any, depth: int = 0) -> Any:
    """Free-form data (params, event fields): nested maps/lists of finite scalars and strings."""
    if depth > 8:
        raise ValueError("nested too deep")
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, int):
        return x
    if isinstance(x, float):
        if not math.isfinite(x):
            raise ValueError(f"{x} is not finite")
        return x
    if isinstance(x, (list, tuple)):
        return [plain(v, depth + 1) for v in x]
    if isinstance(x, dict):
        out = {}
        for k, v in x.items():
            if not isinstance(k, str):
                raise ValueError(f"map key {k!r} is not a string")
            out[k] = plain(v, depth + 1)
        return out
    raise ValueError(f"unsupported value of type {type(x).__name__}")


def struct(cls: type) -> Validator:
    """A nested message-like dataclass (no envelope)."""

    def check(x: Any):
        if type(x) is cls:
            # Already validated: the fast decoder converts in place and, on an error in a
            # later field, hands the half-converted map to the reference path. Every
            # validator is idempotent on its own output for this reason.
            return x
        if not isinstance(x, dict):
            raise ValueError(f"expected a map for {cls.__name__}, got {type(x).__name__}")
        try:
            return (_DECODERS.get(cls) or _build_decoder(cls))(x, cls.__name__)  # x is ours: part of a decoded message
        except InvalidMessage as e:
            raise ValueError(e.reason) from None

    return check


ID = string(64)

# --- base ------------------------------------------------------------------
_REGISTRY: dict[str, type["Message"]] = {}


# Per class, built on first use: the field specs, the field names, the field count.
_SPECS: dict[type, tuple] = {}
_NAMES: dict[type, tuple] = {}
_NFIELDS: dict[type, int] = {}


@dataclass
class _Struct:
    """Validated fields; subclasses declare SCHEMA = {field: validator}."""

    SCHEMA: ClassVar[dict[str, Validator]] = {}

    @classmethod
    def _codec_spec(cls) -> tuple:
        """(name, validator, default, default_factory) per field, src/seq excluded; built once per class."""
        spec = _SPECS.get(cls)
        if spec is None:
            spec = tuple(
                (f.name, cls.SCHEMA.get(f.name), f.default, f.default_factory)  # type: ignore[misc]
                for f in dataclasses.fields(cls) if f.name not in ("src", "seq")
            )
            _SPECS[cls] = spec
            _NAMES[cls] = tuple(x[0] for x in spec)
            _NFIELDS[cls] = len(dataclasses.fields(cls))
        return spec

    @classmethod
    def _from_fields(cls, raw: dict, kind: str):
        """Validate `raw` (a decoded map) into an instance; raises InvalidMessage."""
        fast = _DECODERS.get(cls) or _build_decoder(cls)
        return fast(dict(raw), kind)  # the fast decoder rewrites its argument

    @classmethod
    def _from_fields_slow(cls, raw: dict, kind: str):
        # The reference path: field by field, naming the field that fails. The generated
        # fast decoder falls back to it to explain an error.
        obj = cls.__new__(cls)
        d = obj.__dict__
        missing = dataclasses.MISSING
        name = ""
        try:
            for name, check, default, factory in cls._codec_spec():
                if name in raw:
                    d[name] = check(raw[name]) if check is not None else raw[name]
                elif default is not missing:
                    d[name] = default
                elif factory is not missing:
                    d[name] = factory()
                else:
                    raise InvalidMessage(kind, f"missing field {name!r}")
        except ValueError as e:
            if isinstance(e, InvalidMessage):
                raise
            raise InvalidMessage(kind, f"field {name!r}: {e}") from None
        if isinstance(obj, Message):  # the envelope, checked by decode()
            d["src"] = raw.get("src", "")
            d["seq"] = raw.get("seq", 0)
        return obj

    def to_fields(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            if f.name in ("src", "seq"):
                continue
            out[f.name] = _plain_out(getattr(self, f.name))
        return out


_DECODERS: dict[type, Callable[[dict, str], Any]] = {}
_ABSENT = object()


def _decoder_source(cls: type, env: dict[str, Any]) -> list[str]:
    """Straight-line validation of every field of `cls`, rewriting `raw` in place, then
    the instance made from it. Expects `raw` and `kind` in scope."""
    spec = cls._codec_spec()
    names = [f.name for f in dataclasses.fields(cls)]
    env.update({"cls": cls, "new": object.__new__, "ABSENT": _ABSENT, "slow": cls._from_fields_slow,
                "FIELDS": frozenset(names), "NFIELDS": len(names)})
    lines = ["    try:"]
    for i, (name, check, default, factory) in enumerate(spec):
        env[f"c{i}"] = check if check is not None else (lambda x: x)
        inline = getattr(check, "_inline", None)
        if check is None:
            store = "pass"
        elif inline is not None:
            test, consts = inline
            for const, value in consts.items():
                env[f"{const}_{i}"] = value
                test = test.replace(const, f"{const}_{i}")
            store = f"if not ({test}): raw[{name!r}] = c{i}(v)"
        else:
            store = f"raw[{name!r}] = c{i}(v)"
        # raw[name] in a try costs less than raw.get(name) (try is free in 3.11; our
        # encoder always writes every field, so the KeyError path is the rare one).
        lines.append("        try:")
        lines.append(f"            v = raw[{name!r}]")
        lines.append("        except KeyError:")
        if default is not dataclasses.MISSING:
            env[f"d{i}"] = default
            lines.append(f"            raw[{name!r}] = d{i}")
        elif factory is not dataclasses.MISSING:
            env[f"f{i}"] = factory
            lines.append(f"            raw[{name!r}] = f{i}()")
        else:
            lines.append("            return slow(raw, kind)")
        lines.append("        else:")
        lines.append(f"            {store}")
    lines += [
        "    except ValueError:",
        "        return slow(raw, kind)",
        # Every field is in raw now, so a longer raw has extra keys. They must go: an
        # instance attribute named like a method or a class constant (KIND) would shadow it.
        "    if len(raw) != NFIELDS:",
        "        for key in [key for key in raw if key not in FIELDS]:",
        "            del raw[key]",
        "        if len(raw) != NFIELDS:",
        "            return slow(raw, kind)",
        "    obj = new(cls)",
        "    obj.__dict__ = raw",
        "    return obj",
    ]
    return lines


def _build_decoder(cls: type) -> Callable[[dict, str], Any]:
    """Generate, once per class, a straight-line decoder: no per-field loop, no dataclass
    __init__ call, and the decoded map itself becomes the instance's __dict__ (decoding
    sits on every message's receive path). It takes ownership of `raw` and rewrites it
    in place; on any doubt it falls back to the reference path, which names the field."""
    env: dict[str, Any] = {}
    lines = ["def decoder(raw, kind):"] + _decoder_source(cls, env)
    exec(compile("\n".join(lines), f"<decoder {cls.__name__}>", "exec"), env)
    _DECODERS[cls] = env["decoder"]
    return env["decoder"]


def _build_message_decoder(cls: type) -> Callable[[dict, Any], Any]:
    """decoder(raw, expect) for a whole message: the envelope checks, then the fields."""
    env: dict[str, Any] = {"KIND": cls.KIND, "VERSION": SCHEMA_VERSION, "ABSENT": _ABSENT, "InvalidMessage": InvalidMessage,
                           "SchemaVersionError": SchemaVersionError, "check_expect": _check_expect}
    lines = [
        "def decoder(raw, expect):",
        "    kind = KIND",
        "    if expect is not None and expect is not cls:",
        "        check_expect(cls, expect)",
        "    v = raw.get('v')",
        "    if type(v) is not int or v != VERSION:",
        "        raise SchemaVersionError(kind, v)",
        "    src = raw.get('src', ABSENT)",
        "    if type(src) is not str or len(src) > 128:",
        "        if src is not ABSENT:",
        "            raise InvalidMessage(kind, \"field 'src': expected a short string\")",
        "        raw['src'] = ''",
        "    seq = raw.get('seq', ABSENT)",
        "    if type(seq) is not int or seq < 0:",
        "        if seq is not ABSENT:",
        "            raise InvalidMessage(kind, \"field 'seq': expected a non-negative integer\")",
        "        raw['seq'] = 0",
        "    del raw['v'], raw['k']",
    ] + _decoder_source(cls, env)
    exec(compile("\n".join(lines), f"<message decoder {cls.__name__}>", "exec"), env)
    _KIND_DECODERS[cls.KIND] = env["decoder"]
    return env["decoder"]


def _check_expect(cls: type, expect: Any) -> None:
    allowed = expect if isinstance(expect, tuple) else (expect,)
    if cls not in allowed:
        raise InvalidMessage(cls.KIND, f"expected {'/'.join(c.KIND for c in allowed)}")


_KIND_DECODERS: dict[str, Callable[[dict, Any], Any]] = {}


def _plain_out(v: Any) -> Any:
    if isinstance(v, _Struct):
        return v.to_fields()
    if isinstance(v, (list, tuple)):
        return [_plain_out(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain_out(x) for k, x in v.items()}
    return v


@dataclass
class Message(_Struct):
    KIND: ClassVar[str] = ""

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if cls.KIND:
            _REGISTRY[cls.KIND] = cls


# --- messages --------------------------------------------------------------
@dataclass
class BoxSensing(_Struct):
    """What a box-pushing robot senses of the box (never the box's pose)."""

    end: str = "none"  # the end it is at: left | right | none (away, or travelling)
    travelling: bool = False
    pushing: bool = False
    push_completed: bool = False  # its own push finished at this tick
    SCHEMA: ClassVar[dict] = {
        "end": one_of("left", "right", "none"),
        "travelling": boolean,
        "pushing": boolean,
        "push_completed": boolean,
    }


@dataclass
class Sensors(Message):
    """world (or a real robot's driver) -> robot i, once per tick."""

    KIND: ClassVar[str] = "sensors"
    robot: str
    tick: int
    time: float
    pose: list  # [x, y, heading] as the robot believes it (odometry), heading in radians
    sensing_range: float
    targets: list = field(default_factory=list)  # [[dx, dy], ...] world-frame offsets to targets in range
    robots: list = field(default_factory=list)  # [[dx, dy], ...] to teammates in range
    target_ring: list = field(default_factory=list)  # 16 distances, sector s covers [s, s+1) * 2pi/16 from +x; sensing_range = none
    robot_ring: list = field(default_factory=list)
    box: BoxSensing | None = None
    # Lockstep only: robot id -> seq of the last activity message it published before this
    # tick, as the world saw it. A robot waits (bounded) until it has received those, so
    # every process sees teammates' broadcasts of tick t from tick t+1 on: a rerun replays.
    activity_seqs: dict = field(default_factory=dict)
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "activity_seqs": dict_of(integer()),
        "robot": ID,
        "tick": integer(),
        "time": number(0),
        "pose": point(3),
        "sensing_range": number(0),
        "targets": list_of(point()),
        "robots": list_of(point()),
        "target_ring": list_of(number(0), max_len=RING_SECTORS),
        "robot_ring": list_of(number(0), max_len=RING_SECTORS),
        "box": optional(struct(BoxSensing)),
    }


BOX_ACTIONS = ("none", "push", "goto_left", "goto_right", "go_home")


@dataclass
class Command(Message):
    """robot i -> world, once per sensor message; `tick` is the tick it answers."""

    KIND: ClassVar[str] = "command"
    robot: str
    tick: int
    speed: float = 0.0  # distance per tick, clipped by the world to the body's limit
    turn_rate: float = 0.0  # radians per tick, counter-clockwise positive, clipped likewise
    box_action: str = "none"
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "robot": ID,
        "tick": integer(),
        "speed": number(-1e6, 1e6),
        "turn_rate": number(-1e3, 1e3),
        "box_action": one_of(*BOX_ACTIONS),
    }


@dataclass
class TaskCompletion(_Struct):
    task: str
    started: float  # run-clock seconds
    finished: float
    SCHEMA: ClassVar[dict] = {"task": ID, "started": number(0), "finished": number(0)}


@dataclass
class Activity(Message):
    """robot i -> everyone, every 1/rho of the run clock, and at once when a task completes."""

    KIND: ClassVar[str] = "activity"
    robot: str
    tick: int
    time: float
    task: str = ""  # the task of the active behaviour set; "" when idle
    behaviour: str = ""  # the active behaviour set; "" when idle
    body: str = ""
    incarnation: int = 0  # 0 at first start, +1 at every restart
    position: list | None = None  # [x, y] as the robot believes it
    observed_targets: list = field(default_factory=list)  # [[x, y], ...] world frame, as it believes
    robots_present: list = field(default_factory=list)  # ids
    motivation: dict = field(default_factory=dict)  # behaviour set -> level
    impatience: dict = field(default_factory=dict)  # behaviour set -> rate in force (per second)
    acquiescence: dict = field(default_factory=dict)  # behaviour set -> 0/1 (0 = acquiescing)
    category: dict = field(default_factory=dict)  # behaviour set -> 1/2
    boredom: float = 0.0
    threshold: float = 1.0
    sensor_timeout: bool = False  # no sensor message within the safety timeout; commanding a stop
    completed: list = field(default_factory=list)  # [TaskCompletion] since the previous broadcast
    task_times: dict = field(default_factory=dict)  # "robot:task" -> learned task_time (seconds)
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "robot": ID,
        "tick": integer(),
        "time": number(0),
        "task": string(64),
        "behaviour": string(64),
        "body": string(64),
        "incarnation": integer(),
        "position": optional(point()),
        "observed_targets": list_of(point()),
        "robots_present": list_of(ID),
        "motivation": dict_of(number(0)),
        "impatience": dict_of(number(0)),
        "acquiescence": dict_of(integer(0, 1)),
        "category": dict_of(integer(1, 2)),
        "boredom": number(0),
        "threshold": number(0),
        "sensor_timeout": boolean,
        "completed": list_of(struct(TaskCompletion)),
        "task_times": dict_of(number(0)),
    }


@dataclass
class BoxTruth(_Struct):
    left: float  # how far the left end has moved (distance units)
    right: float
    progress: float  # (left + right) / 2
    misalignment: float  # |left - right|
    pushes: dict = field(default_factory=dict)  # robot -> {"left": n, "right": n}
    ends: dict = field(default_factory=dict)  # robot -> "left" | "right" | "none"
    SCHEMA: ClassVar[dict] = {
        "left": number(),
        "right": number(),
        "progress": number(),
        "misalignment": number(0),
        "pushes": dict_of(dict_of(integer())),
        "ends": dict_of(one_of("left", "right", "none")),
    }


@dataclass
class Truth(Message):
    """world -> monitor, once per tick. Robots never subscribe to it."""

    KIND: ClassVar[str] = "truth"
    tick: int
    time: float
    robot_ids: list = field(default_factory=list)
    poses: list = field(default_factory=list)  # [[x, y, heading], ...] in robot_ids order
    alive: list = field(default_factory=list)  # [bool, ...]: the body's agent is running
    targets: list = field(default_factory=list)  # [[x, y], ...]
    observing: list = field(default_factory=list)  # per robot: target indices in its true sensing range (B(t) rows)
    box: BoxTruth | None = None
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "tick": integer(),
        "time": number(0),
        "robot_ids": list_of(ID),
        "poses": list_of(point(3)),
        "alive": list_of(boolean),
        "targets": list_of(point()),
        "observing": list_of(list_of(integer())),
        "box": optional(struct(BoxTruth)),
    }


CLOCK_PHASES = ("barrier", "tick", "paused", "end")


@dataclass
class Clock(Message):
    """world -> everyone. In lockstep, 'barrier' precedes each tick (the monitor applies
    faults due at that tick and answers BarrierAck), then 'tick' as sensors go out."""

    KIND: ClassVar[str] = "clock"
    tick: int
    time: float
    phase: str = "tick"
    mode: str = "lockstep"
    ticks_total: int = 0
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "tick": integer(),
        "time": number(0),
        "phase": one_of(*CLOCK_PHASES),
        "mode": one_of("lockstep", "realtime"),
        "ticks_total": integer(),
    }


FAULT_KINDS = (
    "kill", "stop", "pause", "resume", "restart", "replace",
    "loss", "latency", "partition", "heal", "degrade",
    "world-kill", "monitor-kill",
)


@dataclass
class Fault(Message):
    """A fault: in the scenario's schedule, sent at run time to the monitor, and echoed
    in BarrierAck once applied. `at` is a tick (lockstep) or run-clock seconds / ticks (realtime)."""

    KIND: ClassVar[str] = "fault"
    kind: str
    target: str = ""  # robot id, 'world', 'monitor', or a comma list / group spec in params
    at: float = 0.0
    duration: float = 0.0  # 0 = until undone by another fault
    params: dict = field(default_factory=dict)
    ident: int = 0
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "kind": one_of(*FAULT_KINDS),
        "target": string(256),
        "at": number(0),
        "duration": number(0),
        "params": plain,
        "ident": integer(),
    }


@dataclass
class BarrierAck(Message):
    """monitor -> world: every fault due at `tick` has been applied; `applied` lists them."""

    KIND: ClassVar[str] = "barrier_ack"
    tick: int
    applied: list = field(default_factory=list)  # [Fault fields]
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {"tick": integer(), "applied": list_of(plain)}


PROCESS_ACTIONS = ("kill", "stop", "pause", "resume", "restart", "replace", "start")


@dataclass
class ProcessControl(Message):
    """monitor/cli -> supervisor: act on an OS process."""

    KIND: ClassVar[str] = "process_control"
    action: str
    target: str  # process name: 'robot/r3', 'world', 'monitor'
    params: dict = field(default_factory=dict)
    request: int = 0
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "action": one_of(*PROCESS_ACTIONS),
        "target": string(128),
        "params": plain,
        "request": integer(),
    }


@dataclass
class ProcessReport(Message):
    """supervisor -> everyone: a request done (or failed), or a process exited by itself."""

    KIND: ClassVar[str] = "process_report"
    target: str
    event: str  # done | failed | exited | started
    request: int = 0
    pid: int = 0
    returncode: int | None = None
    detail: str = ""
    incarnation: int = 0  # of the process the report is about (0 = first start)
    expected: bool = False  # exited: true when a request or the shutdown asked for it
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "target": string(128),
        "event": one_of("done", "failed", "exited", "started"),
        "request": integer(),
        "pid": integer(),
        "returncode": optional(integer(-1024, 1024)),
        "detail": string(4096),
        "incarnation": integer(0),
        "expected": boolean,
    }


@dataclass
class ImpairmentControl(Message):
    """monitor -> every process: change link impairments. Never impaired itself."""

    KIND: ClassVar[str] = "impairment"
    op: str  # set (replace all rules) | add | remove (by rule id) | clear
    rules: list = field(default_factory=list)  # rule maps, see swarm_bus.impairment
    tick: int = 0  # lockstep: takes effect for messages of this tick on
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "op": one_of("set", "add", "remove", "clear"),
        "rules": list_of(plain),
        "tick": integer(),
    }


@dataclass
class WorldControl(Message):
    """monitor -> world: a capability change of a body, or a request about the run."""

    KIND: ClassVar[str] = "world_control"
    op: str  # degrade | restore | pause | resume | stop
    robot: str = ""
    params: dict = field(default_factory=dict)
    tick: int = 0
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "op": one_of("degrade", "restore", "pause", "resume", "stop"),
        "robot": string(64),
        "params": plain,
        "tick": integer(),
    }


@dataclass
class MonitorStatus(Message):
    """monitor -> launcher: one-line live status."""

    KIND: ClassVar[str] = "monitor_status"
    tick: int
    observed_fraction: float = 0.0
    robots_alive: int = 0
    faults_applied: int = 0
    text: str = ""
    done: bool = False
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "tick": integer(),
        "observed_fraction": number(0, 1),
        "robots_alive": integer(),
        "faults_applied": integer(),
        "text": string(1024),
        "done": boolean,
    }


@dataclass
class Event(Message):
    """any -> log: something worth recording (a fault applied, a timeout, a decision)."""

    KIND: ClassVar[str] = "event"
    source: str
    name: str
    level: str = "info"
    text: str = ""
    tick: int = 0
    time: float = 0.0
    fields: dict = field(default_factory=dict)
    src: str = ""
    seq: int = 0
    SCHEMA: ClassVar[dict] = {
        "source": string(128),
        "name": string(64),
        "level": one_of("debug", "info", "warning", "error"),
        "text": string(4096),
        "tick": integer(),
        "time": number(0),
        "fields": plain,
    }


MESSAGE_TYPES: dict[str, type[Message]] = _REGISTRY


# --- codec -----------------------------------------------------------------
_local = threading.local()


def _pack_default(obj: Any) -> Any:
    # Called by msgpack only for what it cannot pack itself: nested structs and numpy values.
    if isinstance(obj, _Struct):
        return _field_dict(obj)
    item = getattr(obj, "item", None)  # numpy scalar
    if item is not None and getattr(obj, "ndim", None) == 0:
        return item()
    tolist = getattr(obj, "tolist", None)  # numpy array
    if tolist is not None:
        return tolist()
    raise TypeError(f"cannot encode a {type(obj).__name__}")


def _packer() -> msgpack.Packer:
    # One Packer per thread: far cheaper than packb's per-call Packer, and a Packer is not thread-safe.
    p = getattr(_local, "packer", None)
    if p is None:
        p = _local.packer = msgpack.Packer(use_bin_type=True, default=_pack_default)
    return p


def _field_dict(obj: "_Struct") -> dict:
    cls = type(obj)
    n = _NFIELDS.get(cls)
    if n is None:
        obj._codec_spec()
        n = _NFIELDS[cls]
    d = obj.__dict__
    if len(d) == n:
        return d.copy()  # the usual case: the instance holds exactly its fields
    return {name: getattr(obj, name) for name in _NAMES[cls] + (("src", "seq") if isinstance(obj, Message) else ())}


def _envelope_tail(kind: str) -> bytes:
    # The packed pairs "v": SCHEMA_VERSION, "k": kind, appended after a message's fields.
    tail = _TAILS.get(kind)
    if tail is None:
        tail = _TAILS[kind] = b"".join(msgpack.packb(x, use_bin_type=True) for x in ("v", SCHEMA_VERSION, "k", kind))
    return tail


_TAILS: dict[str, bytes] = {}


def encode(msg: Message, src: str | None = None, seq: int | None = None) -> bytes:
    """One message -> msgpack bytes: its fields plus the envelope (v, k, src, seq)."""
    try:
        p = _local.packer
    except AttributeError:
        p = _packer()
    d = msg.__dict__
    if src is None and seq is None and len(d) == _NFIELDS.get(type(msg)):
        # Fast path: pack the instance's own field dict (src and seq included) and splice
        # the two constant envelope pairs in by rewriting the map header.
        try:
            body = p.pack(d)
        except Exception:
            p.reset()  # a failed pack leaves the buffer dirty
            raise
        n = len(d) + 2
        head = body[0]
        if head & 0xF0 == 0x80 and n <= 15:  # fixmap
            return bytes((0x80 | n,)) + body[1:] + _envelope_tail(msg.KIND)
        if head == 0xDE:  # map16
            return b"\xde" + n.to_bytes(2, "big") + body[3:] + _envelope_tail(msg.KIND)
        if head & 0xF0 == 0x80:  # fixmap that outgrows 15 entries
            return b"\xde" + n.to_bytes(2, "big") + body[1:] + _envelope_tail(msg.KIND)
    body = _field_dict(msg)
    body["v"] = SCHEMA_VERSION
    body["k"] = msg.KIND
    body["src"] = msg.src if src is None else src
    body["seq"] = msg.seq if seq is None else seq
    try:
        return p.pack(body)
    except Exception:
        p.reset()
        raise


def decode(data: bytes, expect: type[Message] | tuple[type[Message], ...] | None = None) -> Message:
    """Decode and validate one message. Raises InvalidMessage (SchemaVersionError for a
    version mismatch); never anything else."""
    try:
        raw = _unpackb(data)  # msgpack >= 1.0 defaults: raw=False, strict_map_key=True
    except Exception as e:  # msgpack raises several types; all mean "not a message"
        raise InvalidMessage("unknown", f"not msgpack ({type(e).__name__})") from None
    try:
        decoder = _KIND_DECODERS[raw["k"]]
    except Exception:  # not a map, no kind, an unhashable kind, or a kind not seen yet
        decoder = _message_decoder_for(raw)
    return decoder(raw, expect)


_unpackb = msgpack.unpackb


def _message_decoder_for(raw: Any) -> Callable[[dict, Any], Any]:
    if type(raw) is not dict:
        raise InvalidMessage("unknown", "not a map")
    kind = raw.get("k")
    cls = MESSAGE_TYPES.get(kind) if type(kind) is str else None
    if cls is None:
        raise InvalidMessage(str(kind)[:32] if kind is not None else "unknown", f"unknown kind {kind!r}")
    return _build_message_decoder(cls)
