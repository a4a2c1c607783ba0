"""The shipped chaos scenario (two kills, two restarts, a partition and its heal, 20 percent
loss on robot-to-robot links) run as real processes gives exactly the in-process result:
a lockstep run is a pure function of (scenario, seed, fault schedule). Restarted robots are
where this broke (rules in force, sequence numbers, broadcasts before a process existed,
links forming after a restart in a peer mesh)."""

from __future__ import annotations

import json

import pytest

from tests.helpers import run_swarm_up

pytestmark = pytest.mark.integration


@pytest.mark.slow
def test_cmommt_chaos_up_equals_sim(tmp_path):
    out = tmp_path / "up"
    code, text = run_swarm_up("cmommt-chaos", "--out", str(out))
    assert code == 0, text[-3000:]
    up = json.loads((out / "report.json").read_text())
    assert [(f["tick"], f["kind"]) for f in up["faults"]] == [
        (200, "kill"), (300, "kill"), (350, "restart"), (400, "partition"), (500, "loss"), (550, "heal"), (600, "restart")]
    assert up["world"]["deadline_misses"] == 0, up["world"]  # nobody waited out the world's deadline

    from deploy.cli import main

    assert main(["sim", "cmommt-chaos", "--out", str(tmp_path / "sim"), "--no-progress"]) == 0
    sim = json.loads((tmp_path / "sim" / "report.json").read_text())
    assert up["cmommt"]["A"] == sim["cmommt"]["A"], (up["cmommt"], sim["cmommt"])
    assert up["detections"] == [dict(d) for d in sim["detections"]]
    assert up["suspicions"] == sim["suspicions"]

    # and every truth tick, not only the score
    from deploy.sim import simulate
    from swarm_bus import load_scenario
    from tests.chaos.replay_tools import up_truths

    truths = up_truths(out)
    run = simulate(load_scenario(out / "scenario.json"))
    assert sorted(truths) == list(range(len(run.truths)))
    bad = [t for t, tr in enumerate(run.truths) if truths[t] != tr.to_fields()]
    assert not bad, f"truths differ from tick {bad[0]}"
