"""`swarm up` with real processes: a world-kill with restart_after at a tick that also
degrades a robot. The restarted world resumes from its checkpoint of that tick, the monitor
answers its repeated barrier with the same faults, so the degrade takes effect in the resumed
world; the truth holds every tick once and the report says the world resumed."""

from __future__ import annotations

import json

import pytest

from monitor import read_records
from tests.helpers import wait_until
from tests.deploy.test_deploy_up_faults import Up, kill_fault, no_process_left, scenario

pytestmark = pytest.mark.integration

KILL_AT = 100
TICKS = 300


def test_world_kill_with_restart_resumes_and_the_same_ticks_degrade_reaches_the_new_world(tmp_path):
    faults = (kill_fault(KILL_AT, "", kind="world-kill", params="{restart_after = 0.3}")
              + kill_fault(KILL_AT, "r2", kind="degrade", params="{stuck = true}"))
    scn = scenario(tmp_path, name="ur", ticks=TICKS, faults=faults)
    up = Up(tmp_path, scn)
    wait_until(lambda: len(up.descendants()) >= 6, 60, what="world, monitor and 4 robots started")
    pids = [p.pid for p in up.descendants()]
    assert up.wait(120) == 0, up.text()[-3000:]
    rep = up.report()
    # every tick scored exactly once, none missing
    assert rep["ticks"] == TICKS and rep["cmommt"]["ticks"] == TICKS, rep["cmommt"]
    assert rep["cmommt"]["missing_ticks"] == 0 and rep["end_tick"] == TICKS
    recs = read_records(up.out / "trace.rec")
    truth_ticks = sorted(r["m"]["tick"] for r in recs if r["rec"] == "truth")
    assert sorted(set(truth_ticks)) == list(range(TICKS))
    # the world resumed from the tick it was killed in, and the report says so
    world = json.loads((up.out / "world.json").read_text())
    assert world["outcome"] == "completed" and world["resumed_from"] == [KILL_AT]
    assert rep["world"]["resumed_from"] == [KILL_AT] and rep["world"]["outcome"] == "completed"
    assert rep["processes"]["world"]["incarnations"] == 2
    assert [(f["kind"], f["tick"]) for f in rep["faults"]] == [("world-kill", KILL_AT), ("degrade", KILL_AT)]
    # the monitor answered the resumed world's barrier again (the first answer went to a dead world)
    assert rep["barriers_repeated"] >= 1
    assert any(r["rec"] == "barrier" and r["tick"] == KILL_AT and r.get("repeat") for r in recs)
    events = [(r["m"]["name"], r["m"]["tick"]) for r in recs if r["rec"] == "event" and r["m"].get("source") == "world"]
    assert events.index(("run_resumed", KILL_AT)) < events.index(("degraded", KILL_AT)), events
    assert ("run_ended", TICKS) in events  # recorded although it travels on another key than Clock(end)
    # the degrade took effect in the resumed world: r2 no longer moves from that tick on
    truths = {r["m"]["tick"]: r["m"] for r in recs if r["rec"] == "truth"}
    i = truths[0]["robot_ids"].index("r2")
    moved_before = sum(truths[t]["poses"][i][:2] != truths[t + 1]["poses"][i][:2] for t in range(KILL_AT - 20, KILL_AT))
    assert moved_before > 0
    stuck = truths[KILL_AT]["poses"][i][:2]
    assert all(truths[t]["poses"][i][:2] == stuck for t in range(KILL_AT + 1, TICKS))
    no_process_left(pids)
    print(f"\nworld resumed from {world['resumed_from']}, run {up.seconds:.1f} s, "
          f"barriers repeated {rep['barriers_repeated']}")
