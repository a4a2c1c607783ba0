"""Liveness: the suspicions the monitor counts, and the gossip detector against the seed's rule.

Ablation: at 30 percent loss on robot links the seed's tau rule presumes live teammates dead
many times a run; with alliance.liveness = "gossip" those false suspicions drop at least
tenfold; with either, a killed robot is still detected within tau + 1/rho.
"""

from __future__ import annotations

import json

import pytest

from deploy._simcmd import _seed_report
from deploy.sim import simulate
from monitor._suspicions import SuspicionTracker
from robot_agent.alliance._liveness import GossipLiveness
from swarm_bus import Activity, decode, encode, parse_scenario
from tests.chaos.replay_tools import run_up, up_truths

IDS = [f"r{i}" for i in range(10)]


def lossy(rule: str, loss: float = 0.3, ticks: int = 600, kill_at: int = 300, seed: int = 2):
    faults = [{"at": kill_at, "kind": "kill", "target": "r3"}]
    if loss:
        faults.insert(0, {"at": 1, "kind": "loss", "target": ",".join(IDS), "params": {"probability": loss, "dst": IDS}})
    return {"name": "liveness", "ticks": ticks, "seed": seed, "tick_seconds": 0.1,
            "robots": [{"name": "r", "count": 10}], "alliance": {"liveness": rule}, "faults": faults,
            "monitor": {"plots": False}}


def suspicions(raw: dict):
    sc = parse_scenario(raw)
    rep, obs = _seed_report(simulate(sc), sc, sc.seed)
    return rep["suspicions"], obs.suspicions.episodes, sc


@pytest.mark.slow
def test_gossip_cuts_false_suspicions_tenfold_and_still_detects_a_kill_within_tau_plus_a_period():
    tau_s, tau_eps, sc = suspicions(lossy("tau"))
    gos_s, gos_eps, _ = suspicions(lossy("gossip"))
    bound = sc.alliance["tau"] + 1.0 / sc.alliance["rho"]
    assert tau_s["false"] >= 20, tau_s  # the seed's rule: live teammates presumed dead, many times
    assert gos_s["false"] * 10 <= tau_s["false"], (gos_s["false"], tau_s["false"])
    for s, eps in ((tau_s, tau_eps), (gos_s, gos_eps)):
        detected = {e["observer"] for e in eps if e["true"] and e["teammate"] == "r3"}
        assert detected == set(IDS) - {"r3"}, s  # every live teammate noticed the kill
        assert s["detection_latency_s"]["max"] <= bound + 1e-9, s
    # without loss neither rule presumes anyone dead but the killed robot
    for rule in ("tau", "gossip"):
        s, _, _ = suspicions(lossy(rule, loss=0.0))
        assert s["false"] == 0 and s["true"] == 9, (rule, s)


def test_gossip_table_is_bounded_clamped_and_ignores_strangers():
    g = GossipLiveness("r0", ["r0", "r1", "r2"], 0.1)
    g.on_broadcast("r1", 10, [["r2", 8], ["r2", 50], ["zz", 9], ["r0", 10], "junk", ["r2"]] + [["r2", 1]] * 100)
    assert g.table() == [["r1", 10], ["r2", 10]]  # r2's news from the future clamped to the carrier's tick
    assert g.ignored == 2  # "zz", then the cap (one entry per robot of the team): the rest is not read
    assert len(g.table()) <= 2
    assert g.heard_time("r2", now=2.0, now_tick=20) == pytest.approx(1.0)
    assert g.heard_time("r9", 2.0, 20) == float("-inf")
    # the wire field round-trips and is typed
    a = Activity(robot="r0", tick=3, time=0.3, heard=[["r1", 2]])
    assert [list(x) for x in decode(encode(a, src="robot/r0", seq=1)).heard] == [["r1", 2]]


def test_tracker_true_false_and_a_restarted_observer_starts_afresh():
    t = SuspicionTracker(0.1)
    t.on_activity("r0", 0, 10, ["r1", "r2"])
    t.on_fault({"kind": "kill", "target": "r1", "tick": 12})
    t.on_activity("r0", 0, 40, ["r2"])  # r1 dropped while down: true, 28 ticks
    t.on_activity("r0", 0, 50, [])  # r2 dropped while live: false
    t.on_activity("r2", 0, 50, ["r0"])
    t.on_fault({"kind": "restart", "target": "r2", "tick": 55})
    t.on_activity("r2", 1, 56, [])  # a new incarnation knows nobody yet: no suspicion
    s = t.summary()
    assert (s["true"], s["false"]) == (1, 1)
    assert s["true_by_pair"] == {"r0": {"r1": 1}} and s["false_by_pair"] == {"r0": {"r2": 1}}
    assert s["detection_latency_s"] == {"p50": 2.8, "max": 2.8, "n": 1}


@pytest.mark.integration
@pytest.mark.slow
def test_up_reports_suspicions_and_records_each_in_the_trace(tmp_path):
    from monitor import read_records

    raw = lossy("tau", loss=0.4, ticks=200, kill_at=100)
    raw["robots"][0]["count"] = 5
    ids = IDS[:5]
    raw["faults"][0].update(target=",".join(ids), params={"probability": 0.4, "dst": ids})
    raw["alliance"].update(tau=1.0, rho=2.0)
    code, text = run_up(raw, tmp_path)
    assert code == 0, text[-2000:]
    rep = json.loads((tmp_path / "up" / "report.json").read_text())
    s = rep["suspicions"]
    assert s["true"] >= 1 and s["false"] >= 1, s
    events = [r["m"]["fields"] for r in read_records(tmp_path / "up" / "trace.rec")
              if r.get("rec") == "event" and r["m"].get("name") == "suspicion"]
    assert len(events) == s["true"] + s["false"]
    per_pair: dict = {}
    for e in events:
        if not e["true"]:
            per_pair.setdefault(e["observer"], {}).setdefault(e["teammate"], 0)
            per_pair[e["observer"]][e["teammate"]] += 1
    assert per_pair == s["false_by_pair"]
    assert up_truths(tmp_path / "up")  # the run is whole
