"""The commands `swarm compose --hosts` writes, run as plain processes on this machine (no
container runtime here): each host file's router and `swarm node` with the file's own
arguments, container paths mapped to folders and service names to loopback. The run
completes with the kill and restart carried out by the robots' host's node, gives `swarm
sim`'s cmommt.A, the healthchecks answer by liveliness, and every process exits by itself,
the router last (after the monitor's report), as `docker compose up` needs to return."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import swarm_bus
import tests.deploy.test_multihost as multihost
from deploy._compose import OUT, ROUTER_PORT, SCENARIO_PATH, SECRETS_DIR
from deploy.cli import main
from deploy.sim import simulate
from tests.helpers import REPO, free_port, wait_until
from tests.security.test_transport_netns import stop

pytestmark = pytest.mark.integration


@pytest.mark.slow
def test_the_per_host_files_commands_run_the_swarm_to_sims_score(tmp_path, swarm_id):
    sc_file = tmp_path / "multihost.toml"
    sc_file.write_text(multihost.SCENARIO)
    folder = tmp_path / "deploy"
    assert main(["compose", str(sc_file), "--hosts", "-o", str(folder), "--swarm-id", swarm_id,
                 "--router-address", "127.0.0.1"]) == 0
    port = free_port()
    procs: list[subprocess.Popen] = []
    logs = tmp_path / "logs"
    logs.mkdir()

    def local(host: str, argv: list[str]) -> list[str]:
        """A container's command on this machine: its mounts and names mapped."""
        out = []
        for a in argv:
            a = a.replace(SECRETS_DIR, str(folder / "credentials")).replace(SCENARIO_PATH, str(tmp_path / host / "scenario.json"))
            for name in ("router", "127.0.0.1", "0.0.0.0"):
                a = a.replace(f"/{name}:{ROUTER_PORT}", f"/127.0.0.1:{port}")
            out.append(str(tmp_path / host / "runs") if a == OUT else a)
        return [sys.executable if out[0] == "python" else out[0], *out[1:]]

    def start(host: str, service: dict, log: str) -> subprocess.Popen:
        p = subprocess.Popen(local(host, service["command"]), cwd=REPO, stdout=open(logs / log, "wb"),
                             stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(p)
        return p

    def healthy(host: str, service: dict) -> bool:
        test = local(host, service["healthcheck"]["test"][1:])
        return subprocess.run(test, cwd=REPO, capture_output=True, timeout=60).returncode == 0

    docs = {h: json.loads((folder / f"compose.{h}.yaml").read_text()) for h in ("services", "lab-a", "lab-b")}
    for host, doc in docs.items():
        (tmp_path / host).mkdir()
        (tmp_path / host / "scenario.json").write_text(doc["configs"]["scenario"]["content"])
    try:
        router_svc = docs["services"]["services"]["router"]
        assert not healthy("services", router_svc)  # nothing listens yet: the check says so
        router = start("services", router_svc, "router.log")
        wait_until(lambda: "listening on" in (logs / "router.log").read_text() or router.poll() is not None, 30,
                   what="the router to listen")
        assert healthy("services", router_svc), (logs / "router.log").read_text()
        lab_a = docs["lab-a"]["services"]["node"]
        assert not healthy("lab-a", lab_a)  # its node is not there yet
        nodes = {h: start(h, docs[h]["services"]["node"], f"node-{h}.log") for h in docs}
        wait_until(lambda: healthy("lab-a", lab_a) or nodes["lab-a"].poll() is not None, 60, what="lab-a's node")
        try:
            assert {h: n.wait(timeout=240) for h, n in nodes.items()} == {h: 0 for h in nodes}
            assert router.wait(timeout=60) == 0  # --until-end: it leaves once the monitor has gone
        except (subprocess.TimeoutExpired, AssertionError):
            raise AssertionError(multihost._logs(tmp_path))
    finally:
        stop(procs)
    assert "the run is over (the world's end was seen and the monitor has left)" in (logs / "router.log").read_text()
    run = tmp_path / "services" / "runs"
    rep = json.loads((run / "report.json").read_text())
    assert rep["outcome"] == "ok" and rep["end_reason"] == "end", rep.get("problems")
    scenario = swarm_bus.load_scenario(sc_file)
    assert rep["cmommt"]["A"] == pytest.approx(simulate(scenario).score["A"], abs=1e-12)
    assert [(f["kind"], f["result"]) for f in rep["faults"]] == [("kill", "ok"), ("partition", "ok"), ("heal", "ok"),
                                                                ("restart", "ok")]
    node = json.loads((tmp_path / "lab-a" / "runs" / "node.json").read_text())
    assert [(c["action"], c["target"]) for c in node["controls_done"]] == [("kill", "robot/a1"), ("restart", "robot/a1")]
    services = json.loads((run / "node.json").read_text())
    assert set(services["processes"]) == {"world", "monitor"} and services["exit_code"] == 0
