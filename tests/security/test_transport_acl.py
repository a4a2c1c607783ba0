"""The swarm's ACL as data (pure: no Zenoh), and docs/security.md against it."""

from __future__ import annotations

import pytest

from swarm_bus import keys, security
from tests.helpers import REPO

SID = "s1"
ROBOTS = ["r0", "r1", "r2"]


def grant(principal: str) -> security.Grant:
    return next(g for g in security.grants(SID, ROBOTS) if g.principal == principal)


def test_a_robot_may_publish_only_its_own_activity_command_and_liveliness():
    g = grant("robot-r1")
    assert set(g.puts) == {keys.activity(SID, "r1"), keys.command(SID, "r1"), keys.event(SID, "robot", "r1")}
    assert g.tokens == (keys.liveliness(SID, "robot", "r1"),)
    others = {k for o in security.grants(SID, ROBOTS) if o.principal.startswith("robot-") and o.principal != g.principal
              for k in (*o.puts, *o.tokens)}
    assert not others & set(g.puts + g.tokens)


def test_services_have_their_own_keys():
    assert set(grant("world").puts) >= {keys.all_sensors(SID), keys.truth(SID), keys.clock(SID), keys.tick_clock(SID)}
    assert set(grant("monitor").puts) >= {keys.barrier_ack(SID), keys.monitor_status(SID)}
    assert keys.supervisor_report(SID) in grant("supervisor").puts
    assert grant("cli").puts == (keys.fault_request(SID),)
    # nobody but the monitor controls processes, links or the world; nobody but the world scores
    for g in security.grants(SID, ROBOTS):
        if g.principal != "monitor":
            assert not {keys.supervisor_control(SID), keys.impairment(SID), keys.world_control(SID)} & set(g.puts)
        if g.principal != "world":
            assert keys.truth(SID) not in g.puts and keys.all_sensors(SID) not in g.puts


@pytest.mark.parametrize("match", ["usernames", "cert_common_names"])
def test_access_control_config_denies_by_default_and_names_each_principal(match):
    acl = security.access_control(SID, ROBOTS, match)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    subjects = {s["id"]: s for s in acl["subjects"]}
    for g in security.grants(SID, ROBOTS):
        if not (g.puts or g.tokens):
            continue
        assert subjects[g.principal] == {"id": g.principal, match: [g.principal]}
        policy = next(p for p in acl["policies"] if p["subjects"] == [g.principal])
        granted_puts = [k for rid in policy["rules"] if "put" in rules[rid]["messages"] for k in rules[rid]["key_exprs"]]
        granted_tokens = [k for rid in policy["rules"] if "liveliness_token" in rules[rid]["messages"]
                          for k in rules[rid]["key_exprs"]]
        assert granted_puts == list(g.puts) and granted_tokens == list(g.tokens)
        for rid in policy["rules"]:
            assert rules[rid]["flows"] == ["ingress"] and rules[rid]["permission"] == "allow"
    # what every member gets: reading, and delivery (egress) of the swarm's own keys only
    members = next(p for p in acl["policies"] if p["subjects"] == ["member"])
    for rid in members["rules"]:
        assert rules[rid]["key_exprs"] == [keys.everything(SID)]
        assert "put" not in rules[rid]["messages"] or rules[rid]["flows"] == ["egress"]


def test_bad_match_is_refused():
    with pytest.raises(ValueError, match="usernames, cert_common_names"):
        security.access_control(SID, ROBOTS, "interfaces")


def test_principal_names():
    assert security.principal_for("robot/r3") == "robot-r3"
    assert security.principal_for("world") == "world"
    with pytest.raises(ValueError):
        security.principal_for("robot/r3/x")
    with pytest.raises(ValueError):
        security.principal_for("intruder")


def test_credential_files_are_private(tmp_path):
    c = security.make_credentials(tmp_path / "c", SID, ROBOTS, tls=True)
    assert (c.folder.stat().st_mode & 0o777) == 0o700
    files = list(c.folder.iterdir())
    assert len(files) == 3 + 3 * len(security.principals(ROBOTS))  # acl, users, CA; password, cert, key each
    assert all((f.stat().st_mode & 0o777) == 0o600 for f in files)
    passwords = {c.password_file(p).read_text() for p in security.principals(ROBOTS)}
    assert len(passwords) == len(security.principals(ROBOTS))  # one each, none shared
    again = security.make_credentials(tmp_path / "c", SID, ROBOTS, tls=True)  # rotation: all new
    assert not passwords & {again.password_file(p).read_text() for p in security.principals(ROBOTS)}


def test_docs_show_the_grants_table():
    page = (REPO / "docs" / "security.md").read_text()
    assert security.grants_table() in page, "regenerate the table in docs/security.md from swarm_bus.security.grants_table()"
    assert "## Receiver checks" in page
