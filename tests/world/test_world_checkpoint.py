"""World snapshots and the checkpoint file: a world continued from a checkpoint is the same
world, tick for tick; a damaged file is refused, never half-read. In-process, no Zenoh."""

import os
from pathlib import Path

import pytest

import swarm_bus
from swarm_bus import Command
from world_service import make_world
from world_service._checkpoint import MAGIC, CheckpointError, CheckpointWriter, decode_record, read_checkpoint
from world_service._events import MissReporter
from world_service._service import ResumeRefused, WorldService

HERE = Path(__file__).parent

NOISY = {"world.targets": 10, "world.sensor_noise_range": 20.0, "world.sensor_noise_bearing": 0.05,
         "world.sensor_miss_probability": 0.2, "world.odometry_noise": 3.0, "world.target_motion": "random",
         "robots": [{"name": "r", "count": 10}]}


def scenario(**overrides):
    return swarm_bus.load_scenario(HERE / "minimal.toml").with_overrides(**overrides)


def commands(world, tick):
    # commands that change with the tick and the robot, so a wrong resumption shows
    return {rid: Command(robot=rid, tick=tick, speed=10.0 + (tick * 7 + i * 3) % 30, turn_rate=((tick + i) % 5 - 2) * 0.1)
            for i, rid in enumerate(world.possible_agents)}


def run(world, first, last, faults=None):
    out = []
    for t in range(first, last):
        for f in (faults or {}).get(t, []):
            f(world)
        out.append(world.step(commands(world, t)))
    return out


# ticks on both sides of the random streams' chunk boundaries (64 for sensors, 256 for targets)
@pytest.mark.parametrize("at", [0, 1, 63, 64, 65, 255, 256])
def test_a_world_restored_from_a_snapshot_continues_exactly(at):
    sc = scenario(**NOISY)
    faults = {5: [lambda w: w.degrade("r2", {"sensing_range": 300.0, "sensor_miss_probability": 0.5})],
              20: [lambda w: w.set_alive("r4", False)], 40: [lambda w: w.set_alive("r4", True)]}
    ref = make_world(sc)
    ref.reset(sc.seed)
    expected = run(ref, 0, at + 120, faults)
    world = make_world(sc)
    world.reset(sc.seed)
    run(world, 0, at, faults)
    blob = world.snapshot()
    resumed = make_world(sc)  # a new process: a world built from the scenario, then the snapshot
    resumed.load_snapshot(blob)
    assert resumed.tick == at
    assert resumed.observe() == (expected[at - 1] if at else ref_first(sc))
    got = run(resumed, at, at + 120, faults)
    assert got == expected[at:]
    assert resumed.commands_missing == ref.commands_missing and resumed.agents == ref.agents


def ref_first(sc):
    w = make_world(sc)
    return w.reset(sc.seed)


def test_the_snapshot_holds_stream_positions_not_chunks():
    sc = scenario(**NOISY)
    w = make_world(sc)
    w.reset(sc.seed)
    run(w, 0, 10)
    assert len(w.snapshot()) < 30_000  # the drawn chunks alone are ~400 kB


def test_the_snapshot_holds_of_the_readings_only_the_believed_poses():
    # The readings follow from the stored state and the tick's held sensor draws; only the
    # odometry draw is not drawn again. Kept sparse they were 14.6 of a 100-robot snapshot's 37 kB.
    sc = scenario(**dict(NOISY, robots=[{"name": "r", "count": 100}]))
    w = make_world(sc)
    w.reset(sc.seed)
    run(w, 0, 5)
    with_readings = len(w.snapshot())
    readings, w._readings = w._readings, None
    without = len(w.snapshot())
    w._readings = readings
    assert with_readings - without <= readings.believed.nbytes + 64
    resumed = make_world(sc)
    resumed.load_snapshot(w.snapshot())
    assert resumed.observe() == w.observe()
    assert run(resumed, 5, 30) == run(w, 5, 30)


def test_the_snapshot_holds_bodies_and_degradations_not_the_capability_arrays_they_give():
    from world_service._state import unpack

    sc = scenario(**NOISY)
    w = make_world(sc)
    w.reset(sc.seed)
    run(w, 0, 5)
    w.degrade("r2", {"max_speed": 3.5, "sensing_range": 250.0, "stuck": True})
    w.replace_body("r3", next(iter(sc.bodies)))
    fields = unpack(w.snapshot())["state"]["core"]["fields"]
    assert not {"max_speed", "max_turn_rate", "sensing_range", "sensor_noise_range", "sensor_miss_probability",
                "stuck"} & set(fields)
    resumed = make_world(sc)
    resumed.load_snapshot(w.snapshot())
    for name in ("max_speed", "max_turn_rate", "sensing_range", "sensor_noise_range", "sensor_miss_probability", "stuck"):
        got, want = getattr(resumed.core, name), getattr(w.core, name)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes(), name
    assert resumed.observe() == w.observe()
    assert run(resumed, 5, 40) == run(w, 5, 40)


def test_a_snapshot_whose_bodies_do_not_fit_the_scenario_is_refused_and_changes_nothing():
    from world_service._state import pack, unpack

    sc = scenario(**NOISY)
    w = make_world(sc)
    w.reset(sc.seed)
    run(w, 0, 5)
    data = unpack(w.snapshot())
    data["state"]["_body_name"] = ["no-such-body"] * len(w.possible_agents)
    data["state"]["tick"] = 999
    target = make_world(sc)
    target.reset(sc.seed)
    with pytest.raises(ValueError, match="does not fit this scenario"):
        target.load_snapshot(pack(data))
    assert target.tick == 0 and target.body_name("r0") == w.body_name("r0")


@pytest.mark.parametrize("fault", ["degrade", "kill", "place"])
def test_a_snapshot_taken_after_a_fault_resensed_the_tick_continues_exactly(fault):
    # A fault at a barrier makes the world sense its tick again (the same held miss and noise
    # draws, a new odometry draw): the recomputed readings must be those, not a fresh draw.
    sc = scenario(**NOISY)
    apply = {"degrade": lambda w: w.degrade("r3", {"sensor_miss_probability": 0.7, "sensor_noise_range": 50.0}),
             "kill": lambda w: w.set_alive("r1", False),
             "place": lambda w: w.place("r2", [100.0, -50.0, 1.0])}[fault]
    w = make_world(sc)
    w.reset(sc.seed)
    run(w, 0, 64)  # 64: the sensor streams' chunk boundary
    w.observe()
    apply(w)
    before = w.observe()  # sensed again within tick 64
    resumed = make_world(sc)
    resumed.load_snapshot(w.snapshot())
    assert resumed.observe() == before
    assert run(resumed, 64, 140) == run(w, 64, 140)


def test_a_checkpoint_of_format_3_is_passed_over_with_its_reason(tmp_path):
    # format 3 stored the readings sparse; its world state is not this one's
    import hashlib
    import struct

    import msgpack

    from world_service._checkpoint import FORMAT

    sc = scenario()
    s = service(sc, tmp_path)
    s.world.reset(sc.seed)
    s.save_checkpoint(12)
    s.checkpoints.close()
    _, payload = decode_record((tmp_path / "world.ckpt.0").read_bytes())
    body = msgpack.packb(payload, use_bin_type=True)
    head = struct.pack(">QQ", 7, len(body))
    (tmp_path / "world.ckpt.0").write_bytes(b"swarm-world-checkpoint/3\n" + head
                                            + hashlib.sha256(head + body).digest() + body)
    older = service(sc, tmp_path)
    assert find(older) is None
    assert FORMAT != 3 and "format 3" in older.checkpoints.resume_note
    assert f"reads format {FORMAT} only" in older.checkpoints.resume_note


def test_box_world_snapshot_continues_exactly():
    sc = swarm_bus.parse_scenario({
        "tick_seconds": 0.5, "world": {"kind": "boxpush"},
        "robots": [{"name": "blue", "ids": ["blue"], "body": "r2", "box_end": "left"},
                   {"name": "genghis", "ids": ["genghis"], "body": "genghis", "box_end": "right"}]})

    def cmds(t):
        return {"blue": Command(robot="blue", tick=t, box_action="push" if t % 7 else "goto_right"),
                "genghis": Command(robot="genghis", tick=t, box_action="push")}
    w = make_world(sc)
    w.reset(sc.seed)
    for t in range(13):
        w.step(cmds(t))
    w.degrade("genghis", {"push_strength": 0.5})
    ref2 = make_world(sc)
    ref2.load_snapshot(w.snapshot())
    assert [ref2.step(cmds(t)) for t in range(13, 40)] == [w.step(cmds(t)) for t in range(13, 40)]
    assert ref2.body("genghis")["push_strength"] == 0.5


def test_a_snapshot_of_another_world_is_refused():
    a = make_world(scenario())
    a.reset(1)
    b = make_world(scenario(robots=[{"name": "q", "count": 2}]))
    with pytest.raises(ValueError, match="robots"):
        b.load_snapshot(a.snapshot())


def test_checkpoints_alternate_slots_and_the_newest_wins(tmp_path):
    assert read_checkpoint(tmp_path) is None
    w = CheckpointWriter(tmp_path)
    sizes = [w.write({"tick": t, "pad": b"x" * (100 - t)}) for t in range(5)]
    assert read_checkpoint(tmp_path)["tick"] == 4
    assert sorted(os.listdir(tmp_path)) == ["world.ckpt.0", "world.ckpt.1"]
    assert (tmp_path / "world.ckpt.0").stat().st_size == sizes[4]  # ticks 0, 2, 4 went to slot 0
    w.close()
    # a new writer (the restarted world) continues the numbering and spares the newest slot
    w2 = CheckpointWriter(tmp_path)
    w2.write({"tick": 5}, sync=True)
    assert read_checkpoint(tmp_path)["tick"] == 5
    assert decode_record((tmp_path / "world.ckpt.0").read_bytes())[1]["tick"] == 4
    w2.close()


def test_a_write_torn_anywhere_leaves_the_previous_checkpoint(tmp_path):
    w = CheckpointWriter(tmp_path)
    w.write({"tick": 1, "blob": bytes(range(200))})
    w.write({"tick": 2, "blob": bytes(range(150))})
    w.close()
    slot = tmp_path / "world.ckpt.1"  # holds tick 2
    data = slot.read_bytes()
    old = bytes(60) + b"older bytes the slot held before" * 20  # what a torn pwrite leaves behind the cut
    for cut in range(len(data)):
        slot.write_bytes(data[:cut] + old[cut:])
        assert read_checkpoint(tmp_path)["tick"] == (2 if cut >= len(data) else 1), cut
    for i in range(len(data)):
        flipped = bytearray(data)
        flipped[i] ^= 0x40
        slot.write_bytes(bytes(flipped))
        assert read_checkpoint(tmp_path)["tick"] == 1, i
    (tmp_path / "world.ckpt.0").write_bytes(b"junk")
    with pytest.raises(CheckpointError, match="bad magic"):
        read_checkpoint(tmp_path)
    for cut in range(len(MAGIC), len(data)):
        with pytest.raises(CheckpointError):
            decode_record(data[:cut])


class _NoBus:
    swarm_id = "s1"

    def seen(self, kind):
        return {}


def service(sc, out, sid="s1", **kw):
    bus = _NoBus()
    bus.swarm_id = sid
    return WorldService(bus, sc, make_world(sc), out=out, **kw)


def find(svc: WorldService) -> dict | None:
    """The checkpoint this service would resume from (WorldService.run asks the same)."""
    return svc.checkpoints.find(svc.world.load_snapshot)


def test_which_checkpoint_a_start_resumes(tmp_path):
    sc = scenario()
    s = service(sc, tmp_path)
    s.world.reset(sc.seed)
    s.save_checkpoint(12)
    assert find(service(sc, tmp_path))["tick"] == 12
    assert find(service(sc, tmp_path, resume=False)) is None
    # another run's checkpoint is refused: resuming would mix two runs, a fresh start overwrite it
    with pytest.raises(ResumeRefused, match="another scenario"):
        find(service(sc.with_overrides(seed=8), tmp_path))
    with pytest.raises(ResumeRefused, match="swarm 's1'"):
        find(service(sc, tmp_path, sid="s2"))
    assert find(service(sc.with_overrides(seed=8), tmp_path, resume=False)) is None
    s.save_checkpoint(sc.ticks, ended=True)
    done = service(sc, tmp_path)
    assert find(done) is None and done.checkpoints.already_ended
    for slot in ("world.ckpt.0", "world.ckpt.1"):
        (tmp_path / slot).write_bytes(b"junk")
    junk = service(sc, tmp_path)
    assert find(junk) is None and "bad magic" in junk.checkpoints.resume_note


def test_deadline_miss_reports_are_rate_limited_and_lose_no_count():
    m = MissReporter(interval=1.0)
    m.note("r1", 3)
    assert m.due(10.0) == [{"robot": "r1", "misses": 1, "first_tick": 3, "last_tick": 3, "total": 1}]
    for t in range(4, 9):
        m.note("r1", t)
    m.note("r2", 8)
    assert [r["robot"] for r in m.due(10.5)] == ["r2"]  # r1 reported 0.5 s ago: held back
    assert m.unreported == {"r1": 5}
    assert m.due(10.9) == []
    assert m.due(11.0) == [{"robot": "r1", "misses": 5, "first_tick": 4, "last_tick": 8, "total": 6}]
    assert m.due(20.0) == [] and m.totals == {"r1": 6, "r2": 1}


def test_the_checkpoint_holds_no_pickle_and_an_old_pickle_checkpoint_is_refused_clearly(tmp_path):
    import pickle

    import msgpack

    sc = scenario(**NOISY)
    world = make_world(sc)
    world.reset(sc.seed)
    run(world, 0, 5)
    blob = world.snapshot()
    assert b"\x80\x04" not in blob[:2] and isinstance(msgpack.unpackb(blob, raw=False, ext_hook=lambda c, d: None,
                                                                     strict_map_key=False), dict)
    w = CheckpointWriter(tmp_path)
    w.write({"format": 1, "world": blob})
    w.close()
    with open(tmp_path / "world.ckpt.0", "rb") as f:
        assert b"pickle" not in f.read() and pickle.PROTO not in blob[:1]
    # format 2 was a pickle: a file of it is refused with a reason, never unpickled
    old = b"swarm-world-checkpoint/2\n" + bytes(48) + pickle.dumps({"x": 1})
    with pytest.raises(CheckpointError, match="format 2 \\(a pickle, from an older version\\).*format 4"):
        decode_record(old)
    with pytest.raises(CheckpointError, match="not a world checkpoint"):
        decode_record(b"something else entirely")


def test_a_snapshot_naming_a_foreign_class_or_version_is_refused():
    import msgpack

    from world_service._state import _OBJECT, STATE_VERSION, pack

    sc = scenario(**NOISY)
    world = make_world(sc)
    world.reset(sc.seed)
    evil = pack({"state_version": STATE_VERSION, "kind": "cmommt", "robots": world.possible_agents,
                 "state": {"tick": msgpack.ExtType(_OBJECT, msgpack.packb(["Popen", {"args": ["true"]}]))}})
    with pytest.raises(ValueError, match="class 'Popen' is not part of the world's state"):
        world.load_snapshot(evil)
    with pytest.raises(ValueError, match="version 99"):
        world.load_snapshot(pack({"state_version": 99}))
    with pytest.raises(ValueError, match="not a world snapshot"):
        world.load_snapshot(b"\xc1garbage")


def test_a_boxpush_world_resumes_from_its_snapshot():
    sc = swarm_bus.load_scenario(Path(__file__).resolve().parents[2] / "deploy/scenarios/boxpush-failure.toml")
    ref = make_world(sc)
    ref.reset(sc.seed)
    acts = lambda t: {rid: Command(robot=rid, tick=t, box_action=("push" if (t + i) % 3 else "none"))  # noqa: E731
                      for i, rid in enumerate(ref.possible_agents)}
    for t in range(10):
        ref.step(acts(t))
    resumed = make_world(sc)
    resumed.load_snapshot(ref.snapshot())
    for t in range(10, 30):
        assert resumed.step(acts(t)) == ref.step(acts(t))


def test_the_last_commands_are_stored_as_one_map_with_each_message_as_the_wire_has_it():
    import msgpack

    from world_service._state import _MESSAGE_MAP, MessageMap, pack, unpack

    wired = swarm_bus.decode(swarm_bus.encode(Command(robot="r1", tick=3, speed=12.5, activity_seq=9), src="robot/r1", seq=4))
    last = {"r0": Command(robot="r0", tick=3, speed=1.0, turn_rate=-0.25), "r1": wired}
    blob = pack({"_last": MessageMap(last)})
    ext = msgpack.unpackb(blob, raw=False, ext_hook=lambda code, data: (code, data))["_last"]
    assert ext[0] == _MESSAGE_MAP
    assert ext[1] == b"\x82" + b"".join(  # a map of two entries
        msgpack.packb(k) + swarm_bus.encode(m) for k, m in last.items())
    back = unpack(blob)["_last"]
    assert back == last and type(back) is dict


def test_the_service_counts_survive_a_resume(tmp_path):
    """Every count world.json reports for the whole run is in the checkpoint: a resumed world
    goes on from it (sensors_resent was not, and counted from 0 again after a resume)."""
    import swarm_bus
    from tests.chaos.fuzz_tools import SID, InertSession, scenario
    from world_service._service import WorldService

    sc = scenario(tmp_path)

    def service():
        w = WorldService(swarm_bus.Bus(InertSession(), SID, "world", lockstep=True), sc, make_world(sc))
        w.world.reset(sc.seed)
        return w

    before = service()
    before.command_round.sensors_resent, before.command_round.robot_ticks, before.barrier_timeouts = 3, 40, 2
    after = service()
    after.load_service_state(before.service_state())
    assert (after.command_round.sensors_resent, after.command_round.robot_ticks, after.barrier_timeouts) == (3, 40, 2)
