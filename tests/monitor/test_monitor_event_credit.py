"""An event counts for the process its key names, never for the one its payload names; and a
process's refusal counts only grow, so no event (an empty one least of all) erases them."""

from monitor._replay import credit_event
from monitor.report import RunObserver, with_verdict
from swarm_bus import Event, keys, parse_scenario

SID = "s1"


def observer() -> RunObserver:
    return RunObserver(parse_scenario({"name": "t", "robots": [{"name": "r", "count": 3}]}))


def ev(key_owner: str, source: str, name: str, fields: dict, src: str | None = None) -> tuple[Event, str]:
    role, _, ident = key_owner.partition("/")
    return Event(source=source, name=name, fields=fields, src=src or source), keys.event(SID, role, ident or None)


def test_events_naming_another_process_are_charged_to_the_keys_owner():
    obs = observer()
    for msg, key in (ev("world", "world", "messages_refused", {"refused": {"command:x": 3}}),
                     ev("robot/r1", "robot/r1", "messages_refused", {"forged": {"command": 2}}),
                     ev("robot/r0", "robot/r1", "messages_refused", {}, src="robot/r0"),
                     ev("robot/r0", "world", "messages_refused", {}, src="world"),
                     ev("robot/r0", "monitor", "fault_failed", {"fault": {"kind": "kill", "target": "r1"}}, src="robot/r0"),
                     ev("robot/r0", "robot/r0", "bus_stats", {"sent": 1}, src="monitor")):
        credit_event(obs, msg, key)
    rep = with_verdict(obs.report(extra={"end_tick": 0, "ticks_planned": 0}))
    assert rep["refusals"]["world"] == {"refused": {"command:x": 3}, "forged": {}}
    assert rep["refusals"]["robot/r1"] == {"refused": {}, "forged": {"command": 2}}
    assert rep["refusals"]["robot/r0"]["sent_as_others"] == {"event:robot/r1": 1, "event:world": 1, "event:monitor": 2}
    assert rep["faults_failed"] == [] and "robot/r0" not in obs.process_stats
    codes = [p["code"] for p in rep["problems"]]
    assert "sent_as_others" in codes and "fault_failed" not in codes
    assert "robot/r0 put 4 message(s)" in next(p["message"] for p in rep["problems"] if p["code"] == "sent_as_others")


def test_a_later_or_empty_report_never_lowers_a_count():
    obs = observer()
    for fields in ({"refused": {"activity:a": 4}, "forged": {"activity": 1}}, {}, {"refused": {"activity:a": 2}},
                   {"refused": {"activity:b": 1}}):
        credit_event(obs, *ev("world", "world", "messages_refused", fields)[:1], keys.event(SID, "world"))
    credit_event(obs, Event(source="world", name="run_ended", fields={"refused": {}, "forged": {}}, src="world"),
                 keys.event(SID, "world"))
    assert obs.report()["refusals"]["world"] == {"refused": {"activity:a": 4, "activity:b": 1}, "forged": {"activity": 1}}


def test_the_monitors_own_records_have_no_key_and_a_key_that_is_no_event_key_is_nobodys():
    obs = observer()
    credit_event(obs, Event(source="monitor", name="messages_refused", fields={"refused": {"x:y": 1}}, src="monitor"), "")
    credit_event(obs, Event(source="world", name="messages_refused", fields={"refused": {"x:y": 1}}, src="world"),
                 f"swarm/{SID}/robot/r0/activity")
    assert obs.report()["refusals"] == {"monitor": {"refused": {"x:y": 1}, "forged": {}}}
    assert keys.event_process(keys.event(SID, "node", "lab-a")) == "node/lab-a"
    assert keys.event_process("swarm/s1/event/robot/r*") is None and keys.event_process("swarm/s1/event") is None
