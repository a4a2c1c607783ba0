"""The seed's box-pushing claims (section 3.1.4) as functions over a run's broadcasts (dicts, as in
trace.rec), its truths (dicts) and box score.

Both the in-process runs (deploy.sim.simulate, converted with ``sim_broadcasts``/``sim_truths``)
and the multi-process runs (``up_run``: DIR/trace.rec, DIR/report.json's "box") go through the same
checks. Each returns the measured figures, for the report. Each check also has the negation the
ablation twin must show (``*_ablation``): a check that passes whatever the learning does is a defect."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCEN = REPO / "deploy" / "scenarios"


_FIELDS = ("robot", "tick", "time", "task", "behaviour", "body", "incarnation", "impatience", "motivation", "task_times",
           "category")


def sim_broadcasts(run) -> list[dict]:
    """The in-process run's broadcasts in the shape trace.rec holds them."""
    out = []
    for acts in run.activities:
        for a in acts:
            d = {f: getattr(a, f) for f in _FIELDS}
            d["completed"] = [{"task": c.task, "started": c.started, "finished": c.finished} for c in a.completed]
            out.append(d)
    return out


def sim_truths(run) -> list[dict]:
    return [{"tick": t.tick, "alive": list(t.alive), "robot_ids": list(t.robot_ids),
             "box": {"ends": dict(t.box.ends), "pushing": dict(t.box.pushing)}} for t in run.truths]


def up_run(scenario: str | Path, out: Path, timeout: float = 180.0) -> tuple[list[dict], dict, list[dict]]:
    """`swarm up SCENARIO --out DIR` as a subprocess; (broadcasts, report, truths)."""
    from monitor import read_records

    path = scenario if isinstance(scenario, Path) else SCEN / f"{scenario}.toml"
    proc = subprocess.run([sys.executable, "-m", "deploy.cli", "up", str(path), "--out", str(out), "--no-progress"],
                          cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    recs = list(read_records(out / "trace.rec"))
    acts = [r["m"] for r in recs if r["rec"] == "activity"]
    acts.sort(key=lambda a: (a["tick"], a["robot"]))
    truths = sorted((r["m"] for r in recs if r["rec"] == "truth"), key=lambda t: t["tick"])
    return acts, report, truths


def broadcasts(acts, robot):
    return [a for a in acts if a["robot"] == robot]


def completions(acts, robot):
    return [(c["task"], c["started"], c["finished"]) for a in broadcasts(acts, robot) for c in a["completed"]]


def fault_time(s, kind, target=None) -> float:
    return next(f for f in s.faults if f["kind"] == kind and (target is None or f["target"] == target))["at"] * s.tick_seconds


# --- Experiment 1 ---------------------------------------------------------------------------------

def expected_takeover(s, heard: float, delta_slow: float, delta_fast: float) -> float:
    """When BLUE's push_left crosses theta (seed 3.1.3): reset to 0 at the step it hears GREEN start
    (`heard`), delta_slow for phi = theta / delta_slow seconds from then (the first step accrues
    nothing), then delta_fast. Ticks are tick_seconds apart."""
    theta, dt = s.alliance["theta"], s.tick_seconds
    phi = theta / delta_slow
    m, t = 0.0, heard
    while m < theta - 1e-9:
        t += dt
        m += (delta_slow if t - heard < phi - 1e-9 else delta_fast) * dt
    return t


def experiment_1_pause(s, acts) -> dict:
    """GREEN dies during a push of the left end that BLUE heard it start; BLUE's pause to its
    activation of push_left (seen as the start of its first takeover trial)."""
    kill = fault_time(s, "kill", "GREEN")
    green = [a for a in broadcasts(acts, "GREEN") if a["time"] < kill]
    assert green[-1]["task"] == "push_left", "GREEN's last broadcast before the kill must name push_left"
    first = len(green) - 1  # the first broadcast of that episode (a run naming push_left)
    while first > 0 and green[first - 1]["task"] == "push_left":
        first -= 1
    heard = green[first]["time"] + s.tick_seconds  # delivered one tick later
    takeover = [(st, f) for task, st, f in completions(acts, "BLUE") if task == "push_left" and st > kill - 10]
    assert takeover, "BLUE never pushed GREEN's end"
    activated = takeover[0][0]
    return {"kill": kill, "heard_green_start": heard, "blue_activated_push_left": activated,
            "pause_after_heard": activated - heard, "pause_after_kill": activated - kill}


def check_experiment_1(s, acts, box, delta_slow: float | None = None, with_return: bool = True) -> dict:
    """The seed's Experiment 1: BLUE's pause before acquiring the far end is set by
    delta_slow(BLUE, GREEN) (`delta_slow`, default: theta / BLUE's learned task_time(GREEN, push_left)
    as broadcast); alone, BLUE pushes both ends; GREEN back, BLUE returns to its end."""
    al, ts = s.alliance, s.tick_seconds
    kill = fault_time(s, "kill", "GREEN")
    back = kill + next(f for f in s.faults if f["kind"] == "kill")["duration"] * ts
    p = experiment_1_pause(s, acts)
    before = [a for a in broadcasts(acts, "BLUE") if a["time"] <= p["heard_green_start"]][-1]
    if delta_slow is None:
        tt = before["task_times"]["GREEN:push_left"] if al.get("learn_teammates", True) else al["initial_task_time"]
        delta_slow = al["theta"] / tt
    during = [a for a in broadcasts(acts, "BLUE") if p["heard_green_start"] < a["time"] < p["blue_activated_push_left"]]
    assert during, "no BLUE broadcast while it waited"
    # the rate BLUE broadcast while GREEN's attempt was younger than phi is delta_slow
    assert abs(during[0]["impatience"]["push_left"] - delta_slow) < 1e-9, (during[0]["impatience"], delta_slow)
    # delta_fast after phi: the rate BLUE broadcast in category 2 once the window closed (if it did before the crossing)
    late = [a["impatience"]["push_left"] for a in during if a["time"] - p["heard_green_start"] >= al["theta"] / delta_slow]
    delta_fast = late[0] if late else delta_slow
    expected = expected_takeover(s, p["heard_green_start"], delta_slow, delta_fast)
    assert abs(p["blue_activated_push_left"] - expected) <= ts / 2 + 1e-9, (p["blue_activated_push_left"], expected)
    blue = completions(acts, "BLUE")
    alone = [task for task, _, f in blue if kill < f < back]
    assert alone.count("push_left") >= 3 and alone.count("push_right") >= 3, alone
    assert box["ticks_over_misalignment_limit"] == 0
    fig = dict(p, delta_slow=delta_slow, expected_activation=expected, pushes_alone=len(alone))
    if not with_return:
        return fig
    # GREEN back: BLUE returns to its end within `settle` s and the two alternate
    settle = 2 * al["tau"] + al["boredom_threshold"]
    later_blue = [(task, f) for task, _, f in blue if f > back - 20]
    returned = min(f for task, f in later_blue if task == "push_right"
                   and all(t == "push_right" for t, g in later_blue if g >= f))
    assert returned - back <= settle, (returned - back, settle)
    order = [task for _, task in sorted((f, task) for rid in ("BLUE", "GREEN") for task, _, f in completions(acts, rid)
                                        if f >= max(returned, back))]
    assert len(order) >= 6 and all(a != b for a, b in zip(order, order[1:])), order
    return dict(fig, return_after_restart=returned - back, alternating_pushes_after=len(order))


# --- Experiment 2 ---------------------------------------------------------------------------------

def genghis_pushes(truths) -> list[tuple[int, int]]:
    """(first tick, last tick) of each push GENGHIS makes, from the world's truth."""
    out, start = [], None
    for t in truths:
        on = t["box"].get("pushing", {}).get("GENGHIS") == "left"
        if on and start is None:
            start = t["tick"]
        if not on and start is not None:
            out.append((start, t["tick"]))
            start = None
    return out


def experiment_2_figures(s, acts, box, truths) -> dict:
    join = fault_time(s, "join", "GENGHIS")
    kill = fault_time(s, "kill", "BLUE")
    ts = s.tick_seconds
    pushes = genghis_pushes(truths)
    ends = {t["tick"]: t["box"]["ends"].get("BLUE") for t in truths}
    # BLUE leaves the right end for the left (acquires GENGHIS's end) while GENGHIS pushes
    takeovers = 0
    for a, b in pushes:
        if any(ends.get(k - 1) == "right" and ends.get(k) == "none" for k in range(a, b + 1)):
            takeovers += 1
    blue_left_pushes = [p for p in box["pushes"] if p["robot"] == "BLUE" and p["end"] == "left"
                        and join / ts <= p["tick_end"] <= kill / ts]
    while_genghis = [p for p in blue_left_pushes if any(a <= p["tick_end"] and p["tick_start"] is not None
                                                        and p["tick_start"] <= b for a, b in pushes)]
    right = sorted(f for task, _, f in completions(acts, "BLUE") if task == "push_right")
    before = [f for f in right if 30.0 < f <= fault_time(s, "kill", "GREEN")]
    after = [f for f in right if join + 20.0 < f <= kill]
    return {"genghis_pushes": len(pushes), "blue_takeovers_while_genghis_pushes": takeovers,
            "blue_left_pushes_with_genghis": len(blue_left_pushes), "blue_left_pushes_while_genghis_pushes": len(while_genghis),
            "blue_push_rate_with_green": (len(before) - 1) / (before[-1] - before[0]),
            "blue_push_rate_with_genghis": (len(after) - 1) / (after[-1] - after[0]) if len(after) > 1 else 0.0,
            "ticks_over_misalignment_limit": box["ticks_over_misalignment_limit"], "max_misalignment": box["max_misalignment"]}


def check_experiment_2(s, acts, box, truths) -> dict:
    """The seed's Experiment 2: BLUE learns GENGHIS's task time, so delta_slow(BLUE, GENGHIS) differs
    from delta_slow(BLUE, GREEN); BLUE pushes less often, never takes over GENGHIS's end while it
    pushes, the box stays aligned; BLUE dies and GENGHIS goes home."""
    al, ts = s.alliance, s.tick_seconds
    fig = experiment_2_figures(s, acts, box, truths)
    kill = fault_time(s, "kill", "BLUE")
    tt = [a["task_times"] for a in broadcasts(acts, "BLUE") if a["time"] < kill][-1]
    assert "GENGHIS:push_left" in tt, "BLUE learned no task time of GENGHIS"
    genghis_time, green_time = tt["GENGHIS:push_left"], tt["GREEN:push_left"]
    assert abs(genghis_time - s.bodies["genghis"]["push_duration"]) <= 0.1 * s.bodies["genghis"]["push_duration"]
    assert abs(green_time - s.bodies["r2"]["push_duration"]) <= 0.1 * s.bodies["r2"]["push_duration"]
    # BLUE holds two values: delta_slow toward GENGHIS is theta / GENGHIS's learned time, as broadcast
    slow = [a["impatience"]["push_left"] for a in broadcasts(acts, "BLUE") if a["task"] == "" and a["time"] < kill
            and fault_time(s, "join", "GENGHIS") + 40 < a["time"] and 0 < a["impatience"]["push_left"] < al["theta"] / genghis_time + 1e-9]
    assert slow and abs(slow[0] - al["theta"] / genghis_time) < 1e-9, slow[:3]
    assert fig["genghis_pushes"] >= 4
    assert fig["blue_takeovers_while_genghis_pushes"] == 0 and fig["blue_left_pushes_with_genghis"] == 0, fig
    assert fig["blue_push_rate_with_genghis"] < fig["blue_push_rate_with_green"], fig
    assert box["ticks_over_misalignment_limit"] == 0 and box["max_misalignment"] < s.world["box_misalignment_limit"]
    # BLUE dies: GENGHIS goes home within tau + theta/delta_fast (+ its 1/rho broadcast cadence)
    last_blue = max(a["time"] for a in broadcasts(acts, "BLUE"))
    home = [a for a in broadcasts(acts, "GENGHIS") if a["behaviour"] == "go_home"]
    assert home and home[0]["body"] == "genghis"
    upper = last_blue + al["tau"] + al["theta"] / home[0]["impatience"]["go_home"] + 1 / al["rho"] + 2 * ts
    assert last_blue + al["tau"] <= home[0]["time"] <= upper
    return dict(fig, delta_slow_genghis=al["theta"] / genghis_time, delta_slow_green=al["theta"] / green_time,
                go_home_after_blue_silent=home[0]["time"] - last_blue)


def check_experiment_2_ablation(s, acts, box, truths) -> dict:
    """Without learned teammates' times the seed's behaviour must go: BLUE takes over GENGHIS's end
    while GENGHIS pushes, or the box goes out of alignment."""
    fig = experiment_2_figures(s, acts, box, truths)
    assert fig["blue_takeovers_while_genghis_pushes"] > 0 or fig["ticks_over_misalignment_limit"] > 0, fig
    return fig


def check_learning(s, acts) -> dict:
    """Active learning: every robot's learned task_time of every (robot, push task it can do) is the
    seed's statistic (mean + one population std of the last mu trials) of that robot's trials as its
    completion broadcasts report them, each learned from at least one trial (not the prior); and
    each trial is that body's push, plus the travel when it acquired the far end."""
    specs = {r.id: r for r in s.robots}
    mu, dt = s.alliance["mu"], s.tick_seconds
    can = {rid: ([f"push_{e}" for e in ("left", "right")] if sp.body_params["can_switch_ends"] else [f"push_{sp.box_end}"])
           for rid, sp in specs.items()}
    worst = 0.0
    for k, tasks in can.items():
        body = specs[k].body_params
        for task, st, f in completions(acts, k):
            d = f - st
            assert abs(d - body["push_duration"]) <= 2 * dt + 1e-9 or \
                abs(d - body["push_duration"] - body["travel_time"]) <= 2 * dt + 1e-9, (k, task, d)
    for i, spec in specs.items():
        final_b = broadcasts(acts, i)[-1]
        final = final_b["task_times"]
        for k, tasks in can.items():
            for task in tasks:
                if task not in can[i]:
                    continue  # i's monitors keep only the tasks i can do itself
                heard_by = final_b["time"] - (0 if k == i else dt)  # a teammate's completion arrives a tick later
                trials = [f - st for t, st, f in completions(acts, k) if t == task and f <= heard_by + 1e-9]
                assert trials, f"{k} never completed {task}"
                last = trials[-mu:]
                mean = sum(last) / len(last)
                want = mean + math.sqrt(sum((x - mean) ** 2 for x in last) / len(last))
                err = abs(final[f"{k}:{task}"] - want)
                assert err <= 1e-6, (i, k, task, final[f"{k}:{task}"], want)
                worst = max(worst, err)
    return {"worst_abs_error": worst}
