"""Counting the logins a hub refused, from Zenoh's log lines (swarm_bus.denials), and the verdict.

The lines are Zenoh 1.10's own, as its hub wrote them for a wrong password, an unknown user,
no credential and (TLS) a certificate of another CA; tests/security/test_transport_swarm.py
shows the same through real `swarm up` runs."""

from __future__ import annotations

import subprocess
import sys

from monitor import with_verdict
from monitor.report import assess_denials
from swarm_bus import denials as _denials
from tests.helpers import REPO

ESC = "\x1b[2m"
TCP_ACCEPT = ("2026-12-23T15:47:40.556400Z DEBUG acc-0 ThreadId(05) zenoh_link_tcp::unicast: "
              "Accepted TCP connection on 127.0.0.1:17611: 127.0.0.1:51866")
WRONG_PASSWORD = ("2026-12-23T15:47:40.557058Z DEBUG acc-0 ThreadId(05) zenoh_transport::unicast::establishment::accept: "
                  "UsrPwd extension - Recv OpenSyn. Invalid password. at /root/.cargo/git/checkouts/zenoh/io/"
                  "zenoh-transport/src/unicast/establishment/ext/auth/usrpwd.rs:424.")
UNKNOWN_USER = WRONG_PASSWORD.replace("Invalid password", "Invalid user")
NO_CREDENTIAL = ("2026-12-23T15:47:41.389144Z DEBUG acc-0 ThreadId(05) zenoh_transport::unicast::establishment::accept: "
                 "UsrPwd extension - Recv InitSyn. Expected extension. at usrpwd.rs:380.")
TLS_ACCEPT = ("2026-12-23T15:48:38.821503Z DEBUG acc-0 ThreadId(05) zenoh_link_tls::unicast: "
              "Accepted TLS connection on 127.0.0.1:17622: 127.0.0.1:45048. Common Name: robot-r0.")
BAD_CERT = ("2026-12-23T15:48:39.125826Z  WARN acc-0 ThreadId(05) zenoh_link_tls::unicast: "
            "invalid peer certificate: BadSignature. Hint: increase the system open file limit.")
ACCEPTED = ("2026-12-23T15:47:41.960656Z DEBUG acc-0 ThreadId(05) zenoh_transport::unicast::establishment::accept: "
            "New transport link accepted from c8f379510f9f3501c6ca94dce23a063d to f8af3e4351cd113ef22c23c06e02295c: ...")


def test_each_refused_login_is_counted_by_address_or_certificate_and_reason():
    c = _denials.DenialCounter()
    said = [c.feed(line) for line in (TCP_ACCEPT, WRONG_PASSWORD, TCP_ACCEPT, UNKNOWN_USER, TCP_ACCEPT, NO_CREDENTIAL,
                                      TLS_ACCEPT, WRONG_PASSWORD, BAD_CERT, TCP_ACCEPT, ACCEPTED)]
    assert [s for s in said if s] == ["127.0.0.1 (wrong password)", "127.0.0.1 (unknown user)",
                                      "127.0.0.1 (no credential)", "robot-r0 (wrong password)",
                                      "unknown address (bad certificate)"]
    assert c.counts() == {"denied": {"127.0.0.1": 3, "robot-r0": 1, "unknown address": 1},
                          "denied_reasons": {"wrong password": 2, "unknown user": 1, "no credential": 1,
                                             "bad certificate": 1}}


def test_a_handshake_on_another_thread_takes_the_latest_connection():
    c = _denials.DenialCounter()
    c.feed(TCP_ACCEPT.replace("acc-0 ThreadId(05)", "acc-1 ThreadId(06)"))
    assert c.feed(WRONG_PASSWORD) == "127.0.0.1 (wrong password)"


def test_a_login_that_succeeds_and_other_lines_count_nothing():
    c = _denials.DenialCounter()
    for line in (TCP_ACCEPT, ACCEPTED, "swarm router: listening", "", "garbage Invalid password"):
        assert c.feed(line) is None
    assert c.total == 0


def test_colours_are_ignored_and_the_count_is_bounded():
    c = _denials.DenialCounter()
    assert c.feed(ESC + WRONG_PASSWORD.replace(" DEBUG ", " \x1b[34mDEBUG\x1b[0m ")) == "unknown address (wrong password)"
    for i in range(_denials.MAX_KEYS + 50):
        c.feed(TCP_ACCEPT.replace("127.0.0.1:51866", f"10.0.{i // 250}.{i % 250}:5000"))
        c.feed(WRONG_PASSWORD)
    counts = c.counts()["denied"]
    assert len(counts) == _denials.MAX_KEYS + 1 and counts[_denials.OTHER] > 0
    assert sum(counts.values()) == _denials.MAX_KEYS + 51


def test_counts_survive_a_file_and_merge(tmp_path):
    c = _denials.DenialCounter()
    c.feed(TLS_ACCEPT)
    c.feed(WRONG_PASSWORD)
    _denials.write_counts(tmp_path / "d.json", c.counts())
    again = _denials.DenialCounter(_denials.read_counts(tmp_path / "d.json"))
    again.feed(BAD_CERT)
    assert again.counts()["denied"] == {"robot-r0": 1, "unknown address": 1}
    assert _denials.read_counts(tmp_path / "missing.json") == {}
    (tmp_path / "bad.json").write_text("[1, 2")
    assert _denials.read_counts(tmp_path / "bad.json") == {}


def test_a_denied_login_fails_the_verdict_and_none_leaves_it_alone():
    base = {"ticks_planned": 10, "ticks": 10, "end_tick": 10}
    assert assess_denials(base) == [] and with_verdict(dict(base))["outcome"] == "ok"
    rep = dict(base, denied={"127.0.0.1": 2}, denied_reasons={"wrong password": 2}, denied_at="hub")
    problems = assess_denials(rep)
    assert [p["code"] for p in problems] == ["intrusion_denied"]
    assert "127.0.0.1 2" in problems[0]["message"] and "wrong password 2" in problems[0]["message"]
    assert with_verdict(rep, problems)["outcome"] == "failed"
    assert assess_denials(dict(base, denied={"x": 0, "y": "3", "z": True})) == []  # no count, no denial
    assert assess_denials(dict(base, denied=["127.0.0.1"])) == []


CAPTURE = """
import sys
from swarm_bus import SessionOptions, open_session, denials as _denials
log = _denials.capture_zenoh_log(sys.argv[1])
print("python output stays on stdout", flush=True)
port = sys.argv[2]
with open_session(SessionOptions(mode="router", listen=[f"tcp/127.0.0.1:{port}"], user="a", password_file=sys.argv[3],
                                 auth_dictionary=sys.argv[4])):
    try:
        with open_session(SessionOptions(mode="client", connect=[f"tcp/127.0.0.1:{port}"], user="a",
                                         password_file=sys.argv[5])):
            print("connected?!")
    except Exception:
        print("refused", flush=True)
    log.sync()
    print("counts", log.counter.counts(), flush=True)
"""


def test_a_process_counts_what_its_own_hub_refused_and_its_stdout_stays_clean(tmp_path):
    """Real Zenoh in one process: a hub and a client with a wrong password. Zenoh's log goes to
    the file, Python's output to stdout, and the refusal is counted."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    (tmp_path / "a.password").write_text("right")
    (tmp_path / "users").write_text("a:right\n")
    (tmp_path / "wrong").write_text("wrong")
    r = subprocess.run([sys.executable, "-c", CAPTURE, str(tmp_path / "z.log"), str(port), str(tmp_path / "a.password"),
                        str(tmp_path / "users"), str(tmp_path / "wrong")], cwd=REPO, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines()[:2] == ["python output stays on stdout", "refused"], r.stdout
    assert "counts {'denied': {'127.0.0.1': 1}, 'denied_reasons': {'wrong password': 1}}" in r.stdout, r.stdout
    assert "DEBUG" not in r.stdout + r.stderr
    assert "Invalid password" in (tmp_path / "z.log").read_text()


FULL_DISK = """
import os, sys
from swarm_bus import denials as _denials
log = _denials.ZenohLog(_denials.DenialCounter(), "/dev/full")
line = (sys.argv[1] + "\\n").encode()
for _ in range(int(sys.argv[2])):  # far more than a pipe holds
    os.write(1, line)
print("synced", log.sync(timeout=20), flush=True)
print("denied", sum(log.counter.counts()["denied"].values()), flush=True)
print("copy_error", log.copy_error, flush=True)
"""


def test_a_full_disk_stops_the_copy_of_the_hub_log_not_its_reading():
    """The copy of Zenoh's log (logs/hub.log) cannot be written (/dev/full: ENOSPC). Its reader
    must go on reading the pipe: it once died of the error and closed it, so every login the hub
    refused after a full disk went uncounted (the writer here got a broken pipe)."""
    lines = 3000  # about 750 KB, a dozen pipes' worth
    r = subprocess.run([sys.executable, "-c", FULL_DISK, WRONG_PASSWORD, str(lines)], cwd=REPO, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert out[:2] == ["synced True", f"denied {lines}"], r.stdout + r.stderr
    assert out[2].startswith("copy_error /dev/full: No space left on device"), out
    assert "Traceback" not in r.stderr


def test_the_report_names_a_hub_log_cut_short():
    from deploy._up_report import add_denials

    class HubLog:
        counter = _denials.DenialCounter()
        copy_error = "/run/logs/hub.log: No space left on device"

        def sync(self):
            return True

    report: dict = {}
    add_denials(report, HubLog(), None, "hub")
    assert report == {"hub_log_error": "the hub's Zenoh log was cut short: /run/logs/hub.log: No space left on device"}
    HubLog.copy_error = None
    report = {}
    add_denials(report, HubLog(), None, "hub")
    assert report == {}
