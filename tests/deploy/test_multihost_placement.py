"""[hosts.NAME] placement: what the validator refuses (exit 2 naming the field), what each
node principal may publish, which reports the monitor takes from a node's key, and a
node's supervisor carrying out the controls of its own processes only."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

import swarm_bus
from deploy.supervisor import ProcessSpec, Supervisor
from swarm_bus import keys, security

CHILD = str(Path(__file__).with_name("deploy_child.py"))
BASE = """
name = "placed"
ticks = 20
[[robots]]
name = "a"
count = 2
[[robots]]
name = "b"
ids = ["b0", "x"]
"""


def load(extra: str) -> swarm_bus.Scenario:
    return swarm_bus.parse_scenario(__import__("tomllib").loads(BASE + extra))


def test_placement_of_groups_robot_ids_and_services():
    sc = load('[hosts.s]\nrun = ["world", "monitor"]\n[hosts.h1]\nrun = ["a"]\n[hosts.h2]\nrun = ["robot/x"]\n')
    assert sc.placement == {"world": "s", "monitor": "s", "robot/a0": "h1", "robot/a1": "h1", "robot/x": "h2"}
    assert sc.processes_on("h1") == ["robot/a0", "robot/a1"] and sc.processes_on("s") == ["world", "monitor"]
    assert load("").placement == {}  # no [hosts]: everything runs where `swarm up` runs


@pytest.mark.parametrize("extra, field, words", [
    ('[hosts.h1]\nrun = ["nobody"]\n', "hosts.h1.run[0]", "is not a group, a robot id, world or monitor"),
    ('[hosts.h1]\nrun = ["a"]\n[hosts.h2]\nrun = ["a1"]\n', "hosts.h2.run[0]", "on two hosts, h1 and h2"),
    ('[hosts.h1]\nrun = ["a", "a0"]\n', "hosts.h1.run[1]", "twice on this host"),
    ('[hosts.h1]\nrun = ["world"]\n[hosts.h2]\nrun = ["world"]\n', "hosts.h2.run[0]", "on two hosts"),
    ('[hosts."bad/name"]\nrun = ["a"]\n', "hosts.bad/name", "letters, digits"),
    ('[hosts.h1]\nrun = []\n', "hosts.h1.run", "expected a list of at least 1"),
    ('[hosts.h1]\nrun = ["a"]\nplace = 1\n', "hosts.h1.place", "unknown key"),
])
def test_a_bad_placement_is_refused_naming_the_field(extra, field, words):
    with pytest.raises(swarm_bus.ScenarioError) as info:
        load(extra)
    assert info.value.field.startswith(field) and words in str(info.value), str(info.value)


def test_a_name_both_group_and_robot_id_must_say_which():
    text = BASE.replace('ids = ["b0", "x"]', 'ids = ["b0", "a"]')
    with pytest.raises(swarm_bus.ScenarioError) as info:
        swarm_bus.parse_scenario(__import__("tomllib").loads(text + '[hosts.h1]\nrun = ["a"]\n'))
    assert info.value.field == "hosts.h1.run[0]" and "write robot/a" in str(info.value)


def test_node_and_up_connect_refuse_bad_input_with_exit_2(tmp_path, capsys):
    from deploy.cli import main

    f = tmp_path / "s.toml"
    f.write_text(BASE + '[hosts.h1]\nrun = ["a"]\n[hosts.s]\nrun = ["world"]\n')
    assert main(["node", str(f), "--host", "nowhere", "--connect", "tcp/127.0.0.1:1", "--insecure"]) == 2
    assert "--host nowhere: not a host of the scenario; its hosts are: h1, s" in capsys.readouterr().err
    assert main(["node", str(f), "--host", "h1", "--connect", "tcp/127.0.0.1:1"]) == 2
    assert "needs --credentials DIR" in capsys.readouterr().err
    assert main(["up", str(f), "--connect", "tcp/127.0.0.1:1", "--insecure", "--out", str(tmp_path / "r")]) == 2
    assert "places world on host s" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()  # nothing started
    g = tmp_path / "g.toml"
    g.write_text(BASE + '[hosts.h1]\nrun = ["nobody"]\n')
    assert main(["node", str(g), "--host", "h1", "--connect", "tcp/127.0.0.1:1", "--insecure"]) == 2
    assert "hosts.h1.run[0]" in capsys.readouterr().err


def test_a_node_may_put_on_its_own_report_key_only():
    g = {x.principal: x for x in security.grants("S", ["r0"], ["lab-a", "lab-b"])}
    assert g["node-lab-a"].puts == (keys.node_report("S", "lab-a"), keys.event("S", "node", "lab-a"))
    assert g["node-lab-a"].tokens == (keys.liveliness("S", "node", "lab-a"),)
    assert keys.supervisor_report("S") not in g["node-lab-a"].puts
    acl = security.access_control("S", ["r0"], "cert_common_names", ["lab-a"])
    rule = next(r for r in acl["rules"] if r["id"] == "put-node-lab-a")
    assert rule["key_exprs"] == list(g["node-lab-a"].puts)
    assert {"id": "node-lab-a", "cert_common_names": ["node-lab-a"]} in acl["subjects"]
    assert security.principal_for("node/lab-a") == "node-lab-a"
    assert keys.parse_node_host("S", keys.node_report("S", "lab-a")) == "lab-a"


def test_the_monitor_takes_a_nodes_report_on_its_hosts_processes_only():
    from monitor._service import MonitorService

    sc = load('[hosts.h1]\nrun = ["a"]\n[hosts.h2]\nrun = ["b"]\n')
    me = SimpleNamespace(swarm_id="S", scenario=sc)
    check = MonitorService._check_node_report
    report = lambda target, src: SimpleNamespace(target=target, src=src)  # noqa: E731
    assert check(me, report("robot/a0", "node/h1"), keys.node_report("S", "h1")) is None
    assert "not placed on host h1" in check(me, report("robot/b0", "node/h1"), keys.node_report("S", "h1"))
    assert "not from the node" in check(me, report("robot/a0", "node/h2"), keys.node_report("S", "h1"))
    assert MonitorService._supervisor_of(me, "robot/b0") == "node/h2"
    assert MonitorService._supervisor_of(me, "world") == "supervisor"


def test_a_nodes_supervisor_carries_out_its_own_processes_controls_only(tmp_path, port, swarm_id):
    from swarm_bus import ProcessControl, ProcessReport, SessionOptions, open_bus

    hub = f"tcp/127.0.0.1:{port}"
    reports: list = []
    got = threading.Condition()

    def on_report(msg, key):
        with got:
            reports.append((key, msg))
            got.notify_all()

    with open_bus(SessionOptions(mode="peer", listen=[hub]), swarm_id, "node/h1") as bus, \
            open_bus(SessionOptions(mode="peer", connect=[hub]), swarm_id, "monitor") as mon:
        mon.subscribe(keys.everything(swarm_id).replace("**", "*/report"), on_report, expect=ProcessReport)
        mon.subscribe(keys.all_node_reports(swarm_id), on_report, expect=ProcessReport)
        s = Supervisor(tmp_path / "logs", bus, swarm_id=swarm_id, stop_timeout=2.0, live_timeout=20,
                       owns={"robot/a0"}.__contains__, report_key=lambda sid: keys.node_report(sid, "h1"))
        try:
            r = s.start(ProcessSpec("robot/a0", [sys.executable, CHILD, "--name", "robot/a0", "--swarm-id", swarm_id,
                                                 "--connect", hub], incarnation_flag=True))
            s.wait_live("robot/a0")
            ctl = keys.supervisor_control(swarm_id)
            mon.publish(ctl, ProcessControl(action="kill", target="robot/b0", request=21))  # another host's
            mon.publish(ctl, ProcessControl(action="kill", target="robot/a0", request=22))
            deadline = time.monotonic() + 20
            with got:
                while not any(m.request == 22 for _, m in reports) and time.monotonic() < deadline:
                    got.wait(0.5)
            time.sleep(0.5)
            with got:
                seen = [(k, m.target, m.event, m.request) for k, m in reports if m.request]
            assert seen == [(keys.node_report(swarm_id, "h1"), "robot/a0", "done", 22)], seen
            assert not r.running and [c["target"] for c in s.controls_done] == ["robot/a0"]
        finally:
            s.close()
