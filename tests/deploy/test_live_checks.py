"""`swarm live` shows under a process's name only what that process's own key carried."""

from deploy._live import activity_check, event_check, truth_check
from swarm_bus import Activity, Event, Truth, keys

SID = "s1"


def test_the_live_view_refuses_a_payload_that_names_another_process_than_its_key():
    on_r0 = keys.event(SID, "robot", "r0")
    assert event_check(Event(source="robot/r0", name="x", src="robot/r0"), on_r0) is None
    assert event_check(Event(source="robot/r1", name="x", src="robot/r0"), on_r0) is not None
    assert event_check(Event(source="world", name="x", src="world"), on_r0) is not None
    assert event_check(Event(source="world", name="x", src="world"), keys.event(SID, "world")) is None
    act = keys.activity(SID, "r0")
    assert activity_check(Activity(robot="r0", tick=0, time=0.0, src="robot/r0"), act) is None
    assert activity_check(Activity(robot="r1", tick=0, time=0.0, src="robot/r1"), act) is not None
    assert truth_check(Truth(tick=0, time=0.0, src="robot/r0"), keys.truth(SID)) is not None
    assert truth_check(Truth(tick=0, time=0.0, src="world"), keys.truth(SID)) is None
