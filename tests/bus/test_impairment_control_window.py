"""Which ImpairmentControls a lockstep process takes, and when. Only the monitor's; one behind
its tick is applied (late: it holds from its own tick on); one ahead of the window is held
until the process's tick reference reaches it, and refused if it is still ahead once the
process has handled CONTROL_HOLD_TICKS more ticks. A process back from a pause gets its backlog with the world's
clocks and the monitor's controls in either order (make chaos's failing schedule)."""

from swarm_bus import Bus, ImpairmentControl
from swarm_bus._bus import CONTROL_HOLD_TICKS, HELD_CONTROLS


def make_bus(ref):
    bus = Bus(None, "x", "robot/r1", lockstep=True, listen_impairment_control=False)
    bus.tick_reference = lambda: ref[0]
    return bus


def control(tick: int, rule: str, src: str = "monitor") -> ImpairmentControl:
    msg = ImpairmentControl(op="add", rules=[{"id": rule, "loss": 1.0}], tick=tick)
    msg.src = src
    return msg


def ids(bus) -> list[str]:
    return [r["id"] for r in bus.impairment.rules]


def test_a_late_control_is_applied():
    bus = make_bus([94])
    bus._on_impairment_control(control(50, "late"), "k")
    assert ids(bus) == ["late"] and not bus.refused


def test_one_ahead_is_held_until_the_tick_reaches_it():
    ref = [20]
    bus = make_bus(ref)
    bus._on_impairment_control(control(50, "a"), "k")
    bus._on_impairment_control(control(60, "b"), "k")
    assert ids(bus) == [] and not bus.refused
    ref[0] = 47  # the backlog's clocks catch up: 50 is within the window, 60 not yet
    bus.set_tick(47)
    assert ids(bus) == ["a"]
    ref[0] = 58
    bus.set_tick(58)
    assert ids(bus) == ["a", "b"] and not bus.refused


def test_one_still_ahead_after_the_process_handled_more_ticks_is_refused():
    ref = [20]
    bus = make_bus(ref)
    bus.set_tick(20)
    bus._on_impairment_control(control(10_000, "far"), "k")
    for t in range(21, 21 + CONTROL_HOLD_TICKS + 1):  # the check runs before each tick is taken
        ref[0] = t
        bus.set_tick(t)
    assert not bus.refused  # handled 10 more ticks: not yet
    bus.set_tick(ref[0] + 1)
    assert ids(bus) == [] and bus.refused["impairment:tick outside the window"] == 1
    assert bus._held_controls == []


def test_what_is_held_is_bounded():
    bus = make_bus([0])
    for i in range(HELD_CONTROLS + 3):
        bus._on_impairment_control(control(1000 + i, f"r{i}"), "k")
    assert len(bus._held_controls) == HELD_CONTROLS and bus.refused["impairment:tick outside the window"] == 3


def test_only_the_monitor_and_no_window_without_a_reference():
    bus = make_bus([None])
    assert bus._check_impairment_control(control(5, "x", src="cli"), "k") == "not from the monitor"
    assert bus._check_impairment_control(control(5, "x"), "k") is None
    bus._on_impairment_control(control(10_000, "any"), "k")
    assert ids(bus) == ["any"]
