"""The robot loop's idle wait: no idle wake between realtime sensors, 50 ms in lockstep."""

from robot_agent._shell import IDLE_WAIT, idle_wait


def test_realtime_waits_longer_than_a_tick():
    assert idle_wait("realtime", 10.0) == 0.15
    assert idle_wait("realtime", 100.0) == IDLE_WAIT  # never below the lockstep wait
    assert idle_wait("realtime", 0.0) == IDLE_WAIT


def test_lockstep_keeps_the_short_wait():
    assert idle_wait("lockstep", 10.0) == IDLE_WAIT == 0.05
