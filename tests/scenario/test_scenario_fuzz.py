"""Whatever a scenario file holds, the validator answers with a ScenarioError (the CLI's
exit 2) or a scenario: never another exception, which would be a traceback."""

from __future__ import annotations

import copy
import json
import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import swarm_bus
from deploy import _scenarios

SHIPPED = [tomllib.loads(_scenarios.find_scenario(n).read_text()) for n in _scenarios.shipped()]
KEYS = ["name", "ticks", "at", "kind", "target", "params", "probability", "groups", "world", "robots", "count",
        "ids", "start", "controller", "controller_params", "alliance", "min_delay", "bus", "impairments", "loss",
        "faults", "bodies", "max_speed", "obstacles", "x", "radius", "duration", "dst", "burst", "junk"]
leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=True),
                 st.text(max_size=80), st.sampled_from(["r0", "r1,r2", "kill", "loss", "a-cmommt", "-x", "../y"]))
value = st.recursive(leaf, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                   st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=8),
                                                                   inner, max_size=4)), max_leaves=12)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw):
    raw = copy.deepcopy(draw(st.sampled_from(SHIPPED)))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(list(_paths(raw))))
        new = draw(value)
        if not path:
            continue
        node = raw
        for step in path[:-1]:
            node = node[step]
        if draw(st.booleans()) and isinstance(node, dict):
            node[draw(st.sampled_from(KEYS))] = new  # a new (or replaced) key beside it
        else:
            node[path[-1]] = new
    return raw


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_any_mutation_of_a_shipped_scenario_is_accepted_or_refused_cleanly(raw):
    try:
        sc = swarm_bus.parse_scenario(raw)
    except swarm_bus.ScenarioError as e:
        assert str(e).startswith(f"scenario field {e.field!r}: ")
        return
    again = swarm_bus.parse_scenario(json.loads(json.dumps(sc.raw)))  # what a child process reads
    assert again.robot_ids == sc.robot_ids and again.faults == sc.faults
