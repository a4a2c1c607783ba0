"""Issue 13's attacks, each by a real outsider process on a real run's hub (`swarm up`, the
default star with `--insecure`: no credentials, no access control): receivers refuse and count what they can tell apart, the
lockstep run is unchanged (cmommt.A equals the attack-free run's), and the run says what it
refused (non-zero exit, report.json `outcome`/`problems`). Attacks only the transport's ACL
can stop (they look exactly like the real sender) are marked ACL-covered: there the run
must exit non-zero and say why.

Attacks that can share a run share one (the suite has a time budget)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading

import pytest

from tests.helpers import REPO, kill_tree

pytestmark = [pytest.mark.integration, pytest.mark.slow,
              pytest.mark.xdist_group("receiver-attacks")]  # baseline and attacked made once, on one worker

SCENARIO = """
name = "guarded"
ticks = 240
seed = 7
[[robots]]
name = "r"
count = 3
[monitor]
plots = false
"""
AT_TICK = 60

RECEIVER_ATTACKS = ["future_command", "supervisor_kill_cli", "clock_end", "world_stop", "forged_ack", "forged_truth",
                    "huge_truth", "huge_incarnation", "future_sensors", "impairment", "wrong_applied", "never_due"]


def run(tmp_path, name: str, attacks: list[str] = ()) -> dict:
    """`swarm up` of SCENARIO, with an outsider firing `attacks` at AT_TICK; returns what happened."""
    sc = tmp_path / "guarded.toml"
    sc.write_text(SCENARIO)
    out = tmp_path / name
    env = dict(os.environ, COLUMNS="400")
    # --insecure: no credentials, no ACL; the receivers alone (the ACL-covered attacks are the ones they cannot stop)
    up = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(sc), "--out", str(out), "--no-progress", "--insecure"], cwd=REPO,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True, env=env)
    text: list[str] = []
    found = threading.Event()
    where: dict = {}

    def pump() -> None:
        for line in iter(up.stdout.readline, b""):  # type: ignore[union-attr]
            text.append(line.decode(errors="replace"))
            m = re.search(r"swarm (\S+): .* on (tcp/[0-9.]+:\d+)", "".join(text[:3]))
            if m and not found.is_set():
                where.update(sid=m.group(1), hub=m.group(2))
                found.set()

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    outsider = None
    fired = tmp_path / f"{name}-outsider.json"
    try:
        if attacks:
            assert found.wait(60), "".join(text)
            outsider = subprocess.Popen([sys.executable, "-m", "tests.security.outsider", "--connect", where["hub"],
                                         "--swarm-id", where["sid"], "--at-tick", str(AT_TICK), "--attacks", ",".join(attacks),
                                         "--out", str(fired)], cwd=REPO, start_new_session=True)
        code = up.wait(180)
        if outsider is not None:
            outsider.wait(30)
    finally:
        for p in (up, outsider):
            if p is not None and p.poll() is None:
                kill_tree(p)
    reader.join(5)
    report = json.loads((out / "report.json").read_text())
    world = json.loads((out / "world.json").read_text()) if (out / "world.json").exists() else {}
    return {"code": code, "text": "".join(text), "report": report, "world": world,
            "fired": json.loads(fired.read_text()) if attacks else None, "out": out}


def refused(report: dict, proc: str) -> dict:
    return (report.get("refusals", {}).get(proc) or {}).get("refused", {})


def codes(report: dict) -> list[str]:
    return [p["code"] for p in report.get("problems", [])]


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    r = run(tmp_path_factory.mktemp("baseline"), "baseline")
    assert r["code"] == 0 and r["report"]["outcome"] == "ok", r["text"]
    return r


@pytest.fixture(scope="module")
def attacked(tmp_path_factory):
    return run(tmp_path_factory.mktemp("attacked"), "attacked", RECEIVER_ATTACKS)


def _fired_mid_run(r: dict) -> None:
    assert r["fired"]["fired_at"] is not None and r["fired"]["fired_at"] < 200, r["fired"]
    assert r["world"]["outcome"] == "completed" and r["world"]["ticks_run"] == 240


def test_the_attacked_run_is_unchanged_and_says_it_refused_an_intrusion(baseline, attacked):
    _fired_mid_run(attacked)
    rep = attacked["report"]
    assert rep["cmommt"]["A"] == baseline["report"]["cmommt"]["A"]
    assert rep["cmommt"] == baseline["report"]["cmommt"]
    assert rep["ticks"] == 240 and rep["end_tick"] == 240
    assert attacked["code"] == 1 and rep["outcome"] == "failed"
    assert "forged_control_refused" in codes(rep) and "intrusion_refused" in codes(rep)
    assert "problem: forged_control_refused" in attacked["text"]
    assert all(p["unexpected_exits"] == 0 for p in rep["processes"].values())
    assert rep["processes"]["robot/r1"]["incarnations"] == 1  # the cli's kill never ran


def test_far_future_command_is_refused(attacked):
    assert refused(attacked["report"], "world").get("command:tick ahead of the world") == 1


def test_supervisor_control_from_an_outsider_is_refused(attacked):
    assert refused(attacked["report"], "supervisor").get("process_control:not from the monitor") == 1


def test_forged_clock_end_and_world_stop_are_refused(attacked):
    mon = refused(attacked["report"], "monitor")
    assert mon.get("clock:not from the world") == 1 and mon.get("clock:tick ahead of the window") == 1
    assert refused(attacked["report"], "world").get("world_control:lockstep takes world changes from barrier acks only") == 1


def test_forged_barrier_acks_are_refused(attacked):
    w = refused(attacked["report"], "world")
    assert w.get("barrier_ack:no barrier outstanding for its tick") == 1 and w.get("barrier_ack:not from the monitor") == 1
    assert not any(f["kind"] == "kill" for f in attacked["report"]["faults"])


def test_forged_truth_is_refused_and_the_score_is_the_worlds(attacked, baseline):
    mon = refused(attacked["report"], "monitor")
    assert mon.get("truth:not from the world") == 1 and mon.get("truth:tick ahead of the window") == 1
    assert attacked["report"]["cmommt"]["ticks"] == baseline["report"]["cmommt"]["ticks"] == 240


def test_truth_listing_20000_robots_is_refused_in_linear_time(attacked):
    assert refused(attacked["report"], "monitor").get("truth:robots are not the scenario's") == 1
    # the monitor kept up: every barrier answered, none timed out
    assert attacked["world"]["barrier_timeouts"] == 0


def test_huge_incarnation_activity_is_refused_and_silences_nobody(attacked, baseline):
    for proc in ("world", "monitor", "robot/r0", "robot/r2"):
        assert refused(attacked["report"], proc).get("activity:incarnation jump", 0) >= 1, proc
    b, a = baseline["report"]["broadcasts"], attacked["report"]["broadcasts"]
    assert a["r0"]["robots_present"] == b["r0"]["robots_present"] and "r1" in a["r0"]["robots_present"]


def test_far_future_sensors_are_refused(attacked, baseline):
    assert refused(attacked["report"], "robot/r2").get("sensors:tick ahead of the window") == 1
    assert attacked["report"]["broadcasts"]["r2"]["last_tick"] == baseline["report"]["broadcasts"]["r2"]["last_tick"]


def test_impairment_control_from_an_outsider_is_refused(attacked):
    for proc in ("robot/r0", "robot/r1", "robot/r2"):
        r = refused(attacked["report"], proc)
        assert r.get("impairment:not from the monitor") == 1 and r.get("impairment:tick outside the window") == 1, (proc, r)


def test_wrong_shaped_applied_is_dropped_by_the_codec(attacked):
    assert attacked["world"]["bus"]["by_kind"]["invalid"].get("barrier_ack") == 1
    assert attacked["world"]["control_errors"] == 0


def test_never_due_activities_are_refused_not_stored(attacked):
    for proc in ("robot/r0", "robot/r2"):
        assert refused(attacked["report"], proc).get("activity:tick ahead of the window") == 200


def test_buggy_driver_far_future_tick_and_jumping_incarnation_do_not_disable_the_robot(tmp_path, baseline):
    """One glitch each, as a driver bug or a clock jump makes: refused, the robots go on, the run is
    the same run, and a few refusals are a note, not a failure. (Here a second process writes them
    under the world's and r1's names, which those two notice: that, not the glitches, fails the run.
    A glitch of the real sender is no forgery.)"""
    r = run(tmp_path, "glitch", ["future_sensors", "huge_incarnation"])
    _fired_mid_run(r)
    rep = r["report"]
    assert codes(rep) == ["forged_messages_seen"], rep["problems"]
    assert rep["cmommt"] == baseline["report"]["cmommt"]
    assert refused(rep, "robot/r2").get("sensors:tick ahead of the window") == 1
    assert [n["code"] for n in rep["notes"]] == ["messages_refused"]
    assert rep["broadcasts"]["r2"]["last_tick"] == baseline["report"]["broadcasts"]["r2"]["last_tick"]


def test_acl_covered_forged_supervisor_kill_of_the_monitor_fails_the_run(tmp_path, baseline):
    """ACL-covered: a ProcessControl under the monitor's own name is what the monitor sends, so the
    supervisor carries it out. The run no longer exits 0 with a stub report: the score is rebuilt
    from the trace, and the run fails naming the lost monitor and the control nobody applied."""
    r = run(tmp_path, "killmon", ["acl_supervisor_kill_monitor"])
    rep = r["report"]
    assert r["code"] == 1 and rep["outcome"] == "failed", r["text"]
    assert {"monitor_lost", "unrequested_process_control"} <= set(codes(rep)), rep["problems"]
    assert rep["report_source"].startswith("rebuilt from trace.rec")
    assert 0 < rep["cmommt"]["ticks"] < 240 and rep["cmommt"]["A"] > 0
    assert "problem: monitor_lost" in r["text"]


def test_acl_covered_forged_clock_end_and_duplicate_truth_fail_the_run(tmp_path):
    """ACL-covered: a Clock(end) under the world's name at the current tick, and a second truth of a
    tick with another score. The receivers cannot tell them from the world's; the world sees a
    clock under its name it never sent, the monitor two truths of one tick: the run fails."""
    r = run(tmp_path, "forgedend", ["acl_truth_duplicate", "acl_clock_end"])
    rep = r["report"]
    assert r["code"] == 1 and rep["outcome"] == "failed", r["text"]
    assert "ended_early" in codes(rep) or "forged_messages_seen" in codes(rep), rep["problems"]
    assert "forged_control_refused" in codes(rep) or "forged_messages_seen" in codes(rep)
