"""Broken scenarios, each with the exact message the validator gives.

Every case is a change to BASE (three robots r0..r2, 50 ticks). ``schema`` says
whether the published JSON Schema can express the rule: True cases must be
rejected by it too; False cases are rules between tables (or NaN, which JSON
cannot hold), which only the validator catches.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any

import swarm_bus

# every controller installed here (ours, and e.g. examples/spin-controller's when CI installs it)
INSTALLED = ", ".join(repr(n) for n in swarm_bus.controller_names())
BASE: dict[str, Any] = {"name": "t", "ticks": 50, "robots": [{"name": "r", "count": 3}]}
R3 = "robots are: r0, r1, r2"


@dataclass(frozen=True)
class Case:
    id: str
    change: dict  # top-level keys replaced in BASE
    message: str  # str(ScenarioError) exactly
    schema: bool  # the JSON Schema rejects it too
    issue: bool = False  # listed in issue 14, gap 2

    def raw(self) -> dict:
        raw = copy.deepcopy(BASE)
        raw.update(copy.deepcopy(self.change))
        return raw


def fault(**f) -> dict:
    return {"faults": [{"at": 5, **f}]}


def group(**g) -> dict:
    return {"robots": [{"name": "r", "count": 3, **g}]}


F = "scenario field"
CASES = [
    # --- issue 14, gap 2 ---------------------------------------------------------------------
    Case("fault names an unknown robot", fault(kind="kill", target="r9"),
         f"{F} 'faults[0].target': unknown robot 'r9'; {R3}", False, True),
    Case("partition names an unknown id", fault(kind="partition", params={"groups": [["r0"], ["x7"]]}),
         f"{F} 'faults[0].params.groups[1]': unknown robot 'x7'; {R3}", False, True),
    Case("loss probability above 1", fault(kind="loss", params={"probability": 1.5}),
         f"{F} 'faults[0].params.probability': 1.5 is above the maximum 1.0 (allowed: 0 to 1)", True, True),
    Case("unknown fault param", fault(kind="kill", target="r0", params={"signal": 9}),
         f"{F} 'faults[0].params.signal': unknown key; allowed keys here are: none (this kind takes no params)", True, True),
    Case("impairment rule with an unknown field", {"bus": {"impairments": [{"loss": 0.1, "drop": 0.2}]}},
         f"{F} 'bus.impairments[0].drop': unknown key; allowed keys here are: block, burst, dst, duplicate, id, "
         "jitter, key, latency, loss, src", True, True),
    Case("obstacle of the wrong type", {"world": {"obstacles": [[0, 0, 100]]}},
         f"{F} 'world.obstacles[0]': expected a table, got array [0, 0, 100]", True, True),
    Case("missing policy file", group(controller="lazyq", policy="no-such-policy.npz"),
         f"{F} 'robots[0].policy': policy file 'no-such-policy.npz' does not exist (paths are relative to CWD)", False, True),
    Case("min_delay above max_delay", {"alliance": {"min_delay": 5.0, "max_delay": 2.0}},
         f"{F} 'robots[0].alliance.min_delay': 5 is above max_delay 2; allowed: 0 to max_delay", False, True),
    Case("junk controller_params", group(controller_params={"junk": 1}),
         f"{F} 'robots[0].controller_params.junk': unknown key; allowed keys here are: arena_radius, covered_search, "
         "do1, do2, do3, dr1, dr2, match_radius, predictive_range, robot_size, search_gain, search_turn_probability, "
         "shared_weight, wall_margin, weight_rule (a parameter of controller 'a-cmommt')", True, True),
    Case("no robots at all", {"robots": []},
         f"{F} 'robots': no robots at all; give at least one [[robots]] group with count >= 1 or ids", True, True),
    Case("NaN start pose", group(start=[[float("nan"), 0.0]]),
         f"{F} 'robots[0].start[0][0]': nan is not a finite number; allowed: -5e+06 to 5e+06", False, True),
    Case("65-character robot id", {"robots": [{"name": "r", "ids": ["r" * 65]}]},
         f"{F} 'robots[0].ids[0]': '{'r' * 65}' is 65 characters long; at most 64 are allowed", True, True),
    Case("arena radius 1e9", {"world": {"arena_radius": 1e9}},
         f"{F} 'world.arena_radius': 1000000000.0 is above the maximum 5000000.0 (allowed: 1 to 5e+06)", True, True),
    Case("sensing_range 2e7", {"world": {"sensing_range": 2e7}},
         f"{F} 'world.sensing_range': 20000000.0 is above the maximum 10000000.0 (allowed: 0 to 1e+07)", True, True),
    Case("latency beyond the wire limit", fault(kind="latency", params={"latency": 2e6}),
         f"{F} 'faults[0].params.latency': 2000000.0 is above the maximum 1000000.0 (allowed: 0 to 1e+06)", True, True),
    Case("fault at tick == ticks", {"faults": [{"at": 50, "kind": "kill", "target": "r0"}]},
         f"{F} 'faults[0].at': 50 is not before the end of the run; allowed: 0 <= at < ticks (50)", False, True),
    Case("name starting with '-'", {"name": "-rf"},
         f"{F} 'name': '-rf' is not allowed: letters, digits, '_', '-' and '.', not starting with '-' or '.' "
         "(it names runs/<name>-<time>/ and the swarm id)", True, True),
    Case("name escaping runs/", {"name": "../../tmp/x"},
         f"{F} 'name': '../../tmp/x' is not allowed: letters, digits, '_', '-' and '.', not starting with '-' or '.' "
         "(it names runs/<name>-<time>/ and the swarm id)", True, True),
    # --- our own ---------------------------------------------------------------------------------
    Case("unknown fault kind", fault(kind="explode", target="r0"),
         f"{F} 'faults[0].kind': 'explode' is not allowed; allowed values are 'kill', 'stop', 'pause', 'resume', "
         "'restart', 'replace', 'loss', 'latency', 'partition', 'heal', 'degrade', 'world-kill', 'monitor-kill', "
         "'router', 'join'", True),
    Case("robot id used twice", {"robots": [{"name": "r", "count": 3}, {"name": "x", "ids": ["r1"]}]},
         f"{F} 'robots[1].ids': robot id 'r1' is used twice (also in robots[0])", False),
    Case("start pose outside the arena", group(start=[[6000.0, 0.0]]),
         f"{F} 'robots[0].start[0]': [6000, 0] is outside the arena (a disc of radius 5000 around the origin)", False),
    Case("degraded sensing range the wire refuses", fault(kind="degrade", target="r1", params={"sensing_range": 2e7}),
         f"{F} 'faults[0].params.sensing_range': 20000000.0 is above the maximum 1000000.0 (allowed: 0 to 1e+06)", True),
    Case("max_speed beyond a Command's limit", {"bodies": {"cmommt": {"max_speed": 2e6}}},
         f"{F} 'bodies.cmommt.max_speed': 2000000.0 is above the maximum 1000000.0 (allowed: 0 to 1e+06)", True),
    Case("run clock beyond the wire's time", {"ticks": 10_000_000, "tick_seconds": 2.0},
         f"{F} 'ticks': 10000000 ticks of 2 s reach 2e+07 s of run clock; the wire carries at most 1e+07 s", False),
    Case("duration on a fault that cannot be undone", fault(kind="heal", duration=10),
         f"{F} 'faults[0].duration': unknown key; allowed keys here are: at, params, target", True),
    Case("replace with an unknown body", fault(kind="replace", target="r0", params={"body": "tank"}),
         f"{F} 'faults[0].params.body': unknown body 'tank'; allowed values are 'cmommt', 'genghis', 'r2'", False),
    Case("world-kill aimed at a robot", fault(kind="world-kill", target="r0"),
         f"{F} 'faults[0].target': 'r0' is not allowed; allowed values are '', 'world'", False),
    Case("robot in two partition groups", fault(kind="partition", params={"groups": [["r0", "r1"], ["r1", "r2"]]}),
         f"{F} 'faults[0].params.groups[1]': robot 'r1' is in two groups (also in groups[0])", False),
    Case("loss with nothing to lose", fault(kind="loss", params={"dst": ["r1"]}),
         f"{F} 'faults[0].params': loss needs probability (0 to 1) and/or burst", False),
    Case("theta beyond what an Activity carries", {"alliance": {"theta": 1e8}},
         f"{F} 'alliance.theta': 100000000.0 is above the maximum 10000000.0 (allowed: 1e-09 to 1e+07)", True),
    Case("unknown controller", group(controller="smart"),
         f"{F} 'robots[0].controller': unknown controller 'smart'; allowed values are {INSTALLED}, "
         "or a 'package.module:factory'", True),
    Case("parameters of an unknown controller", {"controllers": {"smart": {"iq": 200}}},
         f"{F} 'controllers.smart': unknown controller 'smart'; allowed values are {INSTALLED}, "
         "or a 'package.module:factory'", True),
    Case("bad value in [controllers.NAME]", {"controllers": {"a-cmommt": {"weight_rule": "all"}}},
         f"{F} 'controllers.a-cmommt.weight_rule': 'all' is not allowed; allowed values are 'closer', "
         "'count', 'nearby', 'shared' (a parameter of controller 'a-cmommt')", True),
    Case("every group empty", {"robots": [{"name": "r", "count": 0}]},
         f"{F} 'robots': no robots at all; give at least one [[robots]] group with count >= 1 or ids", False),
    Case("unknown key in a group's alliance", group(alliance={"tua": 2.0}),
         f"{F} 'robots[0].alliance.tua': unknown key; allowed keys here are: boredom_rate, boredom_threshold, broadcast_phase, "
         "fixed_delta_fast, fixed_delta_slow, fixed_lambda, fixed_psi, initial_task_time, lambda_factor, learn_teammates, liveness, max_delay, "
         "min_delay, mu, phase, random_increment_period, rho, sensor_timeout, strategy, tau, theta", True),
    Case("a boolean for ticks", {"ticks": True},
         f"{F} 'ticks': expected an integer, got bool True", True),
    Case("robot id that is not a key chunk", {"robots": [{"name": "r", "ids": ["r/1"]}]},
         f"{F} 'robots[0].ids[0]': 'r/1' is not allowed: letters, digits, '_' and '-' only", True),
    Case("generated ids longer than the wire's", {"robots": [{"name": "g" * 64, "count": 2}]},
         f"{F} 'robots[0].name': robot ids {'g' * 64}0..{'g' * 64}1 would be longer than the 64 characters the wire "
         "allows", False),
    Case("more start poses than robots", group(start=[[0, 0], [1, 1], [2, 2], [3, 3]]),
         f"{F} 'robots[0].start': 4 start poses for 3 robots", False),
    Case("kill of two robots at once", fault(kind="kill", target="r0,r1"),
         f"{F} 'faults[0].target': kill takes exactly one robot id, got 2", False),
    Case("loss on an unknown receiver", fault(kind="loss", params={"probability": 0.2, "dst": ["r0", "q"]}),
         f"{F} 'faults[0].params.dst': unknown robot 'q'; {R3}", False),
    Case("body of an unknown type", group(body="tank"),
         f"{F} 'robots[0].body': unknown body 'tank'; allowed values are 'cmommt', 'genghis', 'r2'", False),
    Case("fault without a kind", {"faults": [{"at": 3, "target": "r0"}]},
         f"{F} 'faults[0].kind': is required; allowed values are 'kill', 'stop', 'pause', 'resume', 'restart', "
         "'replace', 'loss', 'latency', 'partition', 'heal', 'degrade', 'world-kill', 'monitor-kill', 'router', "
         "'join'", True),
    Case("targets beyond the wire's payload cap", {"world": {"targets": 100_000}},
         f"{F} 'world.targets': 100000 targets and 3 robots make a Truth message of 1900218 bytes; the wire's "
         "payload cap is 1048576 bytes", False),
    Case("a robot that joins twice", {"faults": [{"at": 3, "kind": "join", "target": "r2"},
                                                 {"at": 9, "kind": "join", "target": "r2"}]},
         f"{F} 'faults[1].target': robot 'r2' joins twice (also in faults[0])", False),
    Case("join of an undeclared robot", fault(kind="join", target="GENGHIS"),
         f"{F} 'faults[0].target': join needs a robot id declared in [[robots]], got 'GENGHIS'; {R3}", False),
    Case("router fault aimed at a robot", fault(kind="router", target="r0"),
         f"{F} 'faults[0].target': 'r0' is not allowed; allowed values are '', 'router'", False),
    Case("router down longer than a held barrier allows", fault(kind="router", params={"restart_after": 30}),
         f"{F} 'faults[0].params.restart_after': 30 is above the maximum 10.0 (allowed: 0 to 10)", True),
    Case("router outage longer than the world holds a barrier",
         {**fault(kind="router", params={"restart_after": 8}), "monitor": {"barrier_timeout": 15.0}},
         f"{F} 'faults[0].params.restart_after': 8 s plus monitor.fault_timeout 10 s reach monitor.barrier_timeout "
         "15 s; a lockstep barrier holds through the outage, so allowed: restart_after < barrier_timeout - fault_timeout",
         False),
]
