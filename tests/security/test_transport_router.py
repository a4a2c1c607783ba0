"""`swarm router` and `swarm compose` refuse to run open by accident."""

from __future__ import annotations

from deploy import _scenarios
from deploy._compose import compose_document
from deploy._router import DEFAULT_LISTEN
from deploy.cli import main


def test_router_needs_credentials_or_an_explicit_insecure(capsys):
    assert main(["router"]) == 2
    assert "--credentials DIR" in capsys.readouterr().err
    assert DEFAULT_LISTEN == "tls/127.0.0.1:7447"  # loopback unless asked, and TLS


def test_router_with_tls_credentials_refuses_a_plain_endpoint(tmp_path, capsys):
    assert main(["credentials", "cmommt-paper", "--swarm-id", "s1", "--out", str(tmp_path / "c")]) == 0
    assert main(["router", "--credentials", str(tmp_path / "c"), "--listen", "tcp/127.0.0.1:0"]) == 2
    assert "must be tls/" in capsys.readouterr().err
    assert main(["router", "--credentials", str(tmp_path / "nothing")]) == 2
    assert "no credentials here" in capsys.readouterr().err


def test_insecure_compose_has_no_secrets_and_says_tcp():
    doc = compose_document(_scenarios.resolve("cmommt-paper", scale=["r=2"]), insecure=True)
    assert "secrets" not in doc
    assert "--insecure" in doc["services"]["router"]["command"]
    assert "tcp/router:7447" in doc["services"]["robot-r0"]["command"]
    secure = compose_document(_scenarios.resolve("cmommt-paper", scale=["r=2"]))
    assert "tls/router:7447" in secure["services"]["robot-r0"]["command"]
    holders = {name for name, svc in secure["services"].items()
               if any(m["source"] == "swarm-robot-r1-key" for m in svc.get("secrets", []))}
    assert holders == {"robot-r1"}  # a robot's key is mounted into its own service only
    assert secure["secrets"]["swarm-robot-r1-key"] == {"file": "credentials/robot-r1.key"}
