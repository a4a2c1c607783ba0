"""Realtime receivers judge a teammate's broadcast ticks by that teammate's own stream
(swarm_bus.ActivityGuard(per_source=True)): a robot's realtime tick is its own driver's
counter, so robots that boot apart differ by any number of ticks."""

from swarm_bus import ActivityGuard, Activity
from swarm_bus._guards import TICK_AHEAD

KEY = "swarm/s/robot/{}/activity"


def broadcast(rid: str, tick: int, incarnation: int = 0, n: int = 1) -> tuple[Activity, str]:
    a = Activity(robot=rid, tick=tick, time=0.0, incarnation=incarnation)
    a.src, a.seq = f"robot/{rid}", (incarnation << 32) + n
    return a, KEY.format(rid)


def test_a_teammate_that_booted_far_apart_is_heard_by_its_own_stream():
    own_tick = 5  # the receiver booted later: its driver's counter is far behind r1's
    guard = ActivityGuard(["r0", "r1"], lambda: own_tick, ahead=20, per_source=True)
    assert [guard(*broadcast("r1", 100_000 + 10 * k, n=k + 1)) for k in range(5)] == [None] * 5
    # ablation: judged against the receiver's own tick (lockstep's rule), every one is refused
    lockstep_rule = ActivityGuard(["r0", "r1"], lambda: own_tick, ahead=20)
    assert {lockstep_rule(*broadcast("r1", 100_000 + 10 * k, n=k + 1)) for k in range(5)} == {TICK_AHEAD}


def test_a_one_off_far_future_tick_in_a_stream_is_refused_until_the_stream_continues_it():
    guard = ActivityGuard(["r0", "r1"], lambda: 0, ahead=20, per_source=True)
    assert guard(*broadcast("r1", 300, n=1)) is None
    assert guard(*broadcast("r1", 10**15, n=2)) == TICK_AHEAD  # a glitch (or a forgery under r1's name)
    assert guard(*broadcast("r1", 310, n=3)) is None  # the stream goes on where it was
    assert guard(*broadcast("r1", 10**15, n=4)) == TICK_AHEAD  # not confirmed by the stream: still refused
    # a real jump (r1 was cut off for minutes) is refused once and believed when it continues
    assert guard(*broadcast("r1", 5_000, n=5)) == TICK_AHEAD
    assert guard(*broadcast("r1", 5_010, n=6)) is None


def test_a_reboot_starts_a_stream_of_its_own():
    guard = ActivityGuard(["r0", "r1"], lambda: 0, ahead=20, per_source=True)
    assert guard(*broadcast("r1", 90_000, n=1)) is None
    # incarnation 1: its driver counts from 0 again, then on; nothing of the old stream holds it
    assert [guard(*broadcast("r1", t, incarnation=1, n=k + 1)) for k, t in enumerate((0, 10, 20))] == [None] * 3
    assert guard(*broadcast("r1", 10**12, incarnation=1, n=9)) == TICK_AHEAD


def test_a_jump_of_the_whole_run_costs_no_refusal():
    """After a realtime router outage every stream jumps together: the receiver's own tick moved
    there (confirmed by its clock), so a teammate's broadcast there is no jump of that stream alone."""
    own = [100]
    guard = ActivityGuard(["r0", "r1"], lambda: own[0], ahead=20, per_source=True)
    assert guard(*broadcast("r1", 100, n=1)) is None
    own[0] = 400  # the outage: the receiver's clock is confirmed at 400
    assert guard(*broadcast("r1", 401, n=2)) is None and guard(*broadcast("r1", 411, n=3)) is None
    # a far-future tick beyond both the stream's window and the receiver's is still refused
    assert guard(*broadcast("r1", 10**9, n=4)) == TICK_AHEAD
