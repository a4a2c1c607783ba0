"""Every file `swarm compose` writes is a valid Compose file: checked against the Compose
Specification's own JSON Schema (vendored in compose_spec/, see its README), and read for
what the schema cannot say (healthchecks on liveliness, a per-run folder, every process
fault either carried out by a node or said not to work). Docker itself is not run here
(docs/compose.md)."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from deploy import _scenarios
from deploy._compose import PROCESS_FAULTS, RUN_VOLUME, compose_document, compose_host_documents
from deploy.cli import main

SPEC = json.loads((Path(__file__).parent / "compose_spec" / "compose-spec.json").read_text())
VALIDATOR = jsonschema.Draft7Validator(SPEC)


def errors(doc: dict) -> list[str]:
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message}" for e in VALIDATOR.iter_errors(doc)]


def test_the_vendored_schema_is_the_compose_spec_and_refuses_a_broken_file():
    assert SPEC["title"] == "Compose Specification"
    VALIDATOR.check_schema(SPEC)
    doc = compose_document(_scenarios.resolve("cmommt-paper", scale=["r=2"]))
    assert errors(doc) == []
    broken = json.loads(json.dumps(doc))
    broken["services"]["world"]["depends_on"]["monitor"]["condition"] = "service_alive"  # not a compose condition
    broken["services"]["robot-r0"]["healthcheck"]["every"] = "5s"
    assert len(errors(broken)) >= 2  # the check has teeth


@pytest.mark.parametrize("name", _scenarios.shipped())
@pytest.mark.parametrize("insecure", [False, True])
def test_every_one_host_file_is_valid(name, insecure):
    sc = _scenarios.resolve(name)
    doc = compose_document(sc, insecure=insecure)
    assert errors(doc) == []
    services = doc["services"]
    for sname, s in services.items():
        assert s["healthcheck"]["test"][:5] == ["CMD", "python", "-m", "deploy.cli", "health"]  # liveliness
        assert s["restart"] == "no"
        if sname != "router":
            assert s["depends_on"]["router"] == {"condition": "service_healthy"}
    for service in ("world", "monitor"):
        assert services[service]["volumes"] == [RUN_VOLUME] and "${SWARM_RUN:?" in RUN_VOLUME
    assert "--until-end" in services["router"]["command"]
    at_start = {f"robot-{r}" for r in sc.robot_ids if r not in sc.joining_ids}
    assert set(services["world"]["depends_on"]) == {"router", "monitor"} | at_start
    note = doc["x-alliance-swarm"]["process_faults"]
    assert note["cannot"] == list(PROCESS_FAULTS)
    assert len(note["these_scenario_faults_will_fail"]) == sum(f["kind"] in PROCESS_FAULTS for f in sc.faults)


@pytest.mark.parametrize("insecure", [False, True])
def test_every_per_host_file_is_valid_and_a_node_runs_each_hosts_processes(insecure):
    sc = _scenarios.resolve("cmommt-hosts")
    docs = compose_host_documents(sc, insecure=insecure, router_address="10.0.0.1")
    assert set(docs) == {"lab-a", "lab-b", "services"}
    for host, doc in docs.items():
        assert errors(doc) == [], host
        node = doc["services"]["node"]
        cmd = node["command"]
        assert cmd[:4] == ["python", "-m", "deploy.cli", "node"] and cmd[cmd.index("--host") + 1] == host
        dial = cmd[cmd.index("--connect") + 1]
        assert dial == ("tcp" if insecure else "tls") + ("/router:7447" if host == "services" else "/10.0.0.1:7447")
        assert node["healthcheck"]["test"][5] == f"node/{host}" and node["volumes"] == [RUN_VOLUME]
        assert doc["x-alliance-swarm"]["process_faults"] == {"carried_out_by": f"this host's swarm node (node/{host})",
                                                            "cannot": []}
        placed = json.loads(doc["configs"]["scenario"]["content"])["hosts"]
        assert placed["services"] == {"run": ["world", "monitor"]}  # what no host listed goes with the router
        if not insecure:
            # the node's own credential, acl.json and those of its processes, nothing of another host
            mine = doc["x-alliance-swarm"]["processes"]
            principals = {f"node-{host}"} | {p.replace("/", "-") for p in mine}
            names = {m["target"].rsplit("/", 1)[1] for m in node["secrets"]}
            assert names == {"ca.pem", "acl.json"} | {f"{p}.{x}" for p in principals for x in ("password", "crt", "key")}
    assert set(docs["services"]["services"]) == {"router", "node"}
    assert docs["services"]["services"]["node"]["depends_on"] == {"router": {"condition": "service_healthy"}}
    assert set(docs["lab-a"]["services"]) == {"node"}


def test_compose_hosts_writes_a_file_per_host_and_their_credentials(tmp_path, capsys):
    out = tmp_path / "deploy"
    assert main(["compose", "cmommt-hosts", "--hosts", "-o", str(out), "--router-address", "10.0.0.1"]) == 0
    files = sorted(p.name for p in out.glob("compose.*.yaml"))
    assert files == ["compose.lab-a.yaml", "compose.lab-b.yaml", "compose.services.yaml"]
    for f in files:
        doc = json.loads((out / f).read_text())
        assert errors(doc) == []
        for secret in doc.get("secrets", {}).values():
            assert (out / secret["file"]).is_file()
    assert (out / "credentials" / "node-lab-a.crt").is_file()
    # bad input: exit 2, nothing written
    assert main(["compose", "cmommt-hosts", "--hosts"]) == 2
    assert "give -o DIR" in capsys.readouterr().err
    assert main(["compose", "cmommt-paper", "--hosts", "-o", str(tmp_path / "x")]) == 2
    assert "scenario field 'hosts'" in capsys.readouterr().err and not (tmp_path / "x").exists()
    assert main(["compose", "cmommt-hosts", "--hosts", "-o", str(tmp_path / "y"), "--router-host", "moon"]) == 2
    assert "--router-host moon: not a host" in capsys.readouterr().err and not (tmp_path / "y").exists()
