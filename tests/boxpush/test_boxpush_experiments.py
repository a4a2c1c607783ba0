"""Issue 8's claims, in-process (deploy.sim.simulate): Experiment 1 (failure) and 2 (heterogeneity)."""

from pathlib import Path

import pytest

import swarm_bus

SCEN = Path(__file__).resolve().parents[2] / "deploy" / "scenarios"


@pytest.fixture
def simulate():
    from deploy.sim import simulate as sim  # the real RobotBrain: a replace hands it the new body

    return sim


def completions(run, robot):
    return [(c.task, c.started, c.finished) for acts in run.activities for a in acts if a.robot == robot for c in a.completed]


def broadcasts(run, robot):
    return [a for acts in run.activities for a in acts if a.robot == robot]


def test_experiment_1_takeover_bound_and_return(simulate):
    s = swarm_bus.load_scenario(SCEN / "boxpush-failure.toml")
    run = simulate(s)
    al, ts = s.alliance, s.tick_seconds
    kill, back = 800 * ts, 1800 * ts
    travel, push = s.bodies["r2"]["travel_time"], s.bodies["r2"]["push_duration"]
    last_green = max(a.time for a in broadcasts(run, "GREEN") if a.time < kill)
    blue = completions(run, "BLUE")
    last_left = max(f for task, _, f in completions(run, "GREEN") if f < kill)
    # push_left becomes applicable for BLUE once the right end is pushed after GREEN's last left push
    feedback_from = min(f for task, _, f in blue if task == "push_right" and f >= last_left)
    takeover = [(st, f) for task, st, f in blue if task == "push_left" and kill < f < back]
    assert takeover, "BLUE never pushed GREEN's end"
    started, finished = takeover[0]
    push_start = finished - push
    rate = next(a.impatience["push_left"] for a in broadcasts(run, "BLUE") if a.behaviour == "push_left" and a.time > kill)
    assert push_start >= last_green + al["tau"]
    bound = max(last_green + al["tau"], feedback_from) + al["theta"] / rate + travel + 3 * ts
    assert push_start <= bound, (push_start, bound)
    # BLUE keeps the box moving, pushing both ends, and the box stays aligned
    alone = [task for task, _, f in blue if kill < f < back]
    assert alone.count("push_left") >= 3 and alone.count("push_right") >= 3
    assert run.score["ticks_over_misalignment_limit"] == 0
    # GREEN back: within 40 s BLUE only pushes the right end, and the two alternate
    settle = back + 40.0
    assert [task for task, _, f in blue if f > settle] and all(task == "push_right" for task, _, f in blue if f > settle)
    ends = [task for rid in ("BLUE", "GREEN") for task, _, f in completions(run, rid) if f > settle]
    order = [task for _, task in sorted((f, task) for rid in ("BLUE", "GREEN") for task, _, f in completions(run, rid) if f > settle)]
    assert len(ends) >= 6 and all(a != b for a, b in zip(order, order[1:]))


def test_experiment_2_heterogeneity_rate_alignment_no_takeover_go_home(simulate):
    s = swarm_bus.load_scenario(SCEN / "boxpush-heterogeneity.toml")
    run = simulate(s)
    al, ts = s.alliance, s.tick_seconds
    swap, kill = 800 * ts, 2000 * ts
    blue = completions(run, "BLUE")
    before = [f for task, _, f in blue if task == "push_right" and 20.0 < f <= swap]
    after = [f for task, _, f in blue if task == "push_right" and swap + 20.0 < f <= kill]
    rate_before = (len(before) - 1) / (before[-1] - before[0])
    rate_after = (len(after) - 1) / (after[-1] - after[0])
    # Bound from the learned task times: each BLUE push now waits at least for GENGHIS's push.
    tt = [a.task_times for a in broadcasts(run, "BLUE") if a.time < kill][-1]
    assert tt["GREEN:push_left"] >= 0.9 * s.bodies["genghis"]["push_duration"]
    assert rate_after < rate_before
    assert rate_after <= 1.0 / (tt["GREEN:push_left"] + tt["BLUE:push_right"]) + 1e-6
    # misalignment under the limit; BLUE never takes GENGHIS's end
    assert run.score["ticks_over_misalignment_limit"] == 0
    assert run.score["max_misalignment"] < s.world["box_misalignment_limit"]
    assert not [f for task, _, f in blue if task == "push_left" and f > swap]
    assert not [a for a in broadcasts(run, "BLUE") if a.behaviour == "push_left" and a.time > swap]
    # BLUE dies: GENGHIS goes home within tau + theta/delta_fast (+ its 1/rho broadcast cadence)
    last_blue = max(a.time for a in broadcasts(run, "BLUE"))
    home = [a for a in broadcasts(run, "GREEN") if a.behaviour == "go_home"]
    assert home and home[0].body == "genghis"
    assert home[0].time >= last_blue + al["tau"]
    assert home[0].time <= last_blue + al["tau"] + al["theta"] / home[0].impatience["go_home"] + 1 / al["rho"] + 2 * ts
