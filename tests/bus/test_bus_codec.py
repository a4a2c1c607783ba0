"""The codec: every message kind round-trips; every kind of bad input is rejected with a
clear InvalidMessage (never another exception), and a Bus drops and counts it."""

from __future__ import annotations

import math
from collections import Counter

import msgpack
import numpy as np
import pytest

import swarm_bus
from swarm_bus import (
    Activity, BarrierAck, BodyPose, BoxSensing, BoxTruth, ClockMessage, Command, Event, Fault, ImpairmentControl,
    InvalidMessage, MonitorStatus, ProcessControl, ProcessReport, SchemaVersionError, Sensors, TaskCompletion,
    Truth, WorldControl, decode, encode,
)
from swarm_bus._messages import MESSAGE_TYPES
from tests.helpers import wait_until

SAMPLES = [
    Sensors(robot="r1", tick=3, time=0.3, pose=[1.0, -2.0, 0.5], sensing_range=1000.0, targets=[[10.0, 20.0]],
            robots=[[-5.0, 1.5]], target_ring=[1000.0] * 16, robot_ring=[3.0] * 16, box=BoxSensing(end="left", pushing=True),
            activity_seqs={"r2": 4, "r3": 0}),
    Command(robot="r1", tick=3, speed=12.5, turn_rate=-0.25, box_action="push"),
    Activity(robot="r1", tick=3, time=0.3, task="observe", behaviour="track", body="cmommt", incarnation=2,
             position=[1.0, 2.0], observed_targets=[[3.0, 4.0]], robots_present=["r2"], motivation={"track": 0.4},
             impatience={"track": 0.1}, acquiescence={"track": 1}, category={"track": 2}, boredom=0.1, threshold=1.0,
             sensor_timeout=False, completed=[TaskCompletion("push", 1.0, 2.5)], task_times={"r1:push": 1.5}),
    Truth(tick=3, time=0.3, robot_ids=["r1", "r2"], poses=[[0.0, 0.0, 0.0], [1.0, 1.0, 3.0]], alive=[True, False],
          targets=[[5.0, 5.0]], observing=[[0], []],
          box=BoxTruth(left=1.0, right=2.0, progress=1.5, misalignment=1.0, pushes={"r1": {"left": 2}}, ends={"r1": "left"})),
    ClockMessage(tick=3, time=0.3, phase="barrier", mode="lockstep", ticks_total=10),
    Fault(kind="partition", target="", at=5.0, duration=2.0, params={"groups": [["r1"], ["r2"]], "oneway": False}, ident=7),
    BarrierAck(tick=3, applied=[{"kind": "kill", "target": "r2"}]),
    ProcessControl(action="restart", target="robot/r2", params={"body": "r2"}, request=9),
    ProcessReport(target="robot/r2", event="done", request=9, pid=1234, returncode=None, detail="ok"),
    ImpairmentControl(op="add", rules=[{"id": "l", "loss": 0.5}], tick=4),
    WorldControl(op="degrade", robot="r1", params={"max_speed": 10.0}, tick=4),
    MonitorStatus(tick=3, observed_fraction=0.5, robots_alive=2, faults_applied=1, text="t=3", done=False),
    Event(source="robot/r1", name="timeout", level="warning", text="no sensors", tick=3, time=0.3, fields={"n": 1}),
    BodyPose(robot="h0", tick=12, pose=[100.0, -20.0, 1.5]),
]


def test_every_kind_has_a_sample():
    assert {type(m).KIND for m in SAMPLES} == set(MESSAGE_TYPES)


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: m.KIND)
def test_round_trip(msg):
    data = encode(msg, src="robot/r9", seq=42)
    back = decode(data)
    assert type(back) is type(msg)
    assert back.src == "robot/r9" and back.seq == 42
    msg.src, msg.seq = "robot/r9", 42
    assert back == msg
    assert decode(encode(back)) == back  # a decoded message re-encodes to the same thing
    assert decode(data, type(msg)) == msg  # expect= the right class


def test_numpy_values_encode_as_plain_numbers():
    a = Activity(robot="r1", tick=np.int64(2).item(), time=np.float64(0.5), position=np.array([1.0, 2.0]))
    back = decode(encode(a))
    assert back.position == [1.0, 2.0] and type(back.time) is float


def test_int_for_float_field_is_accepted_as_float():
    raw = msgpack.unpackb(encode(Command(robot="r1", tick=1)))
    raw["speed"] = 3
    back = decode(msgpack.packb(raw))
    assert back.speed == 3.0 and type(back.speed) is float


def _raw(msg) -> dict:
    return msgpack.unpackb(encode(msg, src="world", seq=1))


def _mutated(msg, **changes) -> bytes:
    raw = _raw(msg)
    for k, v in changes.items():
        if v is KeyError:
            del raw[k]
        else:
            raw[k] = v
    return msgpack.packb(raw)


SENSORS = SAMPLES[0]
BAD = {
    "not msgpack": (b"\xc1\xff\x00garbage", "unknown", "not msgpack"),
    "truncated": (encode(SENSORS)[:-3], "unknown", "not msgpack"),
    "not a map": (msgpack.packb([1, 2, 3]), "unknown", "not a map"),
    "unknown kind": (_mutated(SENSORS, k="teleport"), "teleport", "unknown kind"),
    "no kind": (_mutated(SENSORS, k=KeyError), "unknown", "unknown kind"),
    "missing field": (_mutated(SENSORS, robot=KeyError), "sensors", "field 'robot': is required"),
    "wrong type": (_mutated(SENSORS, tick="3"), "sensors", "field 'tick': expected an integer, got str '3'"),
    "bool for int": (_mutated(SENSORS, tick=True), "sensors", "field 'tick': expected an integer, got bool True"),
    "NaN": (_mutated(SENSORS, time=math.nan), "sensors", "field 'time': nan is not a finite number; allowed: 0 to 1e+07"),
    "inf": (_mutated(SENSORS, sensing_range=math.inf), "sensors", "field 'sensing_range': inf is not a finite number"),
    "NaN in a point": (_mutated(SENSORS, pose=[0.0, math.nan, 0.0]), "sensors", "field 'pose[1]': nan is not a finite number; allowed: -1e+07 to 1e+07"),
    "position out of range": (_mutated(SENSORS, targets=[[1e300, 0.0]]), "sensors", "field 'targets[0][0]': 1e+300 is above the maximum"),
    "negative range": (_mutated(SENSORS, sensing_range=-1.0), "sensors", "field 'sensing_range': -1.0 is below the minimum 0.0 (allowed: 0 to 1e+07)"),
    "wrong length": (_mutated(SENSORS, pose=[1.0, 2.0]), "sensors", "field 'pose': expected a list of at least 3 items, got 2"),
    "too many ring sectors": (_mutated(SENSORS, target_ring=[1.0] * 17), "sensors", "field 'target_ring': expected a list of at most 16 items, got 17"),
    "bad enum": (_mutated(SAMPLES[1], box_action="fly"), "command", "field 'box_action': 'fly' is not allowed; allowed values are 'go_home', 'goto_left'"),
    "nested struct field": (_mutated(SENSORS, box={"end": "middle"}), "sensors", "field 'box.end': 'middle' is not allowed; allowed values are 'left', 'none', 'right'"),
    "nested struct not a map": (_mutated(SENSORS, box=[1]), "sensors", "field 'box': expected a table or nothing, got array [1]"),
    "nested struct missing": (_mutated(SAMPLES[2], completed=[{"task": "x", "started": 0.0}]), "activity", "field 'completed[0].finished': is required"),
    "dict value": (_mutated(SENSORS, activity_seqs={"r2": -1}), "sensors", "field 'activity_seqs[...]': a value is below the minimum 0"),
    "bad src": (_mutated(SENSORS, src=5), "sensors", "field 'src'"),
    "bad seq": (_mutated(SENSORS, seq=-2), "sensors", "field 'seq'"),
    "NaN in typed params": (_mutated(SAMPLES[5], params={"probability": math.nan}), "fault", "field 'params.probability': nan is not a finite number; allowed: 0 to 1"),
    "unknown fault param": (_mutated(SAMPLES[5], params={"p": 1}), "fault", "field 'params.p': unknown key; allowed keys here are: body, burst, controller, dst"),
    "string too long": (_mutated(SAMPLES[1], robot="x" * 65), "command", "field 'robot': 'xxxxxxxx"),
}


@pytest.mark.parametrize("name", list(BAD))
def test_invalid_input_raises_invalid_message(name):
    data, kind, reason = BAD[name]
    with pytest.raises(InvalidMessage) as err:
        decode(data)
    assert err.value.kind == kind
    assert reason in str(err.value), str(err.value)


def test_schema_version_error_names_both_versions():
    data = _mutated(SENSORS, v=1)  # a sender of version 1 (robots_present as a list only)
    with pytest.raises(SchemaVersionError) as err:
        decode(data)
    text = str(err.value)
    assert "version 1 received" in text and f"version {swarm_bus.SCHEMA_VERSION}" in text and err.value.kind == "sensors"
    with pytest.raises(SchemaVersionError):
        decode(_mutated(SENSORS, v=KeyError))
    with pytest.raises(SchemaVersionError):
        decode(_mutated(SENSORS, v=True))  # True == 1 but is not the version


def test_expect_rejects_other_kinds():
    with pytest.raises(InvalidMessage, match="expected command"):
        decode(encode(SENSORS), Command)
    assert isinstance(decode(encode(SENSORS), (Command, Sensors)), Sensors)


def test_unknown_fields_never_shadow_the_class():
    raw = _raw(SAMPLES[1])
    raw.update({"KIND": "evil", "to_fields": 1, "extra": [1]})
    back = decode(msgpack.packb(raw))
    assert back.KIND == "command" and callable(back.to_fields) and not hasattr(back, "extra")


def test_decode_never_raises_anything_else():
    # A cheap fuzz: every single-byte corruption of a valid message either decodes or is InvalidMessage.
    data = bytearray(encode(SAMPLES[2]))
    for i in range(len(data)):
        for b in (0x00, 0xC1, 0xFF, 0x7F):
            bad = bytearray(data)
            bad[i] = b
            try:
                decode(bytes(bad))
            except InvalidMessage:
                pass


def test_bus_drops_and_counts_invalid_messages(swarm_id, caplog):
    """Bytes put straight on a subscribed key (one in-process session) are dropped, counted
    per kind, logged once per kind, and the handler never sees them."""
    got = []
    opts = swarm_bus.SessionOptions(mode="peer", listen=["tcp/127.0.0.1:0"])
    key = swarm_bus.keys.sensors(swarm_id, "r1")
    with swarm_bus.open_session(opts) as session:
        with swarm_bus.Bus(session, swarm_id, "robot/r1") as bus:
            bus.subscribe(key, lambda m, k: got.append(m), expect=Sensors)
            bad = [v[0] for v in BAD.values()] + [_mutated(SENSORS, v=99), encode(SAMPLES[1])]
            with caplog.at_level("WARNING", logger="swarm_bus"):
                for data in bad:
                    session.put(key, data)
                session.put(key, encode(SENSORS, src="world", seq=1))
                wait_until(lambda: got, 5, what="the valid message")
                wait_until(lambda: sum(bus.invalid.values()) == len(bad), 5, what="every invalid message counted")
            assert len(got) == 1 and got[0].robot == "r1"
            from swarm_bus._bus import bounded_kind

            expected = Counter(bounded_kind(kind) for _, kind, _ in BAD.values())  # an invented kind is "other"
            expected.update(["sensors", "command"])  # the wrong version; a command on a sensors key
            assert bus.invalid == expected
            assert bus.stats()["invalid"] == len(bad) and bus.stats()["handler_errors"] == 0
            warnings = [r for r in caplog.records if "dropped" in r.getMessage()]
            assert len(warnings) == len(set(bus.invalid))  # once per kind


def test_bus_counts_handler_errors_without_raising(swarm_id):
    opts = swarm_bus.SessionOptions(mode="peer", listen=["tcp/127.0.0.1:0"])
    key = swarm_bus.keys.command(swarm_id, "r1")
    calls = []

    def broken(m, k):
        calls.append(m)
        raise RuntimeError("boom")

    with swarm_bus.open_session(opts) as session:
        with swarm_bus.Bus(session, swarm_id, "world") as bus, swarm_bus.Bus(session, swarm_id, "robot/r1", listen_impairment_control=False) as sender:
            bus.subscribe(key, broken, expect=Command)
            for i in range(3):
                sender.publish(key, Command(robot="r1", tick=i))
            wait_until(lambda: bus.handler_errors["command"] == 3, 5, what="3 handler errors")
            assert [m.seq for m in calls] == [1, 2, 3] and [m.src for m in calls] == ["robot/r1"] * 3
            assert sender.sent["command"] == 3 and bus.received["command"] == 3


def _floats_of(cls) -> list[str]:
    import msgspec
    return [f.name for f in msgspec.structs.fields(cls) if "float" in repr(f.type) and "list" not in repr(f.type)
            and "dict" not in repr(f.type) and f.name not in ("v", "src", "seq")]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: m.KIND)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_every_float_field_rejects_non_finite(msg, bad):
    names = _floats_of(type(msg))
    for name in names:
        with pytest.raises(InvalidMessage, match=f"field '{name}': .* is not a finite number"):
            decode(_mutated(msg, **{name: bad}))


def test_every_sample_has_a_float_checked_somewhere():
    # guards _floats_of: it must find the float fields it is meant to test
    assert _floats_of(Command) == ["speed", "turn_rate"] and "time" in _floats_of(Sensors)


@pytest.mark.parametrize("value, reason", [
    ({"a": [1.0, {"b": math.inf}]}, "['a']: [1]: ['b']: inf is not finite"),
    ({"a": {1: 2}}, "['a']: map key 1 is not a string"),
    ({"a": b"bytes"}, "['a']: unsupported value of type bytes"),
    ({"a": [[[[[[[[[[1]]]]]]]]]]}, "nested too deep"),
])
def test_free_form_fields_hold_only_plain_data(value, reason):
    event = next(s for s in SAMPLES if isinstance(s, Event))
    with pytest.raises(InvalidMessage) as err:
        decode(_mutated(event, fields=value))
    assert err.value.kind == "event" and reason in err.value.reason


@pytest.mark.parametrize("sample, fields, reason", [
    # the world raised TypeError on a wrong-shaped entry; now the codec refuses it
    (BarrierAck(tick=1), {"applied": ["kill"]}, "field 'applied[0]': expected a table, got str 'kill'"),
    (BarrierAck(tick=1), {"applied": [{"kind": "degrade", "params": {"max_speed": [1]}}]}, "field 'applied[0].params.max_speed': expected a number, got array [1]"),
    (BarrierAck(tick=1), {"applied": [{"kind": "degrade", "params": {"max_speed": 1e300}}]}, "1e+300 is above the maximum 1000000.0 (allowed: 0 to 1e+06)"),
    (WorldControl(op="degrade"), {"params": {"sensing_range": -1}}, "field 'params.sensing_range': -1 is below the minimum 0.0"),
    (WorldControl(op="degrade"), {"params": {"warp": 1}}, "field 'params.warp': unknown key; allowed keys here are: max_speed, max_turn_rate"),
    (ImpairmentControl(op="add"), {"rules": [{"id": "x", "loss": 2}]}, "field 'rules[0].loss': 2 is above the maximum 1"),
    (ImpairmentControl(op="add"), {"rules": [{"id": "x", "teleport": True}]}, "field 'rules[0].teleport': unknown key"),
    (ProcessControl(action="kill", target="world"), {"params": {"restart_after": -1}}, "field 'params.restart_after': -1 is below the minimum 0"),
])
def test_typed_free_form_fields_are_checked_by_the_codec(sample, fields, reason):
    with pytest.raises(InvalidMessage) as err:
        decode(_mutated(sample, **fields))
    assert err.value.kind == sample.KIND and reason in err.value.reason, err.value.reason


def test_typed_free_form_fields_stay_maps():
    ack = decode(encode(BarrierAck(tick=3, applied=[{"kind": "degrade", "target": "r1", "tick": 3,
                                                     "params": {"max_speed": 10}, "wall_time": 1.5}])))
    assert ack.applied == [{"kind": "degrade", "target": "r1", "tick": 3, "params": {"max_speed": 10}, "wall_time": 1.5}]
    imp = decode(encode(ImpairmentControl(op="remove", rules=["fault1", {"id": "fault2"}])))
    assert imp.rules == ["fault1", {"id": "fault2"}]


def test_huge_integer_is_invalid_not_overflow():
    with pytest.raises(InvalidMessage) as err:
        decode(_mutated(SAMPLES[1], tick=2**63))
    assert err.value.kind == "command" and "tick" in str(err.value)
    with pytest.raises(InvalidMessage):
        decode(_mutated(SAMPLES[1], tick=2**64 - 1))  # the largest msgpack int


def test_construction_defaults_and_envelope():
    c = Command(robot="r1", tick=2)
    assert (c.speed, c.turn_rate, c.box_action, c.src, c.seq) == (0.0, 0.0, "none", "", 0)
    assert Command("r1", 2) == c  # positional arguments are the fields, in order
    assert TaskCompletion("push", 1.0, 2.5).finished == 2.5
    a, b = Activity(robot="r1", tick=0, time=0.0), Activity(robot="r1", tick=0, time=0.0)
    a.completed.append(1)
    assert b.completed == []  # mutable defaults are per instance
    c.src, c.seq = "robot/r1", 9  # the bus sets these
    raw = msgpack.unpackb(encode(c))
    assert raw == {"v": swarm_bus.SCHEMA_VERSION, "k": "command", "src": "robot/r1", "seq": 9, "robot": "r1", "tick": 2, "speed": 0.0,
                   "turn_rate": 0.0, "box_action": "none", "activity_seq": 0, "skipped": False}
    raw = msgpack.unpackb(encode(c, src="x", seq=1))
    assert (raw["src"], raw["seq"], c.src, c.seq) == ("x", 1, "robot/r1", 9)  # overrides leave msg alone


def test_to_fields_is_plain_data_without_envelope():
    fields = SAMPLES[0].to_fields()
    assert "src" not in fields and "seq" not in fields and "v" not in fields and "k" not in fields
    assert fields["box"] == {"end": "left", "travelling": False, "pushing": True, "push_completed": False}
    assert SAMPLES[2].to_fields()["completed"] == [{"task": "push", "started": 1.0, "finished": 2.5}]


def test_from_fields_validates_a_field_map():
    assert Fault.from_fields({"kind": "kill", "target": "r1"}, "fault") == Fault(kind="kill", target="r1")
    with pytest.raises(InvalidMessage, match="field 'kind'"):
        Fault.from_fields({"kind": "explode"}, "fault")
    with pytest.raises(InvalidMessage, match="probability"):
        Fault.from_fields(Fault(kind="loss", params={"probability": math.nan}).to_fields(), "fault")


def test_field_introspection_still_works():
    import msgspec
    names = {f.name for f in msgspec.structs.fields(Truth)}
    assert {"tick", "time", "poses", "box"} <= names
    assert "incarnation" in {f.name for f in msgspec.structs.fields(ProcessReport)}


def test_publishers_declared_ahead_send_nothing_and_count_nothing_until_used(swarm_id):
    """Bus.declare_publishers (the world's sensors keys and a robot's own, before the first
    tick): a declared publisher is no kind sent, and the first message on it is seq 1 as
    before, received as usual."""
    opts = swarm_bus.SessionOptions(mode="peer", listen=["tcp/127.0.0.1:0"])
    key, other = swarm_bus.keys.command(swarm_id, "r1"), swarm_bus.keys.activity(swarm_id, "r1")
    got = []
    with swarm_bus.open_session(opts) as session:
        with swarm_bus.Bus(session, swarm_id, "world") as bus, \
                swarm_bus.Bus(session, swarm_id, "robot/r1", listen_impairment_control=False) as sender:
            bus.subscribe(key, lambda m, k: got.append(m), expect=Command)
            sender.declare_publishers([(key, "command"), (other, "activity")])
            sender.declare_publishers([(key, "command")])  # again: the same publisher, not a second
            assert sender.sent == Counter() and not dict(sender.sent)
            sender.publish(key, Command(robot="r1", tick=0))
            wait_until(lambda: got, 5, what="the command")
            assert [m.seq for m in got] == [1] and dict(sender.sent) == {"command": 1}
