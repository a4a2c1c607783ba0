"""The robot shell's lockstep tick with a raw sensors sample already waiting in its inbox (Zenoh's
thread hands samples over raw while the main thread waits for teammates' broadcasts). The
security tests' far-future sensors did this to robot r2, which crashed with a TypeError on
the sample and left the run (CI, clean clone)."""

from swarm_bus import Sensors
from tests.chaos.fuzz_tools import Receivers


class RawSample:  # what subscribe_handoff puts in the inbox: a zenoh Sample, not a tuple
    pass


def test_a_raw_sample_waiting_in_the_inbox_is_left_for_the_next_pass(tmp_path):
    r = Receivers(tmp_path)
    try:
        sample = RawSample()
        r.shell.inbox.put(sample)
        r.shell.on_sensors(Sensors(robot="r0", tick=0, time=0.0, pose=[0.0, 0.0, 0.0], sensing_range=1000.0))
        assert r.shell.last_command is not None and r.shell.last_command.tick == 0
        assert r.shell.inbox.get_nowait() is sample
    finally:
        r.close()


def test_a_teammate_seq_seen_once_is_not_waited_for_at_every_later_tick(tmp_path):
    """The world lists every teammate's latest broadcast seq at every tick, and a teammate
    broadcasts every 1/rho (every 10th tick): a seq the robot has seen is not waited for (nor
    listed to wait_seen) again, since seen seqs only rise."""
    r = Receivers(tmp_path)
    try:
        calls = []
        r.shell.bus.wait_seen = lambda kind, want, timeout, poll=None: calls.append(dict(want)) or True
        for tick in range(4):
            seqs = {"r1": 5} if tick < 3 else {"r1": 6}
            r.shell.on_sensors(Sensors(robot="r0", tick=tick, time=0.1 * tick, pose=[0.0, 0.0, 0.0],
                                       sensing_range=1000.0, activity_seqs=seqs if tick else {}))
        assert r.shell.last_command.tick == 3
        assert calls == [{"robot/r1": 5}, {"robot/r1": 6}]
    finally:
        r.close()


class _CountedSeqs(dict):
    """activity_seqs that count how often the robot reads them through."""

    reads = 0

    def items(self):
        type(self).reads += 1
        return super().items()


def test_the_same_listed_seqs_as_the_previous_tick_are_not_read_through_again(tmp_path):
    """At 10 robots the world's list changes every 10th tick (every teammate broadcasts on
    the same one); a list equal to one already settled needs no look at each teammate."""
    r = Receivers(tmp_path)
    try:
        r.shell.bus.wait_seen = lambda kind, want, timeout, poll=None: True
        r.shell.on_sensors(Sensors(robot="r0", tick=0, time=0.0, pose=[0.0, 0.0, 0.0], sensing_range=1000.0))
        _CountedSeqs.reads = 0
        for tick in range(1, 5):
            seqs = _CountedSeqs({"r1": 5} if tick < 4 else {"r1": 6})
            r.shell.on_sensors(Sensors(robot="r0", tick=tick, time=0.1 * tick, pose=[0.0, 0.0, 0.0],
                                       sensing_range=1000.0, activity_seqs=seqs))
        assert r.shell.last_command.tick == 4
        assert _CountedSeqs.reads == 2  # ticks 1 and 4: the list changed
    finally:
        r.close()


def test_a_tick_with_nothing_to_wait_for_polls_the_broadcasts_once(tmp_path):
    """Every broadcast the world lists was polled before the wait found none missing; a second
    poll after a wait that did not happen only adds a call to Zenoh per tick."""
    r = Receivers(tmp_path)
    try:
        polls = []
        r.shell.poll_activity = lambda: polls.append(1) or 0
        r.shell.bus.wait_seen = lambda kind, want, timeout, poll=None: True
        r.shell.on_sensors(Sensors(robot="r0", tick=0, time=0.0, pose=[0.0, 0.0, 0.0], sensing_range=1000.0))
        r.shell.on_sensors(Sensors(robot="r0", tick=1, time=0.1, pose=[0.0, 0.0, 0.0], sensing_range=1000.0,
                                   activity_seqs={"r1": 5}))  # waited for: polled again after
        polls.clear()
        for tick in range(2, 5):
            r.shell.on_sensors(Sensors(robot="r0", tick=tick, time=0.1 * tick, pose=[0.0, 0.0, 0.0],
                                       sensing_range=1000.0, activity_seqs={"r1": 5}))
        assert r.shell.last_command.tick == 4
        assert len(polls) == 3
    finally:
        r.close()
