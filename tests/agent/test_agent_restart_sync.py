"""Lockstep broadcast sync across a robot restart.

- A restarted robot's bus numbers its messages from incarnation << 32, so teammates'
  highest-seen (Bus.wait_seen) and the world's activity_seqs rise past the old incarnation;
  the impairment draw still hashes the per-incarnation count (as deploy/sim.py does).
- The robot tells the world, in Command.activity_seq, what it broadcast before the command;
  the world lists that, not what happened to arrive (a command can overtake its activity).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import swarm_bus
from swarm_bus import Activity, Bus, Command, ImpairmentEngine, keys
from swarm_bus._messages import decode, encode

WORLD_SCENARIO = Path(__file__).resolve().parent.parent / "world" / "minimal.toml"


@pytest.fixture
def session():
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="peer", listen=["tcp/127.0.0.1:0"])) as s:
        yield s


def test_a_later_incarnation_numbers_above_the_earlier_one(session, swarm_id):
    from tests.helpers import wait_until

    key = keys.activity(swarm_id, "r2")
    with Bus(session, swarm_id, "robot/r1", lockstep=True) as rx:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: None, expect=Activity)
        with Bus(session, swarm_id, "robot/r2", listen_impairment_control=False) as old:
            for t in range(5):
                old.publish(key, Activity(robot="r2", tick=t, time=t * 0.1))
        wait_until(lambda: rx.seen("activity").get("robot/r2") == 5, 5, what="first incarnation")
        with Bus(session, swarm_id, "robot/r2", listen_impairment_control=False, seq_base=1 << 32) as new:
            a = Activity(robot="r2", tick=9, time=0.9, incarnation=1)
            new.publish(key, a)
            assert a.seq == (1 << 32) + 1 and new.sent["activity"] == 1
            # the restarted robot's first broadcast is what a teammate now waits for, and sees
            assert rx.wait_seen("activity", {"robot/r2": a.seq}, 5.0)
            assert rx.seen("activity")["robot/r2"] == a.seq
    assert decode(encode(a)).seq == a.seq  # within the envelope's bound
    with pytest.raises(ValueError, match="seq_base"):
        Bus(session, swarm_id, "robot/r3", seq_base=-1)


def test_the_impairment_draw_hashes_the_seq_within_the_incarnation(session, swarm_id):
    """Same drops for incarnation 1's n-th broadcast as deploy/sim.py (which counts from 1)."""
    rule = {"id": "loss", "loss": 0.5}
    got: list[int] = []
    engine = ImpairmentEngine("robot/r1", seed=5, lockstep=True, rules=[rule])
    key = keys.activity(swarm_id, "r2")
    with Bus(session, swarm_id, "robot/r1", impairment=engine, lockstep=True) as rx:
        rx.subscribe(keys.all_activity(swarm_id), lambda m, k: got.append(m.seq & 0xFFFFFFFF), expect=Activity)
        with Bus(session, swarm_id, "robot/r2", listen_impairment_control=False, seq_base=1 << 32) as tx:
            for t in range(40):
                tx.publish(key, Activity(robot="r2", tick=t, time=t * 0.1, incarnation=1))
        from tests.helpers import wait_until

        wait_until(lambda: rx.received["activity"] == 40, 5, what="all arrived")
    sim = ImpairmentEngine("robot/r1", seed=5, lockstep=True, rules=[rule])
    expected = [n for n in range(1, 41) if sim.decide("robot/r2", key, n, tick=n - 1)]
    assert 5 < len(expected) < 35 and got == expected


class _FakeWorldBus:
    """What WorldService.publish_tick uses of a Bus (pure bookkeeping test)."""

    swarm_id = "tsync"

    def __init__(self, seen: dict[str, int]):
        self._seen = seen
        self.published: list = []
        self.impairment = ImpairmentEngine("world", lockstep=True)

    def seen(self, kind: str) -> dict[str, int]:
        return dict(self._seen) if kind == "activity" else {}

    def publish(self, key, msg) -> None:
        self.published.append(swarm_bus.decode(swarm_bus.encode(msg, src="world", seq=1)))  # what a robot receives


def test_world_lists_what_the_command_says_was_sent_not_what_arrived():
    from world_service import make_world
    from world_service._service import WorldService

    scenario = swarm_bus.load_scenario(WORLD_SCENARIO)
    ids = list(scenario.robot_ids)
    world = make_world(scenario)
    world.reset(scenario.seed)
    # r0's broadcast seq 7 has not arrived yet (only 6 has); r1's command does not say (a
    # driver without the field): what arrived stands; r2 restarted: its new incarnation's seq.
    bus = _FakeWorldBus({f"robot/{ids[0]}": 6, f"robot/{ids[1]}": 4, f"robot/{ids[2]}": 9})
    svc = WorldService(bus, scenario, world)
    svc.note_sent_activity({ids[0]: Command(robot=ids[0], tick=0, activity_seq=7),
                            ids[1]: Command(robot=ids[1], tick=0),
                            ids[2]: Command(robot=ids[2], tick=0, activity_seq=(1 << 32) + 1)})
    svc.publish_tick(1)
    sensors = [m for m in bus.published if isinstance(m, swarm_bus.Sensors)]
    assert sensors and all(s.activity_seqs == {ids[0]: 7, ids[1]: 4, ids[2]: (1 << 32) + 1} for s in sensors)
    # a later command without a broadcast before it (activity_seq 0) keeps the last one listed
    svc.note_sent_activity({ids[0]: Command(robot=ids[0], tick=1)})
    assert svc.current_activity_seqs()[ids[0]] == 7



def test_a_realtime_world_sends_no_activity_seqs():
    """Only a lockstep robot waits for the broadcasts Sensors.activity_seqs lists; the realtime
    world leaves the map out (N entries in each of N messages a tick). The same bookkeeping as
    above, in realtime."""
    from world_service import make_world
    from world_service._service import WorldService

    scenario = swarm_bus.load_scenario(WORLD_SCENARIO)
    ids = list(scenario.robot_ids)
    for mode in ("lockstep", "realtime"):
        sc = swarm_bus.parse_scenario({**scenario.raw, "mode": mode})
        world = make_world(sc)
        world.reset(sc.seed)
        bus = _FakeWorldBus({f"robot/{ids[0]}": 6})
        svc = WorldService(bus, sc, world)
        svc.publish_tick(1)
        sensors = [m for m in bus.published if isinstance(m, swarm_bus.Sensors)]
        assert len(sensors) == len(ids)
        assert all(s.activity_seqs == ({ids[0]: 6} if mode == "lockstep" else {}) for s in sensors), mode

class _FakeRobotBus:
    def __init__(self):
        self.out: list = []
        self.seq = 1 << 32

    def publish(self, key, msg) -> None:
        self.seq += 1
        msg.seq = self.seq
        self.out.append(msg)


def test_the_robot_says_in_each_command_which_broadcast_preceded_it():
    from robot_agent._shell import Shell

    shell = Shell.__new__(Shell)  # only publish() is under test: no brain, no session
    shell.bus = _FakeRobotBus()
    shell.key_activity, shell.key_command, shell.last_activity_seq, shell.checks = "a", "c", 0, None
    first = Command(robot="r1", tick=0)
    shell.publish(first, [])
    assert first.activity_seq == 0  # nothing broadcast yet in this incarnation
    cmd = Command(robot="r1", tick=1)
    shell.publish(cmd, [Activity(robot="r1", tick=1, time=0.1), Activity(robot="r1", tick=1, time=0.1)])
    acts = [m for m in shell.bus.out if isinstance(m, Activity)]
    assert cmd.activity_seq == acts[-1].seq == (1 << 32) + 3
    later = Command(robot="r1", tick=2)
    shell.publish(later, [])
    assert later.activity_seq == acts[-1].seq
