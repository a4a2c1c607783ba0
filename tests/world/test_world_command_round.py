"""world_service._collect.CommandRound, the per-tick command round, without Zenoh: an Inbox fed
by hand, a wall clock that moves a step each time it is read, and callables for the bus."""

import threading

import swarm_bus
from swarm_bus import Command
from world_service._collect import SENSORS_RESEND, CommandRound
from world_service._events import MissReporter
from world_service._inbox import Inbox
from world_service._resume import ServiceState
from world_service._service import WorldService


class SteppingWall:
    """Wall seconds that advance `step` at every read: the round's loop runs on it, not on the machine's time."""

    def __init__(self, step: float):
        self.now, self.step = 0.0, step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def command_round(robots=("r0", "r1"), deadline=1.0):
    wall = SteppingWall(0.25)
    inbox = Inbox(robots, wall)
    sent: list = []
    rnd = CommandRound(inbox, wall, threading.Event(), MissReporter(), {"lockstep_deadline": deadline},
                       send_sensors=lambda rid, s: sent.append((rid, s)),
                       new_link=lambda rid: swarm_bus.TickLink(swarm_bus.ImpairmentEngine("world"), f"robot/{rid}",
                                                               f"cmd/{rid}"))
    return rnd, inbox, sent


def test_a_robot_that_does_not_answer_is_sent_its_sensors_again_and_missed_at_the_deadline():
    rnd, inbox, sent = command_round()
    assert SENSORS_RESEND < 1.0  # the deadline leaves room for one resend
    inbox.on_command(Command(robot="r0", tick=3), "")
    rnd.tick_sensors = {"r0": "sensors of r0", "r1": "sensors of r1"}
    got = rnd.collect_lockstep(3, lambda: {"r0", "r1"})
    assert set(got) == {"r0"}
    assert sent == [("r1", "sensors of r1")] and rnd.sensors_resent == 1  # never to r0, which answered
    assert dict(rnd.deadline_misses) == {"r1": 1} and rnd.miss_ticks == [3] and rnd.robot_ticks == 2


def test_a_skipped_answer_is_no_command_and_an_answer_goes_through_its_link():
    rnd, _, _ = command_round()
    out = rnd.deliver(4, {"r0": Command(robot="r0", tick=4, speed=1.0), "r1": Command(robot="r1", tick=4, skipped=True)})
    assert list(out) == ["r0"] and out["r0"].speed == 1.0
    assert dict(rnd.ticks_without_sensors) == {"r1": 1} and list(rnd.command_links) == ["r0"]


def test_realtime_counts_a_late_answer_as_a_miss_and_late():
    rnd, inbox, _ = command_round()
    inbox.on_command(Command(robot="r0", tick=6), "")
    inbox.on_command(Command(robot="r1", tick=7), "")
    got = rnd.collect_realtime(7, due=0.0, expected=lambda: {"r0", "r1"})
    assert set(got) == {"r0", "r1"}  # r0's answer to tick 6 is applied now, one tick late
    assert dict(rnd.deadline_misses) == {"r0": 1} and dict(rnd.late_commands) == {"r0": 1}


def test_realtime_reads_the_commands_queued_in_zenoh_until_its_deadline():
    """In realtime the commands wait in Zenoh's queue (no callback takes the GIL from the main
    thread): the round reads them at each poll until `due`, the last read after the deadline
    has come, so an answer queued just before it counts."""
    rnd, inbox, _ = command_round()
    queued = [Command(robot="r0", tick=7), Command(robot="r1", tick=7)]
    reads = []

    def poll() -> int:  # the wall moves 0.25 s at each read: r0 comes at the first poll, r1 at the last
        reads.append(inbox.wall.now)
        n = 0
        if queued and (len(reads) == 1 or inbox.wall.now >= 0.75):
            inbox.on_command(queued.pop(0), "")
            n = 1
        return n

    inbox.wall = rnd.wall
    rnd.poll = poll
    got = rnd.collect_realtime(7, due=1.0, expected=lambda: {"r0", "r1"})
    assert set(got) == {"r0", "r1"} and not rnd.deadline_misses
    assert len(reads) >= 2  # read again before the deadline's take, not only once


def test_every_account_of_the_service_state_goes_into_the_checkpoint_and_back(tmp_path):
    """Each ServiceState field, set to a value other than its default, comes back out of a
    service that loaded it: a count kept outside the checkpoint would start again after a
    resume (as sensors_resent once did)."""
    from tests.chaos.fuzz_tools import SID, InertSession, scenario
    from world_service import make_world

    sc = scenario(tmp_path)
    robot = sc.robot_ids[0]
    full = ServiceState(
        deadline_misses={robot: 2}, late_commands={robot: 1}, robot_ticks=40, miss_totals={robot: 2},
        foreign_commands=3, barrier_timeouts=4, faults_applied=5, control_errors=6, paused_robots=[robot],
        run_paused=True, activity_seqs={robot: 9}, resumed_from=[10], sensors_resent=7, miss_ticks=[11, 12],
        ticks_without_sensors={robot: 8})
    assert all(getattr(full, f) != getattr(ServiceState(), f) for f in ServiceState.__struct_fields__)
    svc = WorldService(swarm_bus.Bus(InertSession(), SID, "world", lockstep=True), sc, make_world(sc))
    svc.load_service_state(full)
    assert svc.service_state() == full


def test_the_start_wait_reads_the_zenoh_queues_while_it_waits():
    """Before tick 0 the world may wait a minute for robots and monitor; the queues it polls
    (broadcasts, realtime commands) must be read meanwhile, or a full one stalls the session's
    receive path, the liveliness tokens awaited included."""
    wall = SteppingWall(0.25)
    inbox = Inbox(("r0",), wall)
    reads = []
    missing, monitor = inbox.wait_for_start({"r0"}, timeout=0.75, monitor_timeout=0.0, stop=threading.Event(),
                                            note=lambda what, s: None, every=5.0, poll=lambda: reads.append(1) or 0)
    assert missing == ["r0"] and not monitor
    assert len(reads) >= 2  # read at every wake until the timeout, not once
