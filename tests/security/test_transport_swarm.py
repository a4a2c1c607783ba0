"""`swarm up` under attack: real outsider and impostor processes on the run's own hub.

Lockstep runs are deterministic, so an attack the transport refuses leaves cmommt.A
exactly as in the attack-free run; the ablation (`--insecure`) shows the same attack
getting through."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import REPO, kill_tree, wait_until

pytestmark = pytest.mark.integration
ATTACKER = str(Path(__file__).with_name("attacker.py"))
SMALL = """
name = "sec"
ticks = 80
seed = 6
mode = "lockstep"
[[robots]]
name = "r"
count = 3
"""

# 6 s: long enough for an attacker started once the run is up to reach every process
SMALL_REALTIME = SMALL.replace('mode = "lockstep"', 'mode = "realtime"').replace("ticks = 80", "ticks = 60")


def start_up(tmp_path: Path, name: str, *extra: str, text: str = SMALL) -> tuple[subprocess.Popen, Path]:
    sc = tmp_path / "sec.toml"
    sc.write_text(text)
    out = tmp_path / name
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", str(sc), "--out", str(out), "--no-progress", *extra],
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
                         env=dict(os.environ, COLUMNS="200"))
    return p, out


def finish(p: subprocess.Popen, timeout: float = 150) -> tuple[int, str]:
    try:
        text, _ = p.communicate(timeout=timeout)
    finally:
        kill_tree(p)
    return p.returncode, text.decode(errors="replace")


def hub_of(out: Path) -> tuple[str, str]:
    """The swarm id and hub endpoint, from the monitor's logged command line."""
    log = out / "logs" / "monitor.log"
    wait_until(lambda: log.exists() and "start incarnation 0:" in log.read_text(), 60, what="the monitor to start")
    line = next(ln for ln in log.read_text().splitlines() if "start incarnation 0:" in ln)
    argv = line.split("start incarnation 0: ", 1)[1].split()
    return argv[argv.index("--swarm-id") + 1], argv[argv.index("--connect") + 1]


def attacker(sid: str, hub: str, *flags: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, ATTACKER, "--swarm-id", sid, "--victim", "r1", "--seconds", "120",
                             "--zenoh-mode", "client", "--connect", hub, *flags], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)


def stop_attacker(p: subprocess.Popen) -> list[dict]:
    """The attacker's JSON lines. One that does not exit within 20 s of SIGTERM (seen once in a
    loaded full suite, after the swarm and its hub were gone) is made to print its threads'
    stacks and is killed; what it printed before still counts, and the stacks are in the
    test's output."""
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGTERM)
    try:
        text, _ = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        os.kill(p.pid, signal.SIGUSR1)
        time.sleep(1.0)
        kill_tree(p)
        text, _ = p.communicate(timeout=20)
        print(f"attacker {p.pid} did not exit within 20 s of SIGTERM; its output and stacks:\n"
              f"{text.decode(errors='replace')[-8000:]}")
    finally:
        kill_tree(p)
    return [json.loads(ln) for ln in text.decode(errors="replace").splitlines() if ln.startswith("{")]


def exits(rep: dict, name: str) -> list[str]:
    return [e["reason"] for e in rep["processes"][name]["exits"]]


@pytest.mark.slow
def test_attacks_through_the_hub_are_refused_and_the_run_is_unchanged(tmp_path):
    p, out = start_up(tmp_path, "clean")
    code, text = finish(p)
    assert code == 0, text
    clean = json.loads((out / "report.json").read_text())
    assert clean["launcher"]["security"]["enabled"] is True
    # the ablation of the denials below: a run nobody attacked has none
    assert "denied" not in clean and clean["outcome"] == "ok" and "denied:" not in text

    p, out = start_up(tmp_path, "attacked")
    attackers = []
    try:
        sid, hub = hub_of(out)
        creds = out / "credentials"
        wrong = tmp_path / "wrong.password"
        wrong.write_text("guessed")
        attackers = [attacker(sid, hub),  # an outsider: no credential
                     attacker(sid, hub, "--user", "robot-r0", "--password-file", str(wrong)),  # a wrong password
                     attacker(sid, hub, "--user", "nobody", "--password-file", str(wrong)),  # an unknown user
                     # a robot's own valid credential, on every key but its own
                     attacker(sid, hub, "--user", "robot-r0", "--password-file", str(creds / "robot-r0.password"))]
        code, text = finish(p)
    finally:
        results = [stop_attacker(a) for a in attackers]
    # the attack failed, and the verdict says that it was made: the hub refused three logins
    assert code == 1, text
    assert [r[0]["connected"] for r in results] == [False, False, False, True], results
    assert results[3][-1]["sent"] > 500, "the impostor kept publishing through the whole run"
    rep = json.loads((out / "report.json").read_text())
    assert rep["denied_at"] == "hub" and set(rep["denied"]) == {"127.0.0.1"}, rep.get("denied")
    assert rep["denied"]["127.0.0.1"] >= 3
    assert {r for r, n in rep["denied_reasons"].items() if n > 0} == {"no credential", "wrong password", "unknown user"}
    assert [p["code"] for p in rep["problems"]] == ["intrusion_denied"], rep["problems"]
    assert "denied: the hub refused" in text and "wrong password" in text
    assert "DEBUG" not in text and "zenoh_transport" not in text  # Zenoh's log went to logs/hub.log
    assert "Invalid password" in (out / "logs" / "hub.log").read_text()
    # `swarm report` rebuilds the report from the trace and keeps what only the launcher knew
    r = subprocess.run([sys.executable, "-m", "deploy.cli", "report", str(out)], cwd=REPO, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 1, r.stdout + r.stderr
    rebuilt = json.loads((out / "report.json").read_text())
    assert rebuilt["denied"] == rep["denied"] and "intrusion_denied" in [p["code"] for p in rebuilt["problems"]]
    assert rep["end_reason"] == clean["end_reason"] == "end"
    assert rep["cmommt"]["ticks"] == 80 and rep["cmommt"]["missing_ticks"] == 0
    assert rep["cmommt"]["A"] == clean["cmommt"]["A"]
    assert rep["cmommt"]["per_robot"] == clean["cmommt"]["per_robot"]
    for name, proc in rep["processes"].items():  # no forged kill reached the supervisor
        assert proc["incarnations"] == 1 and proc["unexpected_exits"] == 0, (name, proc)
        assert "kill requested" not in exits(rep, name), name


@pytest.mark.slow
def test_ablation_insecure_lets_an_outsider_kill_a_robot(tmp_path):
    p, out = start_up(tmp_path, "insecure", "--insecure")
    a = None
    try:
        sid, hub = hub_of(out)
        a = attacker(sid, hub, "--attack=kill")
        code, text = finish(p)
    finally:
        result = stop_attacker(a) if a else []
    assert result and result[0]["connected"] is True
    assert "security: off (--insecure)" in text
    rep = json.loads((out / "report.json").read_text())
    assert rep["launcher"]["security"] == {"enabled": False, "reason": "--insecure"}
    assert "kill requested" in exits(rep, "robot/r1"), rep["processes"]["robot/r1"]


@pytest.mark.slow
def test_a_robots_own_credential_cannot_put_the_blame_on_others(tmp_path):
    """Robot r0's credential, on its own legal key event/robot/r0, names robot/r1, the world and
    the monitor as the source of refusal reports, counters, a failed fault and empty reports
    meant to erase their counts. The blame lands on r0 (its key's owner) and nowhere else; no
    count of the others is erased; the score is the attack-free run's."""
    p, out = start_up(tmp_path, "clean")
    code, text = finish(p)
    assert code == 0, text
    clean = json.loads((out / "report.json").read_text())

    p, out = start_up(tmp_path, "attacked")
    a = None
    try:
        sid, hub = hub_of(out)
        a = attacker(sid, hub, "--as", "r0", "--attack=own_events", "--user", "robot-r0", "--password-file",
                     str(out / "credentials" / "robot-r0.password"))
        code, text = finish(p)
    finally:
        result = stop_attacker(a) if a else []
    assert result and result[0]["connected"] is True and result[-1]["sent"] > 100, result
    rep = json.loads((out / "report.json").read_text())
    assert code == 1, text  # r0's forgery fails the run, and only it
    assert [pr["code"] for pr in rep["problems"]] == ["sent_as_others"], rep["problems"]
    assert "robot/r0 put" in rep["problems"][0]["message"]
    assert rep["faults_failed"] == [] and rep["end_reason"] == "end"
    assert rep["cmommt"]["A"] == clean["cmommt"]["A"] and rep["cmommt"]["per_robot"] == clean["cmommt"]["per_robot"]
    blamed = rep["refusals"]["robot/r0"]["sent_as_others"]
    assert {t.partition(":")[2] for t in blamed} == {"robot/r1", "world", "monitor"}, blamed
    assert sum(blamed.values()) > 100
    for proc, r in rep["refusals"].items():  # nothing the forgeries carried is charged to anyone else
        if proc != "robot/r0":
            assert "sent_as_others" not in r and "command:x" not in r["refused"] and "command" not in r["forged"], (proc, r)
    # the others' counters are their own final reports, not the zeroed forgeries
    for proc in ("robot/r1", "robot/r2", "world"):
        mine, theirs = rep["messages"]["by_process"][proc], clean["messages"]["by_process"][proc]
        assert mine["sent"] > 0 and mine["incarnations_reported"] == [0], (proc, mine)
        if proc != "world":  # a robot's sends are its lockstep run's: the same as attack-free
            assert mine["sent"] == theirs["sent"], (proc, mine, theirs)
    from monitor import rebuild_report  # `swarm report`: the same blame from the trace alone

    rebuilt, _ = rebuild_report(out)
    assert rebuilt["refusals"] == rep["refusals"] and rebuilt["problems"] == rep["problems"]


@pytest.mark.slow
def test_payloads_over_the_size_cap_have_their_own_count_and_a_note(tmp_path):
    """Robot r0's credential puts 1 MiB + 1 byte payloads on its own activity key: every receiver
    drops them unread and counts them as `oversize` (not malformed) in report.json's messages,
    and the verdict says so in a note."""
    # the attacker starts once the monitor is up: an 80-tick lockstep run can end before its first put
    p, out = start_up(tmp_path, "oversize", text=SMALL_REALTIME)
    a = None
    try:
        sid, hub = hub_of(out)
        from swarm_bus import MAX_PAYLOAD, keys

        a = attacker(sid, hub, "--user", "robot-r0", "--password-file", str(out / "credentials" / "robot-r0.password"),
                     "--put", keys.activity(sid, "r0"), "--put-bytes", str(MAX_PAYLOAD + 1), "--put-every", "0.2")
        code, text = finish(p)
    finally:
        result = stop_attacker(a) if a else []
    assert result and result[0]["connected"] is True and result[-1]["sent"] >= 2, result
    assert code == 0, text  # a note, not a failure
    rep = json.loads((out / "report.json").read_text())
    msgs = rep["messages"]
    assert msgs["oversize"] > 0 and msgs["malformed"] == 0, msgs
    for proc in ("monitor", "world", "robot/r1", "robot/r2"):  # every subscriber of activity
        assert msgs["by_process"][proc]["oversize"] > 0, (proc, msgs["by_process"][proc])
    assert [n["code"] for n in rep["notes"] if n["code"] == "oversize_dropped"] == ["oversize_dropped"], rep["notes"]


@pytest.mark.slow
def test_the_router_counts_refused_logins_over_tls_and_names_the_certificate(tmp_path):
    """`swarm up --router`: the `swarm router` process counts what it refused (a valid robot
    certificate with a wrong password, a certificate of another CA) and the launcher reads the
    counts from the run folder; a run nobody attacked has none (the ablation)."""
    from swarm_bus import security

    p, out = start_up(tmp_path, "clean", "--router")
    code, text = finish(p)
    assert code == 0, text
    clean = json.loads((out / "report.json").read_text())
    assert clean["launcher"]["security"]["authentication"] == "mtls+usrpwd"
    assert "denied" not in clean and clean["outcome"] == "ok" and "denied:" not in text

    other = security.make_credentials(tmp_path / "other-ca", "elsewhere", ["r0"], tls=True)
    # the attackers only once the world ticks: the router names a refused login by the connection
    # it accepted just before, so a process of the run still connecting then would take the blame
    p, out = start_up(tmp_path, "attacked", "--router", text=SMALL_REALTIME)
    attackers = []
    try:
        sid, hub = hub_of(out)
        assert hub.startswith("tls/")
        from monitor import read_records

        trace = out / "trace.rec"
        wait_until(lambda: trace.exists() and any(r.get("rec") == "truth" for r in read_records(trace)), 60,
                   interval=0.1, what="the run ticking, every process connected")
        creds = out / "credentials"
        wrong = tmp_path / "wrong.password"
        wrong.write_text("guessed")
        own_cert = ["--tls-ca", str(creds / "ca.pem"), "--tls-cert", str(creds / "robot-r0.crt"),
                    "--tls-key", str(creds / "robot-r0.key")]
        attackers = [attacker(sid, hub, "--user", "robot-r0", "--password-file", str(wrong), *own_cert),
                     attacker(sid, hub, "--user", "robot-r0", "--password-file", str(other.password_file("robot-r0")),
                              "--tls-ca", str(creds / "ca.pem"), "--tls-cert", str(other.cert_file("robot-r0")),
                              "--tls-key", str(other.key_file("robot-r0")))]
        code, text = finish(p)
    finally:
        results = [stop_attacker(a) for a in attackers]
    assert code == 1, text
    assert [r[0]["connected"] for r in results] == [False, False], results
    rep = json.loads((out / "report.json").read_text())
    assert rep["denied_at"] == "router"
    # over TLS the certificate names the principal whose password was wrong
    assert rep["denied"].get("robot-r0", 0) >= 1 and rep["denied"].get("unknown address", 0) >= 1, rep["denied"]
    assert rep["denied_reasons"].get("wrong password", 0) >= 1 and rep["denied_reasons"].get("bad certificate", 0) >= 1
    assert [p["code"] for p in rep["problems"]] == ["intrusion_denied"], rep["problems"]
    assert "denied: the router refused" in text
    assert "swarm router: refused a login: robot-r0 (wrong password)" in (out / "logs" / "router.log").read_text()
