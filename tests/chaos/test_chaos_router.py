"""Router faults with real processes (docs/architecture.md "Router faults").

`swarm up` runs the hub as a router process when the scenario schedules a `router` fault;
the supervisor kills it at the fault's barrier and starts it again on the same endpoint
after params.restart_after wall seconds (0 = a restart); every client reconnects.

- lockstep: the barrier holds through the outage, so the run takes no run-clock time for
  it and replays exactly against deploy/sim.py (which only records the fault). `make test`
  runs this one.
- realtime: the world keeps its clock; robots lose their teammates and their sensors for
  the outage. No exact replay (what is lost depends on wall time); what holds: the run
  completes, report.json is whole, the unscored ticks are the outage's, the false
  suspicions are recorded, exit 0. (`make chaos`)
- a router that dies without a scheduled fault fails the run. (`make chaos`)
- the same lockstep replay with `swarm up --router`, whose router speaks TLS. (`make test`)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from monitor import read_records
from tests.chaos.replay_tools import differences, run_up, scenario_raw
from tests.helpers import REPO, kill_tree

pytestmark = pytest.mark.integration
long_only = pytest.mark.skipif(os.environ.get("SWARM_CHAOS") != "long", reason="make chaos runs it (SWARM_CHAOS=long)")


def test_router_kill_and_restart_in_lockstep_replay_exactly(tmp_path):
    faults = [{"at": 30, "kind": "router", "params": {"restart_after": 1.0}},
              {"at": 30, "kind": "kill", "target": "r3"},  # a real loss at the same barrier stays a loss
              {"at": 70, "kind": "router"}]  # restart_after 0: a restart of the router
    diffs = differences(scenario_raw(faults, 100), tmp_path)
    assert not diffs, "\n".join(diffs)
    rep = json.loads((tmp_path / "up" / "report.json").read_text())
    assert rep["outcome"] == "ok" and rep["launcher"]["topology"] == "router process", rep["problems"]
    assert [(f["kind"], f["tick"], f["result"]) for f in rep["faults"] if f["kind"] == "router"] == \
        [("router", 30, "ok"), ("router", 70, "ok")]
    router = rep["processes"]["router"]
    assert router["incarnations"] == 3 and router["unexpected_exits"] == 0, router
    # r3's kill is detected by everyone; nobody presumes a live teammate dead across the outages
    s = rep["suspicions"]
    assert s["false"] == 0 and {o for o, row in s["true_by_pair"].items() if "r3" in row} == {"r0", "r1", "r2", "r4"}, s
    recs = read_records(tmp_path / "up" / "trace.rec")
    outages = [r["m"]["fields"] for r in recs if r.get("rec") == "event" and r["m"].get("name") == "router_outage"]
    assert [(o["tick"], o["robots_lost"]) for o in outages] == [(30, []), (70, [])], outages
    # the bus really went down: every process's token vanished and came back, as the monitor saw it
    flaps = [r for r in recs if r.get("rec") == "alive" and r["process"] == "robot/r0"]
    assert [a["alive"] for a in flaps][:5] == [True, False, True, False, True], flaps



def test_a_tls_router_killed_and_restarted_in_lockstep_replays_exactly(tmp_path):
    """`swarm up --router`: the router process speaks TLS (as `swarm router` does between hosts);
    every client must reconnect over TLS, checking the router's certificate again, after the
    kill and after the restart."""
    faults = [{"at": 30, "kind": "router", "params": {"restart_after": 1.0}}, {"at": 70, "kind": "router"}]
    diffs = differences(scenario_raw(faults, 100), tmp_path, "--router")
    assert not diffs, "\n".join(diffs)
    rep = json.loads((tmp_path / "up" / "report.json").read_text())
    assert rep["outcome"] == "ok", rep["problems"]
    launcher = rep["launcher"]
    assert launcher["topology"] == "router process" and launcher["endpoint"].startswith("tls/"), launcher
    assert launcher["security"]["authentication"] == "mtls+usrpwd", launcher["security"]
    assert rep["processes"]["router"]["incarnations"] == 3, rep["processes"]["router"]
    recs = read_records(tmp_path / "up" / "trace.rec")
    flaps = [r for r in recs if r.get("rec") == "alive" and r["process"] == "robot/r0"]
    assert [a["alive"] for a in flaps][:5] == [True, False, True, False, True], flaps

@long_only
def test_router_outage_in_realtime_completes_with_the_outage_explained(tmp_path):
    raw = scenario_raw([{"at": 30, "kind": "router", "params": {"restart_after": 2.0}}], 100,
                       **{"mode": "realtime", "world.realtime_hz": 10.0})
    code, text = run_up(raw, tmp_path)
    rep = json.loads((tmp_path / "up" / "report.json").read_text())
    assert code == 0 and rep["outcome"] == "ok", (rep["problems"], text[-2000:])
    assert rep["world"]["outcome"] == "completed" and rep["end_tick"] == 100
    ranges = rep["unrecorded_ranges"]
    assert len(ranges) == 1 and 30 <= ranges[0][0] and ranges[0][1] < 100, ranges
    assert rep["cmommt"]["ticks"] == 100 - (ranges[0][1] - ranges[0][0] + 1)
    assert "ticks_unscored_by_fault" in {n["code"] for n in rep["notes"]}, rep["notes"]
    # the outage (2 s + the restart) is longer than tau (1.5 s): robots presumed teammates dead
    assert rep["suspicions"]["false"] > 0 and rep["suspicions"]["true"] == 0, rep["suspicions"]
    assert rep["processes"]["router"]["incarnations"] == 2


@long_only
def test_a_router_that_dies_unscheduled_fails_the_run(tmp_path):
    raw = scenario_raw([{"at": 290, "kind": "router"}], 300, **{"mode": "realtime", "world.realtime_hz": 10.0})
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps(raw))
    out = tmp_path / "up"
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(path), "--out", str(out), "--no-progress"],
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        import psutil

        deadline = time.monotonic() + 120
        router = None
        while router is None and time.monotonic() < deadline:  # the router, once the world ticks
            if (out / "trace.rec").exists() and any(r.get("rec") == "truth" for r in read_records(out / "trace.rec")):
                for c in psutil.Process(p.pid).children(recursive=True):
                    if "router" in c.cmdline() and str(out) in " ".join(c.cmdline()):
                        router = c
            time.sleep(0.2)
        assert router is not None, "the router process never showed up"
        router.kill()
        text, _ = p.communicate(timeout=120)
    finally:
        kill_tree(p)
    rep = json.loads((out / "report.json").read_text())
    assert p.returncode == 1 and rep["outcome"] == "failed", text.decode(errors="replace")[-2000:]
    assert any(pr["code"] == "launcher_failure" and "router exited unexpectedly" in pr["message"]
               for pr in rep["problems"]), rep["problems"]
