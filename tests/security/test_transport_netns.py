"""End to end over mutual TLS with the ACL through `swarm router`, the processes as on
three hosts: each "host" is its own network namespace joined to the router's by a veth
pair, made and removed here. Router in one, world and monitor in another, robots in a
third; an outsider and an impostor on the robots' host. The lockstep run gives exactly
`swarm sim`'s cmommt.A (docs/architecture.md), so nothing of the attacks got in."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import swarm_bus
from deploy.sim import simulate
from swarm_bus import security
from tests.helpers import REPO, wait_until

pytestmark = pytest.mark.integration
ATTACKER = str(Path(__file__).with_name("attacker.py"))
SCENARIO = """
name = "hosts"
ticks = 60
seed = 9
mode = "lockstep"
[[robots]]
name = "r"
count = 3
[monitor]
plots = false
"""


def _ip(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20)


class Hosts:
    """One network namespace per host: the first of `names` (default R, the router's) joined
    by a veth pair to each of the others (default S for services, B for robots)."""

    def __init__(self, names: str = "RSB"):
        tag = f"{os.getpid() % 100000}"
        self.ns = {h: f"sw{tag}{h}" for h in names}
        net = 100 + os.getpid() % 100
        hub, others = names[0], names[1:]
        self.router_ip = {h: f"10.{net}.{i}.1" for i, h in enumerate(others, start=1)}
        self.links = []
        try:
            for h in self.ns.values():
                self._must("netns", "add", h)
                self._must("-n", h, "link", "set", "lo", "up")
            for i, h in enumerate(others, start=1):
                a, b = f"sw{tag}r{h}", f"sw{tag}{h}r"
                self._must("link", "add", a, "type", "veth", "peer", "name", b)
                self.links.append(a)
                self._must("link", "set", a, "netns", self.ns[hub])
                self._must("link", "set", b, "netns", self.ns[h])
                self._must("-n", self.ns[hub], "addr", "add", f"10.{net}.{i}.1/24", "dev", a)
                self._must("-n", self.ns[h], "addr", "add", f"10.{net}.{i}.2/24", "dev", b)
                self._must("-n", self.ns[hub], "link", "set", a, "up")
                self._must("-n", self.ns[h], "link", "set", b, "up")
        except Exception:
            self.remove()
            raise

    def _must(self, *args: str) -> None:
        r = _ip(*args)
        if r.returncode != 0:
            raise OSError(f"ip {' '.join(args)}: {r.stderr.strip()}")

    def run(self, host: str, argv: list[str], log: Path) -> subprocess.Popen:
        f = open(log, "wb")
        return subprocess.Popen(["ip", "netns", "exec", self.ns[host], *argv], cwd=REPO, stdout=f,
                                stderr=subprocess.STDOUT, start_new_session=True,
                                env=dict(os.environ, PYTHONUNBUFFERED="1"))

    def remove(self) -> None:
        for h in self.ns.values():  # deleting a namespace deletes its ends of the veth pairs
            _ip("netns", "del", h)


def namespaces_allowed() -> str:
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    if os.geteuid() != 0:
        return "network namespaces need root"
    probe = f"swprobe{os.getpid() % 100000}"
    r = _ip("netns", "add", probe)
    if r.returncode != 0:
        return f"`ip netns add` is not allowed here: {r.stderr.strip()}"
    _ip("netns", "del", probe)
    return ""


@pytest.fixture
def hosts():
    why = namespaces_allowed()
    if why:
        pytest.skip(f"three hosts as network namespaces: {why}")
    h = Hosts()
    try:
        yield h
    finally:
        h.remove()


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    for p in procs:
        try:
            p.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def test_three_hosts_over_mutual_tls_with_the_acl(hosts, tmp_path, swarm_id):
    sc_file = tmp_path / "hosts.toml"
    sc_file.write_text(SCENARIO)
    scenario = swarm_bus.load_scenario(sc_file)
    creds_dir = tmp_path / "credentials"
    from deploy.cli import main

    assert main(["credentials", str(sc_file), "--swarm-id", swarm_id, "--out", str(creds_dir),
                 *[f"--host={ip}" for ip in hosts.router_ip.values()]]) == 0
    creds = security.load_credentials(creds_dir)
    assert creds.tls and (creds_dir.stat().st_mode & 0o777) == 0o700
    assert all((f.stat().st_mode & 0o777) == 0o600 for f in creds_dir.iterdir())
    out = tmp_path / "run"
    out.mkdir()
    logs = tmp_path / "logs"
    logs.mkdir()
    py = sys.executable
    common = ["--scenario", str(sc_file), "--swarm-id", swarm_id]

    def client(host: str, principal: str) -> list[str]:
        return ["--zenoh-mode", "client", "--connect", f"tls/{hosts.router_ip[host]}:7447", "--connect-timeout-ms", "-1",
                "--lease-ms", "1000", *creds.session_flags(principal)]

    procs: list[subprocess.Popen] = []
    try:
        router = hosts.run("R", [py, "-m", "deploy.cli", "router", "--swarm-id", swarm_id, "--credentials", str(creds_dir),
                                 *[f"--listen=tls/{ip}:7447" for ip in hosts.router_ip.values()]], logs / "router.log")
        procs.append(router)
        wait_until(lambda: "listening on" in (logs / "router.log").read_text() or router.poll() is not None, 30,
                   what="the router to listen")
        assert router.poll() is None, (logs / "router.log").read_text()
        monitor = hosts.run("S", [py, "-m", "monitor", *common, "--out", str(out), *client("S", "monitor")],
                            logs / "monitor.log")
        procs.append(monitor)
        for r in scenario.robot_ids:
            procs.append(hosts.run("B", [py, "-m", "robot_agent", "--id", r, *common, *client("B", f"robot-{r}")],
                                   logs / f"robot-{r}.log"))
        # on the robots' host: an outsider with no credential, and robot r0's credential used on r1's keys
        outsider = hosts.run("B", [py, ATTACKER, "--swarm-id", swarm_id, "--seconds", "5", "--zenoh-mode", "client",
                                   "--connect", f"tls/{hosts.router_ip['B']}:7447"], logs / "outsider.log")
        impostor = hosts.run("B", [py, ATTACKER, "--swarm-id", swarm_id, "--victim", "r1", "--seconds", "120",
                                   *client("B", "robot-r0")], logs / "impostor.log")
        procs += [outsider, impostor]
        world = hosts.run("S", [py, "-m", "world_service", *common, "--out", str(out), *client("S", "world")],
                          logs / "world.log")
        procs.append(world)
        try:
            assert monitor.wait(timeout=150) == 0
        except (subprocess.TimeoutExpired, AssertionError):
            raise AssertionError("\n".join(f"--- {f.name}\n{f.read_text()[-2000:]}" for f in sorted(logs.iterdir())))
        outsider.wait(30)
        impostor_log = (logs / "impostor.log").read_text()
        assert json.loads((logs / "outsider.log").read_text().splitlines()[0])["connected"] is False
        assert json.loads(impostor_log.splitlines()[0])["connected"] is True
    finally:
        stop(procs)
    rep = json.loads((out / "report.json").read_text())
    assert rep["end_reason"] == "end" and rep["cmommt"]["ticks"] == 60 and rep["cmommt"]["missing_ticks"] == 0
    sim = simulate(scenario)
    assert rep["cmommt"]["A"] == pytest.approx(sim.score["A"], abs=1e-12)
    assert "mutual TLS" in (logs / "router.log").read_text()
