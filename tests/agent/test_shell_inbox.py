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
