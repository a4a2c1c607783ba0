"""Zenoh's own authentication and ACL at a swarm hub, against real attacker processes.

The hub is a router session configured exactly as `swarm up`'s (swarm_bus.security);
the attackers are separate processes (tests/security/attacker.py) speaking the project's
codec. What passes the hub's ingress ACL is what every subscriber of the swarm would get:
the hub's own subscriber and a legitimate client's both record it."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from swarm_bus import SessionOptions, keys, open_session, security
from tests.helpers import REPO, wait_until

pytestmark = pytest.mark.integration
ATTACKER = str(Path(__file__).with_name("attacker.py"))
ROBOTS = ["r0", "r1", "r2"]
# every key an attacker tries that is not its own (tests/security/attacker.py)
FOREIGN = ("robot/r1/command", "robot/r1/activity", "supervisor/control", "world/clock", "monitor/fault",
           "world/truth", "monitor/ack", "bus/impairment", "alive/robot/r1x")


def run_attacker(flags: list[str], sid: str, *extra: str, seconds: float = 1.5) -> tuple[dict, dict | None]:
    p = subprocess.run([sys.executable, ATTACKER, "--swarm-id", sid, "--seconds", str(seconds), *extra, *flags],
                       cwd=REPO, capture_output=True, text=True, timeout=60)
    lines = [json.loads(ln) for ln in p.stdout.splitlines() if ln.startswith("{")]
    assert lines, p.stdout + p.stderr
    return lines[0], (lines[1] if len(lines) > 1 else None)


class Hub:
    """A router session (as `swarm up`'s, secured unless creds is None) and a legitimate
    client (the world's credential) that both record every sample of the swarm."""

    def __init__(self, ep: str, sid: str, creds):
        self.sid, self.seen, self.lock = sid, {"hub": [], "world": []}, threading.Lock()
        hub = SessionOptions(mode="router", listen=[ep])
        world = SessionOptions(mode="client", connect=[ep])
        if creds is not None:
            hub = security.with_identity(hub, creds, "supervisor", router=True)
            world = security.with_identity(world, creds, "world")
        self._hub_ctx, self._world_ctx = open_session(hub), None
        self.hub = self._hub_ctx.__enter__()
        self._world_ctx = open_session(world)
        self.world = self._world_ctx.__enter__()
        self.subs = []
        for who, s in (("hub", self.hub), ("world", self.world)):
            self.subs.append(s.declare_subscriber(keys.everything(sid), self._record(who)))
            self.subs.append(s.liveliness().declare_subscriber(keys.all_liveliness(sid), self._record(who)))
        time.sleep(0.3)

    def _record(self, who):
        head = keys.prefix(self.sid) + "/"

        def on(sample):
            with self.lock:
                self.seen[who].append(str(sample.key_expr)[len(head):])
        return on

    def keys_seen(self, who: str) -> set[str]:
        with self.lock:
            return set(self.seen[who])

    def close(self):
        for s in self.subs:
            s.undeclare()
        self._world_ctx.__exit__(None, None, None)
        self._hub_ctx.__exit__(None, None, None)


@pytest.fixture(params=[False, True], ids=["usrpwd", "mtls"])
def secured(request, tmp_path, port, swarm_id):
    tls = request.param
    creds = security.make_credentials(tmp_path / "credentials", swarm_id, ROBOTS, tls=tls)
    hub = Hub(f"{'tls' if tls else 'tcp'}/127.0.0.1:{port}", swarm_id, creds)
    try:
        yield hub, creds, f"{'tls' if tls else 'tcp'}/127.0.0.1:{port}"
    finally:
        hub.close()


def client(ep: str) -> list[str]:
    return ["--zenoh-mode", "client", "--connect", ep]


def test_outsiders_without_the_right_credential_are_refused_at_connect(secured, tmp_path):
    hub, creds, ep = secured
    wrong = tmp_path / "wrong.password"
    wrong.write_text("not-the-password")
    cases = {"no credential": [],
             "wrong password": ["--user", "robot-r0", "--password-file", str(wrong)],
             "unknown user": ["--user", "robot-r9", "--password-file", str(wrong)]}
    if creds.tls:  # the right password, but a certificate from another CA
        other = security.make_credentials(tmp_path / "other", hub.sid, ROBOTS, tls=True)
        cases["own certificate, wrong password"] = [*creds.session_flags("robot-r0")[4:], "--user", "robot-r0",
                                                    "--password-file", str(wrong)]
        cases["foreign CA"] = [*creds.session_flags("robot-r0")[:4], "--tls-ca", str(creds.ca_file),
                               "--tls-cert", str(other.cert_file("robot-r0")), "--tls-key", str(other.key_file("robot-r0"))]
    for what, flags in cases.items():
        first, _ = run_attacker(client(ep) + flags, hub.sid)
        assert first["connected"] is False, what
    time.sleep(0.3)
    assert hub.keys_seen("hub") == set() and hub.keys_seen("world") == set()


def test_a_robot_may_publish_only_its_own_keys(secured):
    hub, creds, ep = secured
    first, last = run_attacker(client(ep) + creds.session_flags("robot-r0"), hub.sid, "--as", "r0",
                               *[f"--attack={a}" for a in ("command", "activity", "liveliness", "kill", "kill_world",
                                                           "clock_end", "fault", "truth", "ack", "impair", "own_activity")])
    assert first["connected"] is True and last["sent"] > 100
    wait_until(lambda: "robot/r0/activity" in hub.keys_seen("world"), 5, what="r0's own activity at the world")
    time.sleep(0.3)
    for who in ("hub", "world"):
        got = hub.keys_seen(who)
        assert got == {"robot/r0/activity"}, (who, got)  # its own key passes, nothing else does


def test_the_operator_may_send_faults_and_nothing_else(secured):
    hub, creds, ep = secured
    first, _ = run_attacker(client(ep) + creds.session_flags("cli"), hub.sid, "--attack=fault", "--attack=kill",
                            "--attack=clock_end", "--attack=command")
    assert first["connected"] is True
    wait_until(lambda: "monitor/fault" in hub.keys_seen("world"), 5, what="the operator's fault at the world")
    time.sleep(0.3)
    assert hub.keys_seen("world") == {"monitor/fault"}


def test_ablation_without_credentials_the_outsider_reaches_everyone(tmp_path, port, swarm_id):
    """The same hub without authentication and ACL (`--insecure`): the outsider's forged
    command, kill, Clock(end) and fault all arrive, so it is the ACL that stops them above."""
    ep = f"tcp/127.0.0.1:{port}"
    hub = Hub(ep, swarm_id, None)
    try:
        first, _ = run_attacker(client(ep), swarm_id)
        assert first["connected"] is True
        wait_until(lambda: set(FOREIGN) <= hub.keys_seen("world"), 5, what="every attack at the world")
    finally:
        hub.close()
