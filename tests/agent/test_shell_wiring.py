"""The robot Shell is built whole: what main() subscribed (robot_agent._process.subscribe) comes
in through its constructor's ShellWiring, and the loop uses it with nothing patched on after."""

import queue
import threading
import time
import types

import swarm_bus
from robot_agent._brain import RobotBrain
from robot_agent._process import WorldWatch
from robot_agent._shell import Shell, ShellWiring
from tests.chaos.fuzz_tools import SID, InertSession, scenario


def shell_with(tmp_path, wiring):
    sc = scenario(tmp_path)
    clock = swarm_bus.SimClock(sc.tick_seconds)
    brain = RobotBrain(sc.robot("r0"), sc, clock, sc.seed)
    bus = swarm_bus.Bus(InertSession(), SID, "robot/r0", lockstep=True)
    args = types.SimpleNamespace(swarm_id=SID, id="r0")
    return Shell(bus, brain, clock, args, sc, queue.SimpleQueue(), threading.Event(), True, wiring)


def test_the_world_watch_given_at_construction_ends_the_loop(tmp_path):
    now = [0.0]
    watch = WorldWatch(5.0, now=lambda: now[0])
    now[0] = 6.0  # never seen, silent for more than its timeout
    shell = shell_with(tmp_path, ShellWiring(world=watch))
    assert shell.world is watch
    assert shell.run() == "world gone"


def test_the_receiver_checks_given_at_construction_are_forgotten_after_a_stop(tmp_path):
    forgotten = []
    checks = types.SimpleNamespace(forget=lambda: forgotten.append(True))
    shell = shell_with(tmp_path, ShellWiring(checks=checks))
    shell.last_sensors = time.monotonic()
    shell.last_awake = time.monotonic() - 10.0  # an idle wait that overran FROZEN_GAP: a SIGSTOP
    shell.note_frozen()
    assert forgotten == [True]


def test_a_shell_without_wiring_wires_nothing(tmp_path):
    shell = shell_with(tmp_path, None)
    assert shell.checks is None and shell.world is None and shell.poll_clock is None
    assert shell.world_heard == [None] and not shell.arrived and shell.decoded == []
