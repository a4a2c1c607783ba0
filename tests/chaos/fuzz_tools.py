"""Generated and mutated wire messages, and the real handlers they go through.

``payloads(kind)`` draws msgpack bytes meant to be a message of `kind`: a field map built
from scratch with values of every type, a valid message with fields replaced, deleted or
added, or the bytes of a valid message flipped, cut or spliced. ``Receivers`` holds the
real services of a run (the world service, the monitor, a robot's shell and brain, the
supervisor, the launcher's state) on Buses over an inert session: every payload enters
through ``Bus._receive`` (decode, validate, count, deliver: the path a Zenoh sample takes),
and what a handler only queues is then handled as its main loop would.
"""

from __future__ import annotations

import math
from pathlib import Path

import msgpack
from hypothesis import strategies as st

import swarm_bus
from swarm_bus import (
    Activity, BarrierAck, ClockMessage, Command, Event, Fault, ImpairmentControl, InvalidMessage, MonitorStatus,
    ProcessControl, ProcessReport, Sensors, Truth, WorldControl, decode, encode, keys,
)

SID = "fuzz"
ROBOTS = ["r0", "r1", "r2"]


def valid_messages() -> dict[str, object]:
    """One valid message per kind: the starting point of the mutations."""
    ring = [1000.0] * 16
    return {
        "sensors": Sensors(robot="r0", tick=3, time=0.3, pose=[1.0, 2.0, 0.5], sensing_range=1000.0,
                           targets=[[10.0, 5.0]], robots=[[30.0, 1.0]], target_ring=ring, robot_ring=ring,
                           activity_seqs={"r1": 2}),
        "command": Command(robot="r0", tick=3, speed=10.0, turn_rate=0.1, activity_seq=1),
        "activity": Activity(robot="r1", tick=3, time=0.3, task="observe", behaviour="observe", body="cmommt",
                             position=[1.0, 2.0], observed_targets=[[3.0, 4.0]], robots_present=["r0", "r2"],
                             motivation={"observe": 0.5}, heard=[["r0", 2]]),
        "truth": Truth(tick=3, time=0.3, robot_ids=list(ROBOTS), poses=[[0.0, 0.0, 0.0]] * 3, alive=[True] * 3,
                       targets=[[1.0, 1.0]], observing=[[0], [], []]),
        "clock": ClockMessage(tick=3, time=0.3, phase="tick", ticks_total=100),
        "fault": Fault(kind="kill", target="r1", at=5.0),
        "barrier_ack": BarrierAck(tick=3, applied=[{"kind": "kill", "target": "r1", "tick": 3}]),
        "process_control": ProcessControl(action="kill", target="robot/r1", request=7),
        "process_report": ProcessReport(target="robot/r1", event="done", request=7, pid=1, incarnation=0),
        "impairment": ImpairmentControl(op="add", rules=[{"id": "x", "src": "*", "dst": "*", "loss": 0.5}], tick=3),
        "world_control": WorldControl(op="degrade", robot="r1", params={"max_speed": 5.0}, tick=3),
        "monitor_status": MonitorStatus(tick=3, observed_fraction=0.5, robots_alive=3, text="x"),
        "event": Event(source="world", name="robot_left", text="r1 left", tick=3, fields={"robot": "r1"}),
    }


KINDS = sorted(valid_messages())

_leaf = st.one_of(
    st.none(), st.booleans(), st.integers(-2**64, 2**64), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.0, -0.0, 1e7, 1e7 + 1]),
    st.text(max_size=80), st.sampled_from(["", "r0", "r1", "robot/r1", "world", "monitor", "*", "x" * 300]),
    st.binary(max_size=40),
)
junk = st.recursive(_leaf, lambda inner: st.one_of(st.lists(inner, max_size=6),
                                                   st.dictionaries(st.one_of(st.text(max_size=10), st.integers()), inner, max_size=6)),
                    max_leaves=8)


def _fields(msg) -> dict:
    m = msg.to_fields()
    m.update(v=swarm_bus.SCHEMA_VERSION, k=msg.KIND, src="robot/r1", seq=5)
    return m


def _pack(obj) -> bytes:
    try:
        return msgpack.packb(obj, use_bin_type=True)
    except (TypeError, ValueError, OverflowError):
        return b"\xc1"  # never used by msgpack: a payload no decoder accepts


@st.composite
def payloads(draw, kind: str) -> bytes:
    base = _fields(valid_messages()[kind])
    how = draw(st.sampled_from(["scratch", "replace", "delete", "add", "bytes", "envelope", "valid-ish"]))
    if how == "scratch":
        m = {k: draw(junk) for k in draw(st.lists(st.sampled_from(sorted(base)), unique=True))}
        m["k"] = kind
        return _pack(m)
    if how in ("replace", "valid-ish"):
        m = dict(base)
        names = [k for k in base if k not in ("k", "v")] or ["k"]
        for name in draw(st.lists(st.sampled_from(names), min_size=1, max_size=3, unique=True)):
            if how == "valid-ish" and isinstance(m[name], (int, float)) and not isinstance(m[name], bool):
                m[name] = draw(st.one_of(st.integers(0, 2**62), st.floats(-1e7, 1e7)))  # within the types
            elif how == "valid-ish" and isinstance(m[name], str):
                m[name] = draw(st.sampled_from(["", "r0", "r2", "r9", "robot/r0", "world", "monitor", "supervisor"]))
            else:
                m[name] = draw(junk)
        return _pack(m)
    if how == "delete":
        m = dict(base)
        for name in draw(st.lists(st.sampled_from(sorted(base)), min_size=1, unique=True)):
            m.pop(name, None)
        return _pack(m)
    if how == "add":
        m = dict(base)
        m[draw(st.text(max_size=12))] = draw(junk)
        return _pack(m)
    if how == "envelope":
        m = dict(base)
        m[draw(st.sampled_from(["v", "k", "src", "seq"]))] = draw(junk)
        return _pack(m)
    data = bytearray(_pack(base))
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "dup"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if op == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[i:]
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        else:
            data += data[i:]
    return bytes(data)


def mutants(data: bytes, seed: int, n: int) -> list[bytes]:
    """`n` byte-level mutants of `data` (bit flips, cuts, insertions, repeats), from a seeded RNG:
    cheap variations around one drawn payload."""
    import random

    rnd = random.Random(seed)
    out = []
    for _ in range(n):
        b = bytearray(data)
        for _ in range(rnd.randint(1, 3)):
            if not b:
                break
            i = rnd.randrange(len(b))
            op = rnd.randrange(4)
            if op == 0:
                b[i] ^= 1 << rnd.randrange(8)
            elif op == 1:
                del b[i:]
            elif op == 2:
                b[i:i] = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 8)))
            else:
                b[i] = rnd.choice([0xc0, 0xc2, 0xc3, 0xcb, 0xcf, 0xd3, 0xdc, 0xde, 0xff, 0x00])
        out.append(bytes(b))
    return out


# --- the real receivers ------------------------------------------------------
class _Publisher:
    def __init__(self) -> None:
        self.count = 0

    def put(self, data) -> None:
        self.count += 1

    def undeclare(self) -> None:
        pass


class _Token:
    def undeclare(self) -> None:
        pass


class _Liveliness:
    def declare_token(self, key):
        return _Token()

    def declare_subscriber(self, key, handler=None, history=False):
        return _Token()


class InertSession:
    """Accepts declarations and puts, delivers nothing: payloads come in through Bus._receive."""

    def declare_publisher(self, key, **kw):
        return _Publisher()

    def declare_subscriber(self, key, handler=None, **kw):
        return _Token()

    def liveliness(self):
        return _Liveliness()


def scenario(tmp: Path) -> swarm_bus.Scenario:
    raw = {"name": "fuzz", "ticks": 50, "seed": 1, "robots": [{"name": "r", "count": 3}],
           "world": {"targets": 3, "arena_radius": 2000.0}, "monitor": {"plots": False, "fault_timeout": 0.01}}
    path = tmp / "fuzz.json"
    import json

    path.write_text(json.dumps(raw))
    return swarm_bus.load_scenario(path)


class Receivers:
    """Every process's handlers for every kind, over inert sessions."""

    def __init__(self, tmp: Path):
        from deploy._up import RunState
        from deploy.supervisor import Supervisor
        from monitor._service import MonitorService
        from robot_agent._brain import RobotBrain
        from robot_agent._shell import Shell
        from world_service import make_world
        from world_service._service import WorldService

        import queue
        import threading
        import types

        sc = self.scenario = scenario(tmp)
        self.buses = {}

        def bus(name: str, lockstep: bool = True) -> swarm_bus.Bus:
            b = self.buses[name] = swarm_bus.Bus(InertSession(), SID, name, lockstep=lockstep)
            return b

        self.world = WorldService(bus("world"), sc, make_world(sc))
        self.world.world.reset(sc.seed)
        self.monitor = MonitorService(sc, SID, tmp / "monitor")
        self.monitor.bus = bus("monitor")
        self.monitor.note_alive("supervisor", True)
        clock = swarm_bus.SimClock(sc.tick_seconds)
        self.brain = RobotBrain(sc.robot("r0"), sc, clock, sc.seed)
        args = types.SimpleNamespace(swarm_id=SID, id="r0")
        self.shell = Shell(bus("robot/r0"), self.brain, clock, args, sc, queue.SimpleQueue(), threading.Event(), True)
        self.supervisor = Supervisor(tmp / "logs", bus("supervisor"), swarm_id=SID, live_timeout=0.01)
        self.launcher = RunState()
        self.handled = 0

    def close(self) -> None:
        self.supervisor.close()
        self.monitor.writer.close()

    def routes(self, kind: str) -> list:
        """(bus, key, handler, expect) of every subscriber of `kind`, as the processes declare them."""
        w, m, sh, sid = self.world, self.monitor, self.shell, SID
        q = lambda k: (lambda msg, key: m.handle(k, msg, key, 0.0))  # the monitor's main loop, at once
        B = self.buses
        robot_key = keys.sensors(sid, "r0")
        table = {
            "sensors": [(B["robot/r0"], robot_key, lambda msg, key: sh.on_sensors(msg), Sensors)],
            "command": [(B["world"], keys.command(sid, "r1"), w.inbox.on_command, Command),
                        (B["world"], keys.command(sid, "r9"), w.inbox.on_command, Command)],
            "activity": [(B["world"], keys.activity(sid, "r1"), w._on_activity, Activity),
                         (B["monitor"], keys.activity(sid, "r1"), q("activity"), Activity),
                         (B["robot/r0"], keys.activity(sid, "r1"), lambda msg, key: (sh.on_activity(msg), self.brain.on_activity(msg)), Activity)],
            "truth": [(B["monitor"], keys.truth(sid), q("truth"), Truth)],
            "clock": [(B["monitor"], keys.clock(sid), q("clock"), ClockMessage),
                      (B["robot/r0"], keys.clock(sid), lambda msg, key: None, ClockMessage),
                      (B["supervisor"], keys.clock(sid), self.launcher.on_clock, ClockMessage)],
            "fault": [(B["monitor"], keys.fault_request(sid), q("fault_request"), Fault)],
            "barrier_ack": [(B["world"], keys.barrier_ack(sid), w.inbox.on_ack, BarrierAck)],
            "process_control": [(B["supervisor"], keys.supervisor_control(sid),
                                 lambda msg, key: self.supervisor._handle_control(msg), ProcessControl)],
            "process_report": [(B["monitor"], keys.supervisor_report(sid), q("process_report"), ProcessReport)],
            "impairment": [(b, keys.impairment(sid), b._on_impairment_control, ImpairmentControl) for b in B.values()],
            "world_control": [(B["world"], keys.world_control(sid), w.inbox.on_control, WorldControl)],
            "monitor_status": [(B["supervisor"], keys.monitor_status(sid), self.launcher.on_status, MonitorStatus)],
            "event": [(B["monitor"], keys.event(sid, "world"), q("event"), Event)],
        }
        return table[kind]

    def main_loops(self) -> None:
        """What the processes' main loops do with what the callbacks recorded."""
        w = self.world
        with w.inbox.cond:
            acks = list(w.inbox.acks.values())
            w.inbox.acks.clear()
            commands = dict(w.inbox.commands)
        w.apply_pending()
        for ack in acks:
            for f in ack.applied:
                if isinstance(f, dict):
                    w.apply_fault(f)
        got = {r: c for r, c in commands.items() if r in w.world.agents}
        w.note_sent_activity(got)
        w.world.step(got)
        self.world.inbox.commands.clear()
        self.monitor.stop_reason = None  # a fuzzed Clock(end) must not end the fuzzing

    def errors(self) -> int:
        return sum(sum(b.handler_errors.values()) for b in self.buses.values())

    def invalid(self) -> int:
        return sum(b.stats()["invalid"] for b in self.buses.values())


def feed(rx: Receivers, kind: str, data: bytes) -> bool:
    """One payload to every subscriber of `kind`; True when it decoded as a valid `kind`."""
    routes = rx.routes(kind)
    try:
        msg = decode(data, type(valid_messages()[kind]))
        ok = True
    except InvalidMessage:
        ok = False
    before = rx.invalid()
    for b, key, handler, expect in routes:
        b._receive(data, key, handler, expect)
    if not ok:
        assert rx.invalid() == before + len(routes), "a bad message not counted once per receiver"
    rx.main_loops()
    return ok
