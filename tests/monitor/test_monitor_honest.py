"""Honest outcomes: the verdict of a report, `swarm report` rebuilding report.json from the
trace, the trace's writer lock, and corruption reported with its offset."""

from __future__ import annotations

import io
import json

import pytest

from monitor import RecordWriter, RunObserver, TraceLocked, assess, scan, trace_main
from monitor._record import frame
from swarm_bus import Truth, parse_scenario
from tests.helpers import run_swarm_up


def _report(**kw):
    base = {"ticks_planned": 100, "ticks": 100, "end_tick": 100, "gaps": [], "faults": [], "refusals": {}}
    base.update(kw)
    return base


def codes(problems):
    return [p["code"] for p in problems]


def test_a_clean_run_has_no_problems():
    assert assess(_report()) == ([], [])


def test_ended_early_unscored_and_no_end_are_problems():
    assert codes(assess(_report(end_tick=60, ticks=60))[0]) == ["ended_early"]
    assert codes(assess(_report(ticks=90))[0]) == ["ticks_unscored"]
    assert codes(assess(_report(end_tick=None, ticks=40))[0]) == ["no_end"]


def test_a_gap_after_a_scheduled_monitor_kill_is_a_note_a_gap_by_hand_is_a_problem():
    kill = {"kind": "monitor-kill", "tick": 60}
    gap = {"after_tick": 60, "resumed_tick": 70}
    problems, notes = assess(_report(ticks=90, gaps=[gap], faults=[kill]))
    assert problems == [] and codes(notes) == ["ticks_unscored_by_fault"]
    problems, _ = assess(_report(ticks=80, gaps=[gap, {"after_tick": 80, "resumed_tick": 90}], faults=[kill]))
    assert codes(problems) == ["ticks_unscored"]


def test_unscored_ticks_after_a_router_fault_are_its_outage_any_other_run_of_them_is_a_problem():
    router = {"kind": "router", "tick": 30}
    problems, notes = assess(_report(ticks=80, unrecorded_ranges=[[34, 53]], faults=[router], mode="realtime"))
    assert problems == [] and codes(notes) == ["ticks_unscored_by_fault"]
    # a second run of lost truths: the fault explains only the first one after it
    problems, _ = assess(_report(ticks=70, unrecorded_ranges=[[34, 53], [60, 69]], faults=[router], mode="realtime"))
    assert codes(problems) == ["ticks_unscored"]
    problems, _ = assess(_report(ticks=80, unrecorded_ranges=[[10, 29]], faults=[router], mode="realtime"))
    assert codes(problems) == ["ticks_unscored"]  # before the fault


def test_the_clock_jump_after_a_realtime_router_outage_is_a_note_once_per_outage():
    router = {"kind": "router", "tick": 30}
    once = {"robot/r1": {"refused": {"clock:tick ahead of the window": 1, "sensors:tick ahead of the window": 1}}}
    problems, notes = assess(_report(refusals=once, faults=[router], mode="realtime"))
    assert problems == [] and codes(notes) == ["ticks_jumped_by_fault"]
    twice = {"robot/r1": {"refused": {"clock:tick ahead of the window": 2}}}
    assert codes(assess(_report(refusals=twice, faults=[router], mode="realtime"))[0]) == ["forged_control_refused"]
    assert codes(assess(_report(refusals=once, faults=[router], mode="lockstep"))[0]) == ["forged_control_refused"]


def test_the_clock_jump_of_a_robot_back_from_its_pause_is_a_note_once_per_pause_and_only_its_own():
    # make chaos: pause r0 at 2, resume at 287 - r0's first clock after it was refused, the next confirmed
    pause = {"kind": "pause", "target": "r0", "tick": 2}
    once = {"robot/r0": {"refused": {"clock:tick ahead of the window": 1}}}
    problems, notes = assess(_report(refusals=once, faults=[pause], mode="lockstep"))
    assert problems == [] and codes(notes) == ["ticks_jumped_by_fault"]
    twice = {"robot/r0": {"refused": {"clock:tick ahead of the window": 2}}}
    assert codes(assess(_report(refusals=twice, faults=[pause]))[0]) == ["forged_control_refused"]
    other = {"robot/r1": {"refused": {"clock:tick ahead of the window": 1}}}  # r1 was never paused
    assert codes(assess(_report(refusals=other, faults=[pause]))[0]) == ["forged_control_refused"]
    assert codes(assess(_report(refusals=once))[0]) == ["forged_control_refused"]  # no pause at all


def test_a_broadcast_the_monitor_never_heard_fails_the_run_unless_a_monitor_or_router_fault_explains_it():
    problems, notes = assess(_report(activity_missed={"r2": 3}))
    assert codes(problems) == ["activity_missed"] and "r2 3" in problems[0]["message"] and notes == []
    for kind in ("monitor-kill", "router"):
        problems, notes = assess(_report(activity_missed={"r2": 3}, faults=[{"kind": kind, "tick": 40}]))
        assert problems == [] and codes(notes) == ["activity_missed_by_fault"]
    # other faults lose nothing on the monitor's unimpaired bus: still a problem
    problems, _ = assess(_report(activity_missed={"r2": 1}, faults=[{"kind": "loss", "tick": 40}]))
    assert codes(problems) == ["activity_missed"]


def test_seq_gaps_count_skipped_numbers_per_incarnation_late_arrivals_fill_them_memory_bounded():
    from monitor._seqgaps import MISSING_KEPT, SeqGaps

    g = SeqGaps()
    for n in (1, 2, 4, 5, 8):
        g.on_seq("r1", n)
    assert g.missed() == {"r1": 3}  # 3, 6, 7
    g.on_seq("r1", 6)  # reordered by latency: arrived after all
    g.on_seq("r1", 5)  # a duplicate changes nothing
    assert g.missed() == {"r1": 2}
    # a restart numbers from 1 above its incarnation's base: no gap between incarnations
    for n in (1, 2, 3):
        g.on_seq("r2", n)
    for n in (1, 2):
        g.on_seq("r2", (1 << 32) | n)
    assert g.missed() == {"r1": 2}
    # an incarnation whose first broadcasts never arrived
    g.on_seq("r3", (2 << 32) | 3)
    assert g.missed() == {"r1": 2, "r3": 2}
    # a huge jump is counted, not remembered number by number
    big = SeqGaps()
    big.on_seq("r4", 10 * MISSING_KEPT)
    assert big.missed() == {"r4": 10 * MISSING_KEPT - 1}
    assert len(big._streams[("r4", 0)].missing) == MISSING_KEPT


def test_the_monitors_lockstep_window_for_broadcasts_is_a_barrier_stride_wider_than_a_robots():
    # the monitor trails the lockstep loop between barriers: a broadcast 7 ticks ahead of the
    # truths it heard is a robot's real one (seen in tests/boxpush), not to be refused and lost
    from monitor._checks import MonitorChecks
    from swarm_bus import BARRIER_STRIDE
    from swarm_bus import Activity, ActivityGuard, ClockMessage
    from swarm_bus._guards import TICK_AHEAD

    sc = parse_scenario({"name": "w", "ticks": 100, "robots": [{"name": "r", "count": 2}]})
    checks = MonitorChecks(sc)
    heard = ClockMessage(tick=20, time=2.0, phase="tick", mode="lockstep", ticks_total=100, src="world", seq=1)
    assert checks.clock(heard, "swarm/x/world/clock") is None

    def act(tick):
        return Activity(robot="r1", tick=tick, time=0.0, src="robot/r1", seq=1)

    key = "swarm/x/robot/r1/activity"
    assert checks.activity(act(27), key) is None
    assert checks.activity(act(20 + 5 + BARRIER_STRIDE + 1), key) == TICK_AHEAD  # still bounded
    robot = ActivityGuard(sc.robot_ids, lambda: 20, ahead=5)  # a robot's, in the loop: 5
    assert robot(act(27), key) == TICK_AHEAD


def test_a_fault_that_could_not_be_carried_out_fails_the_run_one_that_found_nothing_to_do_is_a_note():
    no_node = {"tick": 10, "kind": "kill", "target": "c0", "detail": "c0 is placed on host lab-c, whose `swarm node` is not alive"}
    gone = {"tick": 12, "kind": "kill", "target": "r1", "detail": "kill: r1 is not running", "moot": True}
    problems, notes = assess(_report(faults_failed=[no_node, gone]))
    assert codes(problems) == ["fault_failed"] and "lab-c" in problems[0]["message"]
    assert codes(notes) == ["fault_moot"] and "r1 at tick 12" in notes[0]["message"]
    assert assess(_report(faults_failed=[gone]))[0] == []
    # the supervisor's flag decides, not the wording: the same detail without it fails the run
    unflagged = {k: v for k, v in gone.items() if k != "moot"}
    assert codes(assess(_report(faults_failed=[unflagged]))[0]) == ["fault_failed"]


def test_one_refused_control_fails_the_run_and_data_refusals_only_beyond_the_threshold():
    one_control = {"world": {"refused": {"barrier_ack:no barrier outstanding for its tick": 1}}}
    assert codes(assess(_report(refusals=one_control))[0]) == ["forged_control_refused"]
    conflict = {"monitor": {"refused": {"truth:conflicting duplicate of a tick": 1}}}
    assert codes(assess(_report(refusals=conflict))[0]) == ["forged_control_refused"]
    few = {"robot/r1": {"refused": {"sensors:tick ahead of the window": 3}}}
    problems, notes = assess(_report(refusals=few))
    assert problems == [] and codes(notes) == ["messages_refused"]
    many = {"robot/r1": {"refused": {"sensors:tick ahead of the window": 11}}}
    assert codes(assess(_report(refusals=many))[0]) == ["intrusion_refused"]
    forged = {"world": {"refused": {}, "forged": {"clock": 1}}}
    assert codes(assess(_report(refusals=forged))[0]) == ["forged_messages_seen"]


def test_a_truth_listing_20000_robot_ids_costs_linear_work():
    # the robot list was a Python list searched per id: 20,000 ids took ~10 s; a set takes milliseconds
    obs = RunObserver(parse_scenario({"name": "x", "ticks": 10, "robots": [{"name": "r", "count": 3}]}))
    ids = [f"x{i}" for i in range(20_000)]
    obs.on_truth(Truth(tick=1, time=0.1, robot_ids=ids))
    obs.on_truth(Truth(tick=2, time=0.2, robot_ids=ids))
    assert len(obs.robot_ids) == 20_003


def test_a_second_writer_of_the_trace_is_refused(tmp_path):
    path = tmp_path / "trace.rec"
    with RecordWriter(path) as w:
        w.append({"rec": "open", "wall": 1.0})
        with pytest.raises(TraceLocked, match="being written by another process"):
            RecordWriter(path)
    with RecordWriter(path) as w2:  # the lock goes with the writer
        w2.append({"rec": "open", "wall": 2.0})
    assert [r["wall"] for r in scan(path).records] == [1.0, 2.0]


def test_corruption_in_the_middle_is_reported_with_its_offset_a_torn_tail_is_tolerated(tmp_path):
    path = tmp_path / "trace.rec"
    frames = [frame({"rec": "event", "wall": float(i), "n": i}) for i in range(5)]
    bad_at = len(frames[0]) + len(frames[1])
    data = bytearray(b"".join(frames))
    data[bad_at + 14] ^= 0xFF  # a flipped byte inside the third record
    path.write_bytes(bytes(data))
    res = scan(path)
    assert [r["n"] for r in res.records] == [0, 1, 3, 4]
    assert res.corrupt == [{"offset": bad_at, "bytes": len(frames[2])}]
    err = io.StringIO()
    import contextlib

    with contextlib.redirect_stderr(err):
        assert trace_main([str(path)], out=io.StringIO()) == 1
    assert f"at offset {bad_at}" in err.getvalue()
    # a write cut by a crash: tolerated (exit 0) and said so
    path.write_bytes(b"".join(frames) + frames[0][:7])
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert trace_main([str(path)], out=io.StringIO()) == 0
    assert "torn tail: the last 7 bytes" in err.getvalue()


SMALL = """
name = "rebuilt"
ticks = 80
seed = 5
[[robots]]
name = "r"
count = 3
[[faults]]
at = 20
kind = "kill"
target = "r1"
[[faults]]
at = 50
kind = "restart"
target = "r1"
"""


@pytest.mark.integration
def test_swarm_report_rebuilds_the_monitors_own_report_from_the_trace(tmp_path, capsys):
    from deploy.cli import main as swarm_cli
    from monitor._replay import LIVE_ONLY_FIELDS

    sc = tmp_path / "s.toml"
    sc.write_text(SMALL)
    out = tmp_path / "run"
    code, text = run_swarm_up(str(sc), "--out", str(out))
    assert code == 0, text
    own = json.loads((out / "report.json").read_text())
    assert own["outcome"] == "ok" and own["problems"] == []
    assert swarm_cli(["report", str(out), "--stdout"]) == 0
    rebuilt = json.loads(capsys.readouterr().out)
    left_out = set(LIVE_ONLY_FIELDS) | {"plots", "rebuilt_from_trace"}
    assert {k: v for k, v in own.items() if k not in left_out} == {k: v for k, v in rebuilt.items() if k not in left_out}
    assert rebuilt["cmommt"]["ticks"] == 80 and len(rebuilt["faults"]) == 2 and rebuilt["broadcasts"]["r1"]["incarnations"] == [0, 1]
    assert own["activity_missed"] == {} == rebuilt["activity_missed"]  # a restart starts new numbers, no gap
    # ablation: the same trace without one of r1's broadcasts (second incarnation) says the monitor missed it
    from monitor._record import scan

    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "scenario.json").write_bytes((out / "scenario.json").read_bytes())
    records = scan(out / "trace.rec").records
    r1 = [i for i, r in enumerate(records) if r.get("rec") == "activity" and r["m"].get("robot") == "r1"
          and r["m"].get("incarnation") == 1]
    assert len(r1) >= 3
    writer = RecordWriter(cut / "trace.rec")
    for i, r in enumerate(records):
        if i != r1[1]:
            writer.append(r)
    writer.close()
    assert swarm_cli(["report", str(cut), "--stdout"]) == 1
    lost = json.loads(capsys.readouterr().out)
    assert lost["activity_missed"] == {"r1": 1} and codes(lost["problems"]) == ["activity_missed"]
    # a lost report comes back from the trace alone
    (out / "report.json").unlink()
    assert swarm_cli(["report", str(out)]) == 0
    assert json.loads((out / "report.json").read_text())["cmommt"] == own["cmommt"]
    # damage in the middle of the trace: said, with its offset, and the run is no longer ok
    data = bytearray((out / "trace.rec").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (out / "trace.rec").write_bytes(bytes(data))
    assert swarm_cli(["report", str(out)]) == 1
    err = capsys.readouterr().err
    assert "corrupt:" in err and "at offset" in err and "problem: trace_corrupt" in err
