"""The real proof: a lockstep `swarm up` with a run-time loss rule on robot-to-robot links and
a robot killed and restarted after it equals the in-process `deploy.sim.simulate` (same
cmommt.A, same truth poses tick by tick). Before the restart fixes the restarted robot
heard every broadcast (no rule), and its broadcasts were not waited for (seqs restarted at 1
below what teammates had seen), so the runs parted after the restart."""

from __future__ import annotations

import json

import pytest

from tests.helpers import run_swarm_up

SCENARIO = """
name = "restart-lockstep"
ticks = 400
seed = 3
mode = "lockstep"
tick_seconds = 0.1
[world]
# small and crowded: teammates meet, so what the restarted robot hears moves it (in deploy.sim,
# r2 deaf to the loss rule parts from the real run at tick 252 and scores another A)
arena_radius = 1500.0
targets = 6
[[robots]]
name = "r"
count = 4
controller = "a-cmommt"
[[faults]]
at = 100
kind = "loss"
target = "r0,r1,r2,r3"
params = { probability = 0.3, dst = ["r0", "r1", "r2", "r3"] }
[[faults]]
at = 150
kind = "kill"
target = "r2"
[[faults]]
at = 250
kind = "restart"
target = "r2"
"""


@pytest.mark.integration
def test_up_equals_sim_across_a_restart_under_run_time_loss(tmp_path):
    import swarm_bus
    from deploy.sim import simulate
    from monitor import read_records

    scn = tmp_path / "restart-lockstep.toml"
    scn.write_text(SCENARIO)
    out = tmp_path / "run"
    code, text = run_swarm_up(str(scn), "--out", str(out), timeout=240)
    assert code == 0, text[-3000:]
    rep = json.loads((out / "report.json").read_text())
    assert [(f["kind"], f["tick"]) for f in rep["faults"]] == [("loss", 100), ("kill", 150), ("restart", 250)]
    r2_log = (out / "logs" / "robot-r2.log").read_text()
    assert "--impair" in r2_log  # the new incarnation started with the loss rule in force
    assert "not received within" not in r2_log  # no broadcast given up on: the sync held

    run = simulate(swarm_bus.load_scenario(scn))
    up_truths = {r["m"]["tick"]: r["m"] for r in read_records(out / "trace.rec") if r["rec"] == "truth"}
    assert len(up_truths) == 400
    for t, st in enumerate(run.truths):
        ut = up_truths[t]
        assert [list(map(float, q)) for q in ut["poses"]] == [list(map(float, q)) for q in st.poses], f"poses part at tick {t}"
    assert rep["cmommt"]["A"] == run.score["A"]
