"""Issue 8's claims as functions over a run's broadcasts (dicts, as in trace.rec) and box score.

Both the in-process runs (deploy.sim.simulate, converted with ``sim_broadcasts``) and the
multi-process runs (``up_broadcasts`` of DIR/trace.rec, DIR/report.json's "box") go through
the same checks. Each returns the measured figures, for the report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCEN = REPO / "deploy" / "scenarios"


_FIELDS = ("robot", "tick", "time", "task", "behaviour", "body", "incarnation", "impatience", "motivation", "task_times")


def sim_broadcasts(run) -> list[dict]:
    """The in-process run's broadcasts in the shape trace.rec holds them."""
    out = []
    for acts in run.activities:
        for a in acts:
            d = {f: getattr(a, f) for f in _FIELDS}
            d["completed"] = [{"task": c.task, "started": c.started, "finished": c.finished} for c in a.completed]
            out.append(d)
    return out


def up_run(scenario: str, out: Path, timeout: float = 120.0) -> tuple[list[dict], dict]:
    """`swarm up SCENARIO --out DIR` as a subprocess; (broadcasts, report)."""
    from monitor import read_records

    proc = subprocess.run([sys.executable, "-m", "deploy.cli", "up", str(SCEN / f"{scenario}.toml"), "--out", str(out),
                           "--no-progress"], cwd=REPO, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    acts = [r["m"] for r in read_records(out / "trace.rec") if r["rec"] == "activity"]
    acts.sort(key=lambda a: (a["tick"], a["robot"]))
    return acts, report


def broadcasts(acts, robot):
    return [a for a in acts if a["robot"] == robot]


def completions(acts, robot):
    return [(c["task"], c["started"], c["finished"]) for a in broadcasts(acts, robot) for c in a["completed"]]


def check_experiment_1(s, acts, box) -> dict:
    al, ts = s.alliance, s.tick_seconds
    kill_fault = next(f for f in s.faults if f["kind"] == "kill")
    kill, back = kill_fault["at"] * ts, (kill_fault["at"] + kill_fault["duration"]) * ts
    travel, push = s.bodies["r2"]["travel_time"], s.bodies["r2"]["push_duration"]
    last_green = max(a["time"] for a in broadcasts(acts, "GREEN") if a["time"] < kill)
    blue = completions(acts, "BLUE")
    last_left = max(f for task, _, f in completions(acts, "GREEN") if f < kill)
    # push_left is applicable for BLUE once the right end was pushed after GREEN's last left push
    feedback_from = min(f for task, _, f in blue if task == "push_right" and f >= last_left)
    takeover = [(st, f) for task, st, f in blue if task == "push_left" and kill < f < back]
    assert takeover, "BLUE never pushed GREEN's end"
    push_start = takeover[0][0]
    assert abs(takeover[0][1] - push_start - push) < ts / 2  # the trial is the push itself
    rate = next(a["impatience"]["push_left"] for a in broadcasts(acts, "BLUE") if a["behaviour"] == "push_left" and a["time"] > kill)
    lower = last_green + al["tau"]
    upper = max(last_green + al["tau"], feedback_from) + al["theta"] / rate + travel + 3 * ts
    assert lower <= push_start <= upper, (lower, push_start, upper)
    # alone, BLUE keeps the box moving (both ends) and aligned
    alone = [task for task, _, f in blue if kill < f < back]
    assert alone.count("push_left") >= 3 and alone.count("push_right") >= 3
    assert box["ticks_over_misalignment_limit"] == 0
    # GREEN back: BLUE returns to its end within `settle` s and the two alternate
    settle = 2 * al["tau"]
    later_blue = [(task, f) for task, _, f in blue if f > back]
    returned = min(f for task, f in later_blue if task == "push_right"
                   and all(t == "push_right" for t, g in later_blue if g >= f))
    assert returned - back <= settle, (returned - back, settle)
    order = [task for _, task in sorted((f, task) for rid in ("BLUE", "GREEN") for task, _, f in completions(acts, rid)
                                        if f >= returned)]
    assert len(order) >= 6 and all(a != b for a, b in zip(order, order[1:])), order
    return {"takeover_push_start_after_kill": push_start - kill, "takeover_lower": lower - kill,
            "takeover_upper": upper - kill, "return_after_restart": returned - back, "return_bound": settle,
            "alternating_pushes_after": len(order)}


def check_experiment_2(s, acts, box) -> dict:
    al, ts = s.alliance, s.tick_seconds
    swap = next(f for f in s.faults if f["kind"] == "replace")["at"] * ts
    kill = next(f for f in s.faults if f["kind"] == "kill")["at"] * ts
    blue = completions(acts, "BLUE")
    before = [f for task, _, f in blue if task == "push_right" and 20.0 < f <= swap]
    after = [f for task, _, f in blue if task == "push_right" and swap + 20.0 < f <= kill]
    rate_before = (len(before) - 1) / (before[-1] - before[0])
    rate_after = (len(after) - 1) / (after[-1] - after[0])
    # the bound from the learned task times: each BLUE push now waits for GENGHIS's push
    tt = [a["task_times"] for a in broadcasts(acts, "BLUE") if a["time"] < kill][-1]
    assert abs(tt["GREEN:push_left"] - s.bodies["genghis"]["push_duration"]) <= 0.1 * s.bodies["genghis"]["push_duration"]
    bound = 1.0 / (tt["GREEN:push_left"] + tt["BLUE:push_right"])
    assert rate_after < rate_before
    assert rate_after <= bound + 1e-6, (rate_after, bound)
    assert box["ticks_over_misalignment_limit"] == 0
    assert box["max_misalignment"] < s.world["box_misalignment_limit"]
    # BLUE never takes over GENGHIS's end while GENGHIS pushes
    assert not [f for task, _, f in blue if task == "push_left" and f > swap]
    assert not [a for a in broadcasts(acts, "BLUE") if a["behaviour"] == "push_left" and a["time"] > swap]
    # BLUE dies: GENGHIS goes home within tau + theta/delta_fast (+ its 1/rho broadcast cadence)
    last_blue = max(a["time"] for a in broadcasts(acts, "BLUE"))
    home = [a for a in broadcasts(acts, "GREEN") if a["behaviour"] == "go_home"]
    assert home and home[0]["body"] == "genghis"
    upper = last_blue + al["tau"] + al["theta"] / home[0]["impatience"]["go_home"] + 1 / al["rho"] + 2 * ts
    assert last_blue + al["tau"] <= home[0]["time"] <= upper
    return {"blue_push_rate_before": rate_before, "blue_push_rate_after": rate_after, "rate_after_bound": bound,
            "max_misalignment": box["max_misalignment"], "go_home_after_blue_silent": home[0]["time"] - last_blue,
            "go_home_bound": upper - last_blue}


def check_learning(s, acts) -> dict:
    """Every robot's learned task_time of every (robot, push task it can do) within 10 percent
    of that body's push duration, each learned from at least one trial (not the prior)."""
    specs = {r.id: r for r in s.robots}
    can = {rid: ([f"push_{e}" for e in ("left", "right")] if sp.body_params["can_switch_ends"] else [f"push_{sp.box_end}"])
           for rid, sp in specs.items()}
    done = {(a["robot"], c["task"]) for a in acts for c in a["completed"]}
    worst = 0.0
    for i, spec in specs.items():
        final = broadcasts(acts, i)[-1]["task_times"]
        for k, tasks in can.items():
            for task in tasks:
                if task not in can[i]:
                    continue  # i's monitors keep only the tasks i can do itself
                assert (k, task) in done, f"{k} never completed {task}"
                truth = specs[k].body_params["push_duration"]
                err = abs(final[f"{k}:{task}"] - truth) / truth
                assert err <= 0.10, (i, k, task, final[f"{k}:{task}"], truth)
                worst = max(worst, err)
    return {"worst_relative_error": worst}
