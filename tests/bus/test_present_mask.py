"""robots_present on the wire as a bitmap over the scenario's robot list (protocol version 2):
the receiver's ActivityGuard gives the message its list back, exactly as sent; a mask beyond
the scenario, or a list and a mask at once, is refused and counted; the mask is bounded."""

from __future__ import annotations

import pytest

import swarm_bus
from swarm_bus import Activity, ActivityGuard, Bus, InvalidMessage, TeammateActivity, decode, encode, keys

from tests.chaos.fuzz_tools import InertSession

ROBOTS = [f"r{i}" for i in range(100)]
INDEX = {rid: i for i, rid in enumerate(ROBOTS)}
SID = "mask"


def _activity(present, **kw) -> Activity:
    return Activity(robot="r1", tick=3, time=0.3, robots_present=list(present), **kw)


def _wire(msg: Activity) -> bytes:
    return encode(swarm_bus.wire_activity(msg, INDEX), src="robot/r1", seq=7)


def test_a_sorted_list_of_scenario_robots_goes_as_its_mask_and_comes_back_as_sent():
    present = sorted(r for r in ROBOTS if r != "r1")  # string order, as the ALLIANCE core keeps it
    msg = _activity(present)
    wire = swarm_bus.wire_activity(msg, INDEX)
    assert wire.robots_present == [] and len(wire.present_mask) == 25
    assert msg.robots_present == present and msg.present_mask == ""  # the robot's own copy untouched
    got = decode(_wire(msg), Activity)
    assert ActivityGuard(ROBOTS)(got, keys.activity(SID, "r1")) is None
    assert got.robots_present == present and got.present_mask == ""
    assert got == decode(encode(msg, src="robot/r1", seq=7), Activity)  # what the list form gives


@pytest.mark.parametrize("present", [["r2", "r10"], ["r3", "r3"], ["r0", "outsider"]])
def test_a_list_the_mask_cannot_say_goes_as_the_list(present):
    msg = _activity(present)
    assert swarm_bus.present_mask(present, INDEX) is None
    assert swarm_bus.wire_activity(msg, INDEX) is msg


def test_at_100_robots_a_broadcast_is_smaller_by_the_ids():
    msg = _activity(sorted(r for r in ROBOTS if r != "r1"))
    full = len(encode(msg, src="robot/r1", seq=7))
    assert full - len(_wire(msg)) > 350, (full, len(_wire(msg)))


def _receive(payload: bytes, expect=Activity, robots=ROBOTS):
    bus = Bus(InertSession(), SID, "monitor", listen_impairment_control=False)
    got = []
    bus._receive(payload, keys.activity(SID, "r1"), lambda m, k: got.append(m), expect, ActivityGuard(robots))
    return bus, got


@pytest.mark.parametrize("expect", [Activity, TeammateActivity])
def test_a_mask_beyond_the_scenario_or_beside_a_list_is_refused_and_counted(expect):
    beyond = encode(_activity([], present_mask="400"), src="robot/r1", seq=7)  # bit 10: robot 10 of 10
    bus, got = _receive(beyond, expect, ROBOTS[:10])
    assert got == [] and bus.refused["activity:present_mask beyond the scenario's robots"] == 1
    both = encode(_activity(["r0"], present_mask="1"), src="robot/r1", seq=7)
    bus, got = _receive(both, expect)
    assert got == [] and bus.refused["activity:robots_present and present_mask both given"] == 1
    assert bus.seen("activity") == {}  # refused before anything took note of it


@pytest.mark.parametrize("mask", ["0x1", "FF", " 1", "1_0", "f" * (swarm_bus.MAX_MASK_CHARS + 1)])
def test_a_mask_that_is_not_lowercase_hex_within_its_bound_is_invalid(mask):
    data = encode(_activity([], present_mask=mask), src="robot/r1", seq=7)
    with pytest.raises(InvalidMessage, match="present_mask"):
        decode(data, Activity)
    bus, got = _receive(data)
    assert got == [] and bus.invalid["activity"] == 1


def test_a_teammate_decode_keeps_the_mask_and_present_decodes_it():
    present = ["r0", "r10", "r2"]
    got = decode(_wire(_activity(present)), TeammateActivity)
    assert ActivityGuard(ROBOTS)(got, keys.activity(SID, "r1")) is None
    assert got.present_mask and got.present(ROBOTS) == present


def test_the_robot_shell_publishes_its_broadcast_with_the_mask_and_keeps_its_own_list(tmp_path):
    from robot_agent._process import ReceiverChecks
    from swarm_bus import Command
    from tests.chaos.fuzz_tools import Receivers

    r = Receivers(tmp_path)
    try:
        shell = r.shell
        shell.checks = ReceiverChecks("r0", r.scenario.robot_ids, 5)  # as main() sets it
        sent = []
        shell.bus.publish = lambda key, msg: (sent.append(msg), setattr(msg, "seq", len(sent)))
        mine = Activity(robot="r0", tick=1, time=0.1, robots_present=["r1", "r2"])
        shell.publish(Command(robot="r0", tick=1), [mine])
        order = list(r.scenario.robot_ids)
        wire = sent[0]
        assert wire.robots_present == [] and wire.present_mask == format((1 << order.index("r1")) | (1 << order.index("r2")), "x")
        assert mine.robots_present == ["r1", "r2"] and mine.present_mask == ""
        assert sent[1].activity_seq == wire.seq == 1
    finally:
        r.close()
