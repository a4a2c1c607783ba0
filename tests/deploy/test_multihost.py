"""Several hosts: `swarm router`, `swarm up --connect` (world and monitor) and one `swarm
node` per robot host, each host a network namespace joined to the router's by a veth pair
(tests/security/test_transport_netns.py's helpers), over mutual TLS with the ACL. The
monitor's kill and restart are carried out by the robot's own host's node, a partition
cuts the hosts apart, and the lockstep run gives exactly `swarm sim`'s cmommt.A.

The loopback twin runs the same on one machine, and its ablation shows that the node is
what carries the faults out: with the robot's host's node gone, the kill fails and says so."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

import swarm_bus
from deploy.sim import simulate
from tests.helpers import REPO, free_port, wait_until
from tests.security.test_transport_netns import Hosts, namespaces_allowed, stop

pytestmark = pytest.mark.integration
PY = sys.executable
# lockstep; a1 is dead from tick 30 to 90 (6 s of run clock > tau = 3 s: its teammates notice),
# and the two hosts' robots cannot hear each other from tick 40 to 70
SCENARIO = """
name = "multihost"
ticks = 150
seed = 5
mode = "lockstep"
[[robots]]
name = "a"
count = 2
[[robots]]
name = "b"
count = 2
[monitor]
plots = false
[hosts.lab-a]
run = ["a"]
[hosts.lab-b]
run = ["b"]
[[faults]]
kind = "kill"
at = 30
target = "a1"
[[faults]]
kind = "restart"
at = 90
target = "a1"
[[faults]]
kind = "partition"
at = 40
duration = 30
params = { groups = [["a0", "a1"], ["b0", "b1"]] }
"""


def _logs(folder: Path) -> str:
    return "\n".join(f"--- {f}\n{f.read_text(errors='replace')[-3000:]}" for f in sorted(folder.rglob("*.log")))


def _check_run(out: Path, node_a: Path, scenario) -> dict:
    rep = json.loads((out / "report.json").read_text())
    assert rep["outcome"] == "ok", rep.get("problems")
    assert rep["end_reason"] == "end" and rep["cmommt"]["ticks"] == scenario.ticks
    assert rep["cmommt"]["missing_ticks"] == 0
    assert [(f["kind"], f["result"]) for f in rep["faults"]] == [("kill", "ok"), ("partition", "ok"),
                                                                ("heal", "ok"), ("restart", "ok")]
    assert rep["cmommt"]["A"] == pytest.approx(simulate(scenario).score["A"], abs=1e-12)
    node = json.loads((node_a / "node.json").read_text())
    assert node["exit_code"] == 0
    assert [(c["action"], c["target"]) for c in node["controls_done"]] == [("kill", "robot/a1"), ("restart", "robot/a1")]
    assert node["processes"]["robot/a1"]["incarnations"] == 2
    assert node["processes"]["robot/a1"]["unexpected_exits"] == 0
    assert rep["launcher"]["placed_elsewhere"] == ["robot/a0", "robot/a1", "robot/b0", "robot/b1"]
    return rep


@pytest.fixture
def hosts():
    why = namespaces_allowed()
    if why:
        pytest.skip(f"four hosts as network namespaces: {why}")
    h = Hosts("RSAB")
    try:
        yield h
    finally:
        h.remove()


def test_four_hosts_kill_restart_partition_give_sims_score(hosts, tmp_path, swarm_id):
    sc_file = tmp_path / "multihost.toml"
    sc_file.write_text(SCENARIO)
    scenario = swarm_bus.load_scenario(sc_file)
    creds = tmp_path / "credentials"
    from deploy.cli import main

    assert main(["credentials", str(sc_file), "--swarm-id", swarm_id, "--out", str(creds),
                 *[f"--host={ip}" for ip in hosts.router_ip.values()]]) == 0
    assert {"node-lab-a.password", "node-lab-a.crt", "node-lab-b.key"} <= {f.name for f in creds.iterdir()}
    logs = tmp_path / "logs"
    logs.mkdir()
    out, node_a, node_b = tmp_path / "run", tmp_path / "node-a", tmp_path / "node-b"

    def router_of(host: str) -> str:
        return f"tls/{hosts.router_ip[host]}:7447"

    joined = ["--swarm-id", swarm_id, "--credentials", str(creds)]
    procs: list[subprocess.Popen] = []
    t0 = time.monotonic()
    try:
        router = hosts.run("R", [PY, "-m", "deploy.cli", "router", "--swarm-id", swarm_id, "--credentials", str(creds),
                                 *[f"--listen=tls/{ip}:7447" for ip in hosts.router_ip.values()]], logs / "router.log")
        procs.append(router)
        wait_until(lambda: "listening on" in (logs / "router.log").read_text() or router.poll() is not None, 30,
                   what="the router to listen")
        assert router.poll() is None, (logs / "router.log").read_text()
        nodes = [hosts.run(h, [PY, "-m", "deploy.cli", "node", str(sc_file), "--host", name, "--connect", router_of(h),
                               *joined, "--out", str(folder)], logs / f"node-{name}.log")
                 for h, name, folder in (("A", "lab-a", node_a), ("B", "lab-b", node_b))]
        procs += nodes
        up = hosts.run("S", [PY, "-m", "deploy.cli", "up", str(sc_file), "--connect", router_of("S"), *joined,
                             "--out", str(out), "--no-progress"], logs / "up.log")
        procs.append(up)
        try:
            assert up.wait(timeout=240) == 0
            assert [n.wait(timeout=60) for n in nodes] == [0, 0]
        except (subprocess.TimeoutExpired, AssertionError):
            raise AssertionError(_logs(tmp_path))
        wall = time.monotonic() - t0
    finally:
        stop(procs)
    rep = _check_run(out, node_a, scenario)
    assert rep["launcher"]["security"]["authentication"] == "mtls+usrpwd"
    # the figures for the closing note (pytest -s shows them)
    print(json.dumps({"multihost_netns": {"wall_seconds": round(wall, 1), "A": rep["cmommt"]["A"],
                                          "detections": [(d["robot"], d["detected_by"], d["fault_tick"], d["detected_tick"])
                                                         for d in rep.get("detections", [])]}}))


def _loopback(tmp_path: Path, swarm_id: str, scenario_text: str, nodes: tuple[str, ...]):
    sc_file = tmp_path / "multihost.toml"
    sc_file.write_text(scenario_text)
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs: list[subprocess.Popen] = []

    def run(argv: list[str], log: str) -> subprocess.Popen:
        p = subprocess.Popen([PY, "-m", "deploy.cli", *argv], cwd=REPO, stdout=open(logs / log, "wb"),
                             stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(p)
        return p

    try:
        router = run(["router", "--listen", endpoint, "--insecure", "--swarm-id", swarm_id], "router.log")
        wait_until(lambda: "listening on" in (logs / "router.log").read_text() or router.poll() is not None, 30,
                   what="the router to listen")
        started = [run(["node", str(sc_file), "--host", h, "--connect", endpoint, "--insecure", "--swarm-id", swarm_id,
                        "--out", str(tmp_path / f"node-{h}")], f"node-{h}.log") for h in nodes]
        up = run(["up", str(sc_file), "--connect", endpoint, "--insecure", "--swarm-id", swarm_id, "--out",
                  str(tmp_path / "run"), "--no-progress", "--start-timeout", "30"], "up.log")
        try:
            code = up.wait(timeout=240)
            node_codes = [n.wait(timeout=60) for n in started]
        except subprocess.TimeoutExpired:
            raise AssertionError(_logs(tmp_path))
    finally:
        stop(procs)
    return code, node_codes


@pytest.mark.skipif(not namespaces_allowed(), reason="the four-namespace test above runs the same, and more, here")
def test_loopback_hosts_kill_restart_partition_give_sims_score(tmp_path, swarm_id):
    # where namespaces are not allowed, the same run on one machine's loopback
    code, node_codes = _loopback(tmp_path, swarm_id, SCENARIO, ("lab-a", "lab-b"))
    assert (code, node_codes) == (0, [0, 0]), _logs(tmp_path)
    _check_run(tmp_path / "run", tmp_path / "node-lab-a", swarm_bus.load_scenario(tmp_path / "multihost.toml"))


def test_ablation_without_the_robots_node_a_kill_fails_and_says_so(tmp_path, swarm_id):
    # c0 sits on a host of its own whose node never starts: nobody may carry out its kill
    # (swarm up --connect leaves it to that node), and the run says so instead of claiming it
    text = SCENARIO.replace('[hosts.lab-b]\nrun = ["b"]', '[hosts.lab-b]\nrun = ["b"]\n[hosts.lab-c]\nrun = ["c0"]')
    text = text.replace('[monitor]', '[[robots]]\nname = "c"\ncount = 1\n[monitor]\nfault_timeout = 2.0')
    text = text.replace('target = "a1"', 'target = "c0"', 1).split('[[faults]]\nkind = "restart"')[0]
    # the world must not wait for c0, which never starts: it joins (and is killed) as the schedule says
    text += '[[faults]]\nkind = "join"\nat = 10\ntarget = "c0"\n'
    code, node_codes = _loopback(tmp_path, swarm_id, text, ("lab-a", "lab-b"))
    from monitor._record import read_records

    # a failed fault is in the trace (and counted as an event), never among report.json's applied ones
    tried = {(r["fault"]["kind"], r["fault"]["target"]): (r["fault"]["result"], r["fault"]["detail"])
             for r in read_records(tmp_path / "run" / "trace.rec") if r.get("rec") == "fault"}
    for kind in ("join", "kill"):
        result, detail = tried[(kind, "c0")]
        assert result == "failed" and "placed on host lab-c, whose `swarm node` is not alive" in detail, tried
    rep = json.loads((tmp_path / "run" / "report.json").read_text())
    assert rep["faults"] == [] and rep["events"]["fault_failed"] == 2
    # and the run is not green: the kill the scenario asked for never happened
    assert [(f["kind"], f["target"]) for f in rep["faults_failed"]] == [("join", "c0"), ("kill", "c0")]
    assert rep["outcome"] == "failed" and [p["code"] for p in rep["problems"]] == ["fault_failed"], rep["problems"]
    assert code == 1 and node_codes == [0, 0]
