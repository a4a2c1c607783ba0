"""The pure report builder: detection and takeover latencies, fields, plots."""

import json

from monitor.report import build_report
from monitor._plots import write_report_and_plots
from swarm_bus import Activity, Truth, parse_scenario

SCN = parse_scenario({"name": "rep", "seed": 4, "ticks": 20, "robots": [{"name": "r", "count": 3}], "world": {"targets": 2}})


def act(robot, tick, present, task="observe", motivation=None):
    return Activity(robot=robot, tick=tick, time=tick * 0.1, task=task, robots_present=present,
                    motivation=motivation or {"observe": tick * 0.1, "idle": 0.2})


def test_detection_takeover_and_fields(tmp_path):
    ids = ["r0", "r1", "r2"]
    truths = [Truth(tick=t, time=t * 0.1, robot_ids=ids, poses=[[t, 0, 0], [0, t, 0], [t, t, 0]],
                    alive=[True, t < 5, True], targets=[[0, 0], [1, 1]], observing=[[0], [1], []]) for t in range(10)]
    acts = []
    for t in range(0, 10, 2):
        acts.append(act("r0", t, ["r1", "r2"] if t < 8 else ["r2"], task="observe"))
        acts.append(act("r2", t, ["r0", "r1"] if t < 6 else ["r0"], task="idle" if t < 6 else "push"))
        if t < 5:
            acts.append(act("r1", t, ["r0", "r2"], task="push"))
    faults = [{"kind": "kill", "target": "r1", "tick": 5, "wall_time": 1.0, "ident": 1}]
    obs = []
    rep = build_report(SCN, truths, acts, faults, observer_out=obs)
    assert rep["scenario"] == "rep" and rep["seed"] == 4 and rep["mode"] == "lockstep" and rep["ticks"] == 10
    assert rep["robots"] == ids and rep["targets"] == 2
    # ticks 0..4: targets {0,1} -> 2; ticks 5..9: r1 dead -> {0} -> 1
    assert rep["cmommt"]["A"] == (5 * 2 + 5 * 1) / 10 and rep["cmommt"]["observed_fraction"] == 0.75
    (d,) = rep["detections"]
    assert d == {"robot": "r1", "fault_kind": "kill", "fault_tick": 5, "detected_tick": 6, "detected_by": "r2",
                 "latency_ticks": 1, "latency_seconds": d["latency_seconds"]}
    # CMOMMT: every robot does the same tasks, a "takeover" would be meaningless
    assert rep["takeovers"] == [] and "CMOMMT" in rep["takeovers_note"]
    assert rep["faults"][0]["wall_time"] == 1.0
    assert "box" not in rep
    write_report_and_plots(tmp_path, obs[0], rep)
    back = json.loads((tmp_path / "report.json").read_text())
    assert back["cmommt"]["A"] == 1.5
    assert sorted(back["plots"]) == ["plots/motivation.png", "plots/observed_fraction.png", "plots/trajectories.png"]
    assert all((tmp_path / p).stat().st_size > 1000 for p in back["plots"])


def test_restart_before_detection_leaves_it_undetected():
    acts = [act("r0", 0, ["r1"]), act("r0", 4, ["r1"])]
    faults = [{"kind": "pause", "target": "r1", "tick": 1}, {"kind": "resume", "target": "r1", "tick": 3}]
    rep = build_report(SCN, [], acts, faults)
    assert rep["detections"] == [] and rep["undetected"][0]["back_tick"] == 3


def test_box_report():
    from swarm_bus import BoxTruth

    scn = parse_scenario({"name": "box", "world": {"kind": "boxpush", "targets": 0}, "robots": [{"name": "g", "count": 2, "body": "r2"}]})
    t = Truth(tick=0, time=0, robot_ids=["g0", "g1"], poses=[[0, 0, 0]] * 2, alive=[True, True],
              box=BoxTruth(left=3, right=1, progress=2, misalignment=2, pushes={"g0": {"left": 1}}))
    rep = build_report(scn, [t])
    assert rep["box"]["progress"] == 2 and rep["box"]["max_misalignment"] == 2


BOX = parse_scenario({"name": "boxt", "tick_seconds": 0.1, "world": {"kind": "boxpush", "targets": 0},
                      "robots": [{"name": "GREEN", "ids": ["GREEN"], "body": "r2"},
                                 {"name": "BLUE", "ids": ["BLUE"], "body": "r2"}]})


def box_act(robot, tick, task="", completed=()):
    from swarm_bus import TaskCompletion

    return Activity(robot=robot, tick=tick, time=tick * 0.1, task=task, robots_present=["GREEN", "BLUE"],
                    completed=[TaskCompletion(task=t, started=s, finished=f) for t, s, f in completed])


def test_box_takeover_uses_the_last_non_idle_task_and_the_first_naming_broadcast():
    # GREEN's broadcasts between pushes name no task; its last push shows only as a completion.
    # BLUE names push_left twice after the fault: the first one is the takeover.
    acts = [box_act("GREEN", 10, "push_left"), box_act("BLUE", 10, "push_right"),
            box_act("GREEN", 20, "", [("push_left", 1.0, 1.9)]), box_act("BLUE", 20, "", [("push_right", 1.0, 1.9)]),
            box_act("GREEN", 30, ""), box_act("BLUE", 30, ""),
            box_act("BLUE", 50, "push_right"),  # after the fault, its own end: not a takeover
            box_act("BLUE", 92, "push_left"), box_act("BLUE", 95, "push_left")]
    rep = build_report(BOX, [], acts, [{"kind": "kill", "target": "GREEN", "tick": 40}])
    (tk,) = rep["takeovers"]
    assert rep["not_taken_over"] == []
    assert tk == {"robot": "GREEN", "fault_kind": "kill", "task": "push_left", "fault_tick": 40, "taken_tick": 92,
                  "taken_by": "BLUE", "latency_ticks": 52, "latency_seconds": 5.2}
    assert "takeovers_note" not in rep


def test_box_takeover_seen_as_a_completion_after_the_fault_only():
    acts = [box_act("GREEN", 10, "", [("push_left", 0.2, 0.9)]),
            # BLUE's push_left finished before the fault (tick 40 = 4.0 s) does not count ...
            box_act("BLUE", 45, "", [("push_left", 3.0, 3.5)]),
            # ... one finished after it does, though BLUE's broadcast never named the task as current
            box_act("BLUE", 70, "", [("push_left", 5.0, 6.8)])]
    rep = build_report(BOX, [], acts, [{"kind": "replace", "target": "GREEN", "tick": 40, "params": {"body": "genghis"}}])
    (tk,) = rep["takeovers"]
    assert tk["taken_tick"] == 70 and tk["taken_by"] == "BLUE" and tk["fault_kind"] == "replace"


def test_no_takeover_when_the_faulted_robot_never_had_a_task():
    acts = [box_act("GREEN", 10, ""), box_act("BLUE", 50, "push_left")]
    rep = build_report(BOX, [], acts, [{"kind": "kill", "target": "GREEN", "tick": 40}])
    assert rep["takeovers"] == [] and rep["not_taken_over"] == []


def test_a_task_nobody_takes_is_listed():
    acts = [box_act("GREEN", 10, "push_left"), box_act("BLUE", 50, "push_right")]
    rep = build_report(BOX, [], acts, [{"kind": "kill", "target": "GREEN", "tick": 40}])
    assert rep["takeovers"] == []
    assert rep["not_taken_over"] == [{"robot": "GREEN", "fault_kind": "kill", "fault_tick": 40, "task": "push_left"}]


def test_status_line_of_a_box_run_shows_the_box_not_targets():
    from monitor.report import RunObserver
    from swarm_bus import BoxTruth

    obs = RunObserver(BOX)
    obs.on_truth(Truth(tick=3, time=0.3, robot_ids=["GREEN", "BLUE"], poses=[[0, 0, 0]] * 2, alive=[True, True],
                       box=BoxTruth(left=5, right=3, progress=4, misalignment=2)))
    line = obs.status_line()
    assert "box 4.0" in line and "misalignment 2.0" in line and "observed" not in line
    assert "observed 0.0%" in RunObserver(SCN).status_line()
