"""The spin controller in a real swarm, broken on purpose: a robot killed, the team
partitioned; the `swarm` fixture comes from alliance-swarm's pytest plugin."""

from pathlib import Path

import pytest

SCENARIO = Path(__file__).resolve().parents[1] / "spin.toml"
TAU = 3.0  # alliance.tau (default): a teammate silent this long is presumed dead

KILL = {"at": 80, "kind": "kill", "target": "s2"}
PARTITION = {"at": 150, "kind": "partition", "duration": 60,
             "params": {"groups": [["s0", "s1", "s2"], ["s3", "s4", "s5"]]}}


def test_spin_survives_a_kill_and_a_partition(swarm):
    run = swarm.up(SCENARIO, faults=[KILL, PARTITION], seed=3, ticks=260)
    assert run.report.outcome == "ok", run.report.problems
    assert "controller spin" in run.log("robot/s0")  # our plugin ran in the robot process
    # the teammates noticed the dead robot within tau (+ one broadcast period of 1/rho = 1 s)
    (detected,) = run.trace.assert_every_kill_detected(within_s=TAU + 1.0)
    assert detected.robot == "s2"
    run.trace.assert_no_body_driven_after_death()
    # across the partition each side presumed the other dead (not a fault detection: the
    # partition is not a kill), and after the heal everyone hears everyone again
    split = [a for a in run.trace.activities
             if a["robot"] == "s0" and PARTITION["at"] + 40 <= a["tick"] < PARTITION["at"] + PARTITION["duration"]]
    assert split and all(not {"s3", "s4", "s5"} & set(a["robots_present"]) for a in split)
    last = {}
    for a in run.trace.activities:
        last[a["robot"]] = a
    for rid in ("s0", "s1", "s3", "s4", "s5"):
        assert set(last[rid]["robots_present"]) == {"s0", "s1", "s3", "s4", "s5"} - {rid}, rid
    before, after = run.trace.observed_before_after(KILL["at"], 60)
    assert 0.0 <= after <= 1.0 and 0.0 <= before <= 1.0
    assert run.trace.observed_fraction() == pytest.approx(run.report.cmommt.observed_fraction)


def test_the_in_process_sim_is_the_same_run(swarm):
    """No faults: `swarm sim` and a lockstep `swarm up` give the same score (the lockstep contract)."""
    sim = swarm.sim(SCENARIO, seed=3, ticks=120)
    up = swarm.up(SCENARIO, seed=3, ticks=120)
    assert up.report.cmommt.observed_fraction == pytest.approx(sim.report.cmommt.observed_fraction)
