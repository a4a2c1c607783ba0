"""The launcher's topology plan (deploy/_launch_plan.py), called directly: no process is
started, no session opened, no file written. What `swarm up` starts, with which sessions and
credentials, for each of its topologies."""

from __future__ import annotations

from pathlib import Path

import pytest

from deploy._launch_plan import (JOINED, MESH, RECONNECT, ROUTER_PROCESS, STAR, LaunchOptions, live_spec,
                                 on_one_machine, plan_processes, plan_sessions, plan_topology, previous_incarnations,
                                 security_summary)
from swarm_bus import parse_scenario, security
from tests.test_layers import REPO, imports_of

OUT = Path("/runs/x")
CREDS = security.Credentials(Path("/runs/x/credentials"), tls=False)
TLS = security.Credentials(Path("/runs/x/credentials"), tls=True)


def scenario(robots: int = 3, **more):
    return parse_scenario(dict({"name": "plan", "ticks": 10, "robots": [{"name": "r", "count": robots}]}, **more))


@pytest.mark.parametrize("options, robots, kind, clients, credentials", [
    (LaunchOptions(), 3, STAR, True, True),
    (LaunchOptions(mesh=True), 3, MESH, False, False),
    (LaunchOptions(mesh=True, mesh_max_robots=2), 3, STAR, True, True),  # too many for a mesh: the star
    (LaunchOptions(router=True), 3, ROUTER_PROCESS, True, True),
    (LaunchOptions(insecure=True), 3, STAR, True, False),
])
def test_the_topology_of_each_flag(options, robots, kind, clients, credentials):
    plan = plan_topology(scenario(robots), options)
    assert (plan.kind, plan.clients, plan.credentials, plan.tls) == (kind, clients, credentials, options.router)
    assert plan.star == (kind == STAR) and plan.router_process == (kind == ROUTER_PROCESS) and not plan.joined


def test_a_router_fault_gets_a_router_process_without_tls_and_a_joined_run_makes_no_credentials():
    faulted = scenario(faults=[{"at": 3, "kind": "router", "target": "router", "params": {"restart_after": 0.5}}])
    plan = plan_topology(faulted, LaunchOptions())
    assert (plan.kind, plan.router_process, plan.tls) == (ROUTER_PROCESS, True, False)
    joined = plan_topology(scenario(), LaunchOptions(), joined=True)
    assert (joined.kind, joined.clients, joined.star, joined.credentials) == (JOINED, True, False, False)


def test_the_star_hub_is_a_router_that_checks_every_login_and_its_children_are_clients():
    plan = plan_topology(scenario(), LaunchOptions())
    s = plan_sessions(plan, port=7000, lease_ms=900, swarm_id="sid", out=OUT, creds=CREDS)
    assert s.hub == "tcp/127.0.0.1:7000" and s.router is None
    assert (s.own.mode, s.own.listen, s.own.lease_ms, s.own.user) == ("router", ["tcp/127.0.0.1:7000"], 900, "supervisor")
    assert s.own.auth_dictionary == str(CREDS.dictionary_file) and s.own.acl_file == str(CREDS.acl_file)
    assert (s.child.mode, s.child.connect, s.child.connect_timeout_ms, s.child.overrides) == (
        "client", ["tcp/127.0.0.1:7000"], -1, [])
    assert s.child.user is None  # each child adds its own credential's flags


def test_a_router_process_is_started_first_on_tls_and_every_session_retries_it_quickly():
    plan = plan_topology(scenario(), LaunchOptions(router=True))
    s = plan_sessions(plan, port=7001, lease_ms=900, swarm_id="sid", out=OUT, creds=TLS)
    assert s.hub == "tls/127.0.0.1:7001"
    assert s.router.name == "router" and s.router.argv[-8:] == [
        "--listen", "tls/127.0.0.1:7001", "--swarm-id", "sid", "--credentials", str(TLS.folder),
        "--denied-file", str(OUT / "router-denied.json")]
    assert (s.own.mode, s.own.overrides, s.own.auth_dictionary) == ("client", [RECONNECT], None)
    assert s.own.tls_cert == str(TLS.cert_file("supervisor"))
    assert s.child.overrides == [RECONNECT]
    insecure = plan_sessions(plan_topology(scenario(), LaunchOptions(router=True, insecure=True)), port=7001,
                             lease_ms=900, swarm_id="sid", out=OUT, creds=None)
    assert insecure.hub == "tcp/127.0.0.1:7001" and insecure.router.argv[-1] == "--insecure"


def test_a_mesh_is_peers_and_a_joined_run_dials_the_router_it_joins():
    s = plan_sessions(plan_topology(scenario(), LaunchOptions(mesh=True)), port=7002, lease_ms=900, swarm_id="sid",
                      out=OUT, creds=None)
    assert (s.own.mode, s.child.mode, s.child.connect_timeout_ms, s.own.user) == ("peer", "peer", None, None)
    joined = plan_sessions(plan_topology(scenario(), LaunchOptions(), joined=True), port=7003, lease_ms=900,
                           swarm_id="sid", out=OUT, creds=CREDS, connect="tls/10.0.0.1:7447")
    assert joined.hub == "tls/10.0.0.1:7447" and joined.router is None
    assert (joined.own.mode, joined.own.connect, joined.own.user) == ("client", ["tls/10.0.0.1:7447"], "supervisor")
    assert joined.own.auth_dictionary is None  # the router it joins checks the logins, not this session
    assert (joined.child.mode, joined.child.connect) == ("client", ["tls/10.0.0.1:7447"])


def test_the_security_line_says_who_enforces_the_acl_or_why_nobody_does():
    star, router = plan_topology(scenario(), LaunchOptions()), plan_topology(scenario(), LaunchOptions(router=True))
    assert security_summary(star, CREDS, False)["acl_enforced_by"] == "hub"
    on = security_summary(router, TLS, False)
    assert (on["authentication"], on["acl_enforced_by"], on["credentials"]) == ("mtls+usrpwd", "router", str(TLS.folder))
    assert "mutual TLS" in on["summary"] and "the router process" in on["summary"]
    off = security_summary(star, None, True)
    assert (off["enabled"], off["reason"]) == (False, "--insecure")
    mesh = security_summary(plan_topology(scenario(), LaunchOptions(mesh=True)), None, False)
    assert mesh["reason"].startswith("--mesh")
    joined = plan_topology(scenario(), LaunchOptions(), joined=True)
    assert security_summary(joined, CREDS, False)["acl_enforced_by"] == "router"
    assert security_summary(joined, None, True)["summary"].endswith("the router admits anyone")


def test_the_roster_starts_robots_here_supervises_joining_ones_and_waits_for_those_of_other_hosts():
    sc = scenario(4, faults=[{"at": 5, "kind": "join", "target": "r3"}])
    roster = plan_processes(sc, OUT / "scenario.json", OUT, "sid", ["--zenoh-mode", "client"],
                            identity=lambda name: ["--user", name], first_incarnations={"robot/r0": 2},
                            placed={"robot/r2"})
    assert [s.name for s in roster.robots] == ["robot/r0", "robot/r1"]
    assert [s.name for s in roster.joining] == ["robot/r3"] and roster.elsewhere == ["robot/r2"]
    assert roster.n_robots == 3 and [s.name for s in roster.local_robots] == ["robot/r0", "robot/r1", "robot/r3"]
    r0 = roster.robots[0]
    assert r0.first_incarnation == 2 and r0.incarnation_flag and r0.exits_at_end
    assert r0.argv[-4:] == ["--zenoh-mode", "client", "--user", "robot/r0"]
    assert roster.monitor.argv[-6:-4] == ["--out", str(OUT)] and roster.world.name == "world"
    live = live_spec("sid", 8765, ["--connect", "x"], CREDS)
    assert live.argv[3:] == ["live", "--swarm-id", "sid", "--port", "8765", "--connect", "x",
                             *CREDS.session_flags("cli")]


def test_a_resumed_run_counts_on_from_each_processes_last_incarnation_and_one_machine_drops_hosts():
    rows = {"processes": {"robot/r0": {"incarnations": 3}, "world": {"incarnations": 1}, "bad": {"incarnations": "x"},
                          "odd": 5}}
    assert previous_incarnations(rows) == {"robot/r0": 3, "world": 1}
    assert previous_incarnations(None) == {} and previous_incarnations({}) == {}
    hosted = scenario(2, hosts={"a": {"run": ["robot/r1"]}})
    assert hosted.hosts and not on_one_machine(hosted).hosts
    plain = scenario()
    assert on_one_machine(plain) is plain


PURE = ("deploy._launch_plan", "deploy._run_end", "deploy._child", "deploy._joining", "deploy._specs", "deploy._actions")
SHELLS = {"deploy.supervisor", "deploy._up", "deploy._node", "deploy._forkserver", "deploy._up_report"}


def test_the_plan_and_the_end_of_run_decision_are_pure():
    """Their imports, and those of the deploy modules they import, at any depth: no Zenoh, no
    processes, no shell of deploy's."""
    seen, todo, found = set(), list(PURE), []
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        path = REPO / (mod.replace(".", "/") + ".py")
        for imported in imports_of(path):
            if imported.split(".")[0] in ("zenoh", "subprocess") or imported in SHELLS or imported.endswith("open_bus"):
                found.append(f"{mod} imports {imported}")
            if imported.startswith("deploy.") and (REPO / (imported.replace(".", "/") + ".py")).exists():
                todo.append(imported)
    assert not found, found
