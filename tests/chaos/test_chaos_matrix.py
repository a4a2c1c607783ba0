"""The fault matrix: one real-process `swarm up` (lockstep) per fault kind, asserting on
report.json and the trace, and gathering figures (detection latency, suspicions, score
before and after the fault). Set SWARM_MATRIX_OUT=FILE to write the figures as JSON.

kill, monitor-kill and world-kill have their own tests in tests/deploy (test_deploy_up_faults,
test_deploy_up_resume); here: stop (SIGTERM), pause shorter and longer than tau, restart,
replace, partition and heal, loss with bursts, latency, degrade. Base: 5 robots, tau 1.5 s,
rho 2/s, 160 ticks of 0.1 s; every fault at tick 60. `make test` runs the pause longer
than tau and the partition; `make chaos` (SWARM_CHAOS=long) runs them all.
"""

from __future__ import annotations

import json
import os

import pytest

from monitor import read_records
from tests.chaos.replay_tools import ROBOTS, run_up, scenario_raw
from tests.helpers import stopping_bus_stats

pytestmark = pytest.mark.integration
long_only = pytest.mark.skipif(os.environ.get("SWARM_CHAOS") != "long", reason="make chaos runs it (SWARM_CHAOS=long)")

AT = 60
TICKS = 160
TAU, RHO = 1.5, 2.0
BOUND = TAU + 1.0 / RHO
FIGURES: dict[str, dict] = {}


@pytest.fixture(scope="module", autouse=True)
def _write_figures():
    yield
    out = os.environ.get("SWARM_MATRIX_OUT")
    if out:
        with open(out, "w") as f:
            json.dump(FIGURES, f, indent=2, sort_keys=True)


def run(tmp_path, name: str, faults: list[dict]) -> tuple[dict, list[dict]]:
    code, text = run_up(scenario_raw(faults, TICKS), tmp_path)
    assert code == 0, text[-3000:]
    rep = json.loads((tmp_path / "up" / "report.json").read_text())
    recs = read_records(tmp_path / "up" / "trace.rec")
    assert rep["world"]["deadline_misses"] == 0, rep["world"]
    assert rep["cmommt"]["ticks"] == TICKS
    truths = [r["m"] for r in recs if r.get("rec") == "truth"]
    seen = [sum(1 for j in range(len(t["targets"])) if any(j in t["observing"][i] for i in range(len(t["alive"])) if t["alive"][i]))
            for t in sorted(truths, key=lambda t: t["tick"])]
    s = rep["suspicions"]
    FIGURES[name] = {"faults": [(f["tick"], f["kind"], f["target"]) for f in rep["faults"]],
                     "A": rep["cmommt"]["A"], "A_before": round(sum(seen[:AT]) / AT, 3),
                     "A_after": round(sum(seen[AT:]) / (TICKS - AT), 3), "suspicions_true": s["true"],
                     "suspicions_false": s["false"], "detection_latency_s": s["detection_latency_s"],
                     "detections": [(d["robot"], d["detected_by"], d["latency_seconds"]) for d in rep["detections"]]}
    return rep, recs


def bus_stats(tmp_path, robot: str) -> dict:
    """The bus counters a robot logs as it stops (its last incarnation's)."""
    return stopping_bus_stats(tmp_path / "up" / "logs", f"robot-{robot}")


def down_detected_by_all(rep: dict, robot: str, others: list[str]) -> None:
    s = rep["suspicions"]
    got = {o for o, row in s["true_by_pair"].items() if robot in row}
    assert got == set(others), s
    assert s["detection_latency_s"]["max"] <= BOUND + 1e-9, s


@long_only
def test_stop_is_a_sigterm_the_robot_exits_cleanly_and_is_detected(tmp_path):
    rep, recs = run(tmp_path, "stop", [{"at": AT, "kind": "stop", "target": "r1"}])
    exits = rep["processes"]["robot/r1"]["exits"]
    assert exits and exits[-1]["returncode"] == 0 and exits[-1]["reason"] == "stop requested", exits
    down_detected_by_all(rep, "r1", [r for r in ROBOTS if r != "r1"])
    assert rep["suspicions"]["false"] == 0


@long_only
def test_pause_shorter_than_tau_goes_unnoticed(tmp_path):
    rep, recs = run(tmp_path, "pause-short", [{"at": AT, "kind": "pause", "target": "r2", "duration": 5}])
    assert [f["kind"] for f in rep["faults"]] == ["pause", "resume"]
    assert rep["suspicions"]["true"] == 0 and rep["suspicions"]["false"] == 0, rep["suspicions"]
    assert rep["broadcasts"]["r2"]["last_tick"] >= TICKS - 1 - 5  # it carried on after the resume


@pytest.mark.slow
def test_pause_longer_than_tau_is_detected_and_the_robot_is_back_after_the_resume(tmp_path):
    rep, recs = run(tmp_path, "pause-long", [{"at": AT, "kind": "pause", "target": "r2", "duration": 40}])
    down_detected_by_all(rep, "r2", [r for r in ROBOTS if r != "r2"])
    assert rep["suspicions"]["false"] == 0, rep["suspicions"]
    for r in ROBOTS:  # at the end everyone lists r2 again
        if r != "r2":
            assert "r2" in rep["broadcasts"][r]["robots_present"], (r, rep["broadcasts"][r])


@long_only
def test_restart_of_a_running_robot_swaps_the_process_within_the_barrier(tmp_path):
    rep, recs = run(tmp_path, "restart", [{"at": AT, "kind": "restart", "target": "r3"}])
    assert rep["broadcasts"]["r3"]["incarnations"] == [0, 1]
    assert rep["suspicions"]["true"] == 0 and rep["suspicions"]["false"] == 0, rep["suspicions"]
    alive = [r for r in recs if r.get("rec") == "alive" and r.get("process") == "robot/r3"]
    # robots exit on the end clock (issue 18), so the last token loss is the end of the run's
    end = [a for a in alive if a["tick"] >= TICKS - 1]
    assert [a["alive"] for a in end] == [False], end
    during = [a["alive"] for a in alive if a["tick"] < TICKS - 1]
    assert during[-2:] == [False, True], alive


@long_only
def test_replace_runs_the_new_controller_under_the_same_id(tmp_path):
    rep, recs = run(tmp_path, "replace", [{"at": AT, "kind": "replace", "target": "r3", "params": {"controller": "random"}}])
    assert rep["broadcasts"]["r3"]["incarnations"] == [0, 1]
    log = (tmp_path / "up" / "logs" / "robot-r3.log").read_text()
    assert "--controller random" in log and "controller random" in log


@pytest.mark.slow
def test_partition_cuts_the_groups_apart_and_heal_joins_them(tmp_path):
    groups = [["r0", "r1"], ["r2", "r3", "r4"]]
    rep, recs = run(tmp_path, "partition", [{"at": AT, "kind": "partition", "duration": 40, "params": {"groups": groups}}])
    s = rep["suspicions"]
    cross = sum(n for o, row in s["false_by_pair"].items() for t, n in row.items()
                if (o in groups[0]) != (t in groups[0]))
    inside = s["false"] - cross
    assert cross == 2 * 3 * 2 and inside == 0, s  # every pair across the cut, each way, once
    for r in ROBOTS:  # healed: everyone lists everyone at the end
        assert sorted(rep["broadcasts"][r]["robots_present"]) == [x for x in ROBOTS if x != r], rep["broadcasts"][r]


@long_only
def test_loss_with_bursts_drops_broadcasts_and_the_monitor_counts_the_false_suspicions(tmp_path):
    burst = {"p_enter": 0.2, "p_exit": 0.2, "loss_bad": 1.0, "loss_good": 0.0}
    rep, recs = run(tmp_path, "loss-burst", [{"at": AT, "kind": "loss", "target": ",".join(ROBOTS),
                                              "params": {"burst": burst, "dst": ROBOTS}}])
    dropped = [bus_stats(tmp_path, r)["by_kind"]["dropped"].get("activity", 0) for r in ROBOTS]
    assert all(n > 0 for n in dropped), dropped
    FIGURES["loss-burst"]["activity_dropped_per_robot"] = dropped
    assert rep["suspicions"]["true"] == 0
    events = [r for r in recs if r.get("rec") == "event" and r["m"].get("name") == "suspicion"]
    assert len(events) == rep["suspicions"]["false"] > 0
    assert all(e["m"]["tick"] >= AT for e in events)


@long_only
def test_latency_below_tau_delays_broadcasts_and_nobody_is_presumed_dead(tmp_path):
    rep, recs = run(tmp_path, "latency", [{"at": AT, "kind": "latency", "target": "r0", "duration": 60,
                                           "params": {"latency": 5, "jitter": 2, "dst": ROBOTS}}])
    assert rep["suspicions"]["false"] == 0 and rep["suspicions"]["true"] == 0, rep["suspicions"]
    delayed = [bus_stats(tmp_path, r)["delayed_by_impairment"] for r in ROBOTS if r != "r0"]
    assert all(n > 0 for n in delayed), delayed
    assert bus_stats(tmp_path, "r0")["dropped_by_impairment"] == 0


@long_only
def test_degrade_stuck_holds_the_body_and_restore_frees_it(tmp_path):
    rep, recs = run(tmp_path, "degrade", [{"at": AT, "kind": "degrade", "target": "r4", "duration": 30,
                                           "params": {"stuck": True}}])
    assert [f["kind"] for f in rep["faults"]] == ["degrade", "restore"]
    truths = {r["m"]["tick"]: r["m"] for r in recs if r.get("rec") == "truth"}
    i = truths[AT]["robot_ids"].index("r4")
    pos = lambda t: truths[t]["poses"][i][:2]
    assert all(pos(t) == pos(AT) for t in range(AT, AT + 30)), "a stuck body moved"
    assert any(pos(t) != pos(AT + 30) for t in range(AT + 31, TICKS)), "restored, it never moved again"
    events = [r["m"]["name"] for r in recs if r.get("rec") == "event"]
    assert "degraded" in events and "restored" in events
