"""swarm router, swarm compose and swarm sim."""

from __future__ import annotations

import json
import signal
import threading
import time

import pytest

from deploy import _scenarios
from deploy._compose import compose_document
from deploy._simcmd import mean_ci95
from deploy.cli import main
from tests.helpers import wait_until


@pytest.mark.integration
def test_router_routes_between_clients_and_stops_on_sigterm(spawn, port, swarm_id):
    from swarm_bus import SessionOptions, keys, open_session

    ep = f"tcp/127.0.0.1:{port}"
    router = spawn("deploy.cli", "router", "--listen", ep, "--swarm-id", swarm_id, "--insecure", name="router")
    client = SessionOptions(mode="client", connect=[ep], connect_timeout_ms=-1)
    got = threading.Event()
    seen_router = threading.Event()
    with open_session(client) as a, open_session(client) as b:
        b.liveliness().declare_subscriber(keys.liveliness(swarm_id, "router"),
                                          lambda s: seen_router.set(), history=True)
        sub = b.declare_subscriber(f"{keys.prefix(swarm_id)}/ping", lambda s: got.set())
        assert seen_router.wait(10), "the router declares alive/router for its swarm"
        deadline = time.monotonic() + 10
        while not got.is_set() and time.monotonic() < deadline:
            a.put(f"{keys.prefix(swarm_id)}/ping", b"x")
            got.wait(0.1)
        assert got.is_set(), "a message from one client reached the other through the router"
        sub.undeclare()
    router.send_signal(signal.SIGTERM)
    assert router.wait(10) == 0
    assert "listening on" in spawn.log(router)


def test_compose_names_every_process_with_its_arguments(tmp_path, capsys):
    out = tmp_path / "compose.yaml"
    assert main(["compose", "cmommt-paper", "--scale", "r=4", "-o", str(out), "--swarm-id", "fleet"]) == 0
    doc = json.loads(out.read_text())  # JSON is YAML: any compose implementation reads it
    services = doc["services"]
    assert set(services) == {"router", "world", "monitor", "robot-r0", "robot-r1", "robot-r2", "robot-r3"}
    scen = json.loads(doc["configs"]["scenario"]["content"])
    assert scen["robots"][0]["count"] == 4
    for name, s in services.items():
        cmd = s["command"]
        assert "deploy/Dockerfile" == s["build"]["dockerfile"]
        if name == "router":
            assert cmd[:4] == ["python", "-m", "deploy.cli", "router"] and "tls/0.0.0.0:7447" in cmd
            assert cmd[cmd.index("--credentials") + 1] == "/run/secrets/swarm"
            continue
        module = {"world": "world_service", "monitor": "monitor"}.get(name, "robot_agent")
        assert cmd[:3] == ["python", "-m", module]
        arg = dict(zip(cmd[3::2], cmd[4::2]))
        assert arg["--swarm-id"] == "fleet" and arg["--scenario"] == "/etc/swarm/scenario.json"
        assert arg["--zenoh-mode"] == "client" and arg["--connect"] == "tls/router:7447" and arg["--connect-timeout-ms"] == "-1"
        # its own credential only, as compose secrets made next to the file
        principal = "robot-" + arg["--id"] if module == "robot_agent" else name
        assert arg["--user"] == principal and arg["--tls-cert"] == f"/run/secrets/swarm/{principal}.crt"
        assert {m["target"] for m in s["secrets"]} == {f"/run/secrets/swarm/{principal}.{x}" for x in ("password", "crt", "key")} \
            | {"/run/secrets/swarm/ca.pem"}
        for m in s["secrets"]:
            assert (out.parent / doc["secrets"][m["source"]]["file"]).is_file()
        assert s["configs"][0]["target"] == "/etc/swarm/scenario.json"
        assert "router" in s["depends_on"]
        if module == "robot_agent":
            assert arg["--id"] == name.removeprefix("robot-")  # explicit ids, no replica numbers
        else:
            assert arg["--out"] == "/runs"
    # the build context points from the file's folder back to the repository
    assert (out.parent / services["world"]["build"]["context"] / "deploy" / "Dockerfile").exists()
    capsys.readouterr()
    assert main(["compose", "cmommt-chaos"]) == 0
    assert len(json.loads(capsys.readouterr().out)["services"]) == 13


def test_compose_document_uses_the_scenario_robots():
    doc = compose_document(_scenarios.resolve("cmommt-paper", scale=["r=2"]))
    assert [k for k in doc["services"] if k.startswith("robot-")] == ["robot-r0", "robot-r1"]


def test_ci95_is_a_t_interval():
    m, (lo, hi) = mean_ci95([0.5, 0.6, 0.7])
    assert m == pytest.approx(0.6) and (hi - lo) / 2 == pytest.approx(4.303 * 0.1 / 3 ** 0.5, rel=1e-3)
    assert mean_ci95([0.4]) == (0.4, [0.4, 0.4])


def test_sim_over_seeds_writes_mean_and_interval(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["sim", "cmommt-paper", "--seed", "5", "--seeds", "2", "--ticks", "60", "--out", str(out), "--no-progress"]) == 0
    # two seeds: t is 12.7, the printed line gives no interval (the report keeps its field)
    line = next(ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("observed fraction over 2"))
    assert line.endswith("(n < 3: no interval)") and "95%" not in line, line
    rep = json.loads((out / "report.json").read_text())
    c = rep["cmommt"]
    assert rep["seeds"] == [5, 6] and len(rep["per_seed"]) == 2
    assert c["observed_fraction_per_seed"] == [p["report"]["cmommt"]["observed_fraction"] for p in rep["per_seed"]]
    lo, hi = c["observed_fraction_ci95"]
    assert lo <= c["observed_fraction_mean"] <= hi
    one = tmp_path / "one"
    assert main(["sim", "cmommt-paper", "--seed", "5", "--ticks", "60", "--out", str(one), "--no-progress"]) == 0
    rep1 = json.loads((one / "report.json").read_text())
    # K = 1: the fields of swarm up's report (the monitor's builder), plus the interval
    for key in ("scenario", "seed", "cmommt", "faults", "detections", "robots"):
        assert key in rep1
    assert rep1["cmommt"]["observed_fraction"] == rep["per_seed"][0]["report"]["cmommt"]["observed_fraction"]
    assert (one / "scenario.json").exists()


def test_trace_and_fault_go_to_the_monitor_untouched(monkeypatch):
    import monitor

    calls = []
    monkeypatch.setattr(monitor, "trace_main", lambda argv: calls.append(("trace", argv)) or 0)
    monkeypatch.setattr(monitor, "fault_main", lambda argv: calls.append(("fault", argv)) or 4)
    assert main(["trace", "run/trace.rec", "--kind", "truth"]) == 0
    assert main(["fault", "kill", "r3", "--swarm-id", "x", "--help-me"]) == 4
    assert calls == [("trace", ["run/trace.rec", "--kind", "truth"]), ("fault", ["kill", "r3", "--swarm-id", "x", "--help-me"])]
