"""A robot the supervisor restarts after a run-time impairment starts with the rules in force
(as deploy/sim.py gives them to a restarted robot): the supervisor's bus hears every
ImpairmentControl, and the restart passes each rule in force as --impair."""

from __future__ import annotations

import sys

import pytest

from deploy.supervisor import ProcessSpec, Supervisor
from robot_agent._process import parser as robot_parser
from robot_agent._process import rules_in_force
from swarm_bus import ImpairmentControl, ImpairmentEngine, SessionOptions, impairment_rules_from_args, keys, open_bus
from tests.helpers import wait_until

# A child that only sleeps: its command line is what the test reads.
SLEEPER = "import sys, time; time.sleep(60)"


def _impair_flags(argv: list[str]) -> list[str]:
    return [argv[i + 1] for i, a in enumerate(argv) if a == "--impair"]


@pytest.mark.integration
def test_restart_after_a_run_time_loss_rule_passes_it_to_the_new_incarnation(tmp_path, port, swarm_id):
    hub = f"tcp/127.0.0.1:{port}"
    loss = {"id": "loss20", "src": ["robot/*"], "dst": ["robot/*"], "key": "robot/*/activity", "loss": 0.2}
    cut = {"id": "cut", "src": ["robot/r1"], "dst": ["robot/r2"], "block": True}
    with open_bus(SessionOptions(mode="peer", listen=[hub]), swarm_id, "supervisor", lockstep=True) as bus, \
            open_bus(SessionOptions(mode="peer", connect=[hub]), swarm_id, "monitor") as mon:
        s = Supervisor(tmp_path / "logs", bus, swarm_id=swarm_id, stop_timeout=2.0, live_timeout=5)
        try:
            spec = ProcessSpec("robot/r7", [sys.executable, "-c", SLEEPER, "--id", "r7"], incarnation_flag=True)
            c = s.start(spec)
            assert _impair_flags(c.argv()) == []  # nothing in force at the first start
            # Connect first: a control published before the peers meet is simply lost.
            wait_until(lambda: len(list(mon.session.info.peers_zid())) >= 1, 10, what="peers connected")
            ctl = keys.impairment(swarm_id)
            mon.publish(ctl, ImpairmentControl(op="add", rules=[loss, cut], tick=500))
            mon.publish(ctl, ImpairmentControl(op="remove", rules=[{"id": "cut"}], tick=550))
            wait_until(lambda: [r["id"] for r in bus.impairment.rules] == ["loss20"], 10, what="controls applied")
            s.restart("robot/r7", wait_live=False)
            assert c.incarnation == 1
            flags = _impair_flags(c.argv())
            assert len(flags) == 1, c.argv()
            # ... and the robot process turns them into its bus's rules (the scenario's first).
            args = robot_parser().parse_args(["--id", "r7", "--scenario", "x.toml", "--swarm-id", swarm_id,
                                              *sum((["--impair", f] for f in flags), [])])
            rules = rules_in_force([{"id": "base", "latency": 1}], impairment_rules_from_args(args))
            assert [r["id"] for r in rules] == ["base", "loss20"]
            engine = ImpairmentEngine("robot/r7", seed=3, lockstep=True, rules=rules)
            key = keys.activity(swarm_id, "r2")
            drops = sum(not engine.decide("robot/r2", key, q, tick=600) for q in range(1, 2001))
            assert 300 < drops < 500  # 20 percent of 2000, the rule really is in force
            assert "--impair" in (tmp_path / "logs" / "robot-r7.log").read_text()
        finally:
            s.close()


def test_a_flag_rule_replaces_a_scenario_rule_of_the_same_id():
    rules = rules_in_force([{"id": "a", "loss": 0.1}, {"latency": 2}], [{"id": "a", "loss": 0.5}, {"id": "a", "loss": 0.6}])
    assert rules == [{"latency": 2}, {"id": "a", "loss": 0.6}]
