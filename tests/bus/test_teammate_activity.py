"""TeammateActivity: the view of a teammate's broadcast a robot decodes. Every field a robot
reads comes out as Activity's decode gives it; robots_present stays raw msgpack (what makes
it cheap) but is still parsed, and present() validates it on demand."""

from __future__ import annotations

import msgspec
import pytest

from swarm_bus import SCHEMA_VERSION, Activity, ClockMessage, InvalidMessage, TaskCompletion, TeammateActivity, decode, encode

FULL = Activity(robot="r1", tick=3, time=0.3, task="observe", behaviour="track", body="cmommt", incarnation=2,
                position=[1.0, 2.0], observed_targets=[[3.0, 4.0]], robots_present=[f"r{i}" for i in range(2, 99)],
                motivation={"track": 0.4}, impatience={"track": 0.1}, acquiescence={"track": 1}, category={"track": 2},
                boredom=0.1, threshold=1.0, completed=[TaskCompletion("push", 1.0, 2.5)], task_times={"r1:push": 1.5},
                heard=[("r2", 3)])


def test_same_fields_as_activity_but_robots_present_raw():
    data = encode(FULL, src="robot/r1", seq=(2 << 32) + 5)
    full, view = decode(data, Activity), decode(data, TeammateActivity)
    assert type(view) is TeammateActivity and isinstance(view, Activity)
    for name in Activity.__struct_fields__:
        if name != "robots_present":
            assert getattr(view, name) == getattr(full, name), name
    assert isinstance(view.robots_present, msgspec.Raw)
    assert view.present() == full.robots_present
    assert encode(view) == data  # carried unchanged: a relay re-publishes the same bytes


def test_a_broadcast_without_robots_present_has_none():
    data = encode(Activity(robot="r1", tick=1, time=0.1), src="robot/r1", seq=1)
    assert decode(data, TeammateActivity).present() == []


def test_bad_ids_are_refused_by_the_full_decode_and_by_present():
    raw = msgspec.msgpack.encode({"v": SCHEMA_VERSION, "k": "activity", "src": "robot/r1", "seq": 1, "robot": "r1", "tick": 1,
                                  "time": 0.1, "robots_present": [1, "x" * 65]})
    with pytest.raises(InvalidMessage, match="robots_present"):
        decode(raw, Activity)
    view = decode(raw, TeammateActivity)  # a robot does not read the ids: not checked on arrival
    with pytest.raises(InvalidMessage, match="robots_present"):
        view.present()


def test_what_a_robot_reads_is_still_validated():
    for bad in ({"position": [float("nan"), 0.0]}, {"tick": -1}, {"task_times": {"r1:push": -2.0}},
                {"observed_targets": [[1.0]]}, {"incarnation": True}):
        fields = {"v": SCHEMA_VERSION, "k": "activity", "src": "robot/r1", "seq": 1, "robot": "r1", "tick": 1, "time": 0.1, **bad}
        with pytest.raises(InvalidMessage):
            decode(msgspec.msgpack.encode(fields), TeammateActivity)
    truncated = encode(FULL, src="robot/r1", seq=1)[:-40]  # cut inside the raw part or after it
    with pytest.raises(InvalidMessage):
        decode(truncated, TeammateActivity)


def test_another_kind_or_version_is_explained_as_by_the_full_decoder():
    with pytest.raises(InvalidMessage, match="expected activity"):
        decode(encode(ClockMessage(tick=1, time=0.1), src="world", seq=1), TeammateActivity)
    wrong_version = msgspec.msgpack.encode({"v": 9, "k": "activity", "robot": "r1", "tick": 1, "time": 0.1})
    with pytest.raises(InvalidMessage, match="version"):
        decode(wrong_version, TeammateActivity)
