"""Property test: whatever the inputs, motivation is never negative, at most one set is ever
active (no other set is at or above theta), and a set whose feedback is off never activates."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm_bus import ManualClock
from robot_agent.alliance import PHASES, STRATEGIES, AllianceCore, AllianceParams, BehaviourSet

SETS = [BehaviourSet("x", "x"), BehaviourSet("y", "y"), BehaviourSet("z", "x", prior_task_time=9.0)]

op = st.one_of(
    st.tuples(st.just("step"), st.floats(0, 6), st.fixed_dictionaries({s.name: st.booleans() for s in SETS})),
    st.tuples(st.just("hear"), st.sampled_from(["B", "C"]), st.sampled_from(["", "x", "y", "w"])),
    st.tuples(st.just("done"), st.sampled_from(["B", "C"]), st.floats(0, 20)),
    st.tuples(st.just("complete"), st.none(), st.none()),
)


@settings(max_examples=150, deadline=None)
@given(st.sampled_from(PHASES), st.sampled_from(STRATEGIES), st.floats(0, 2), st.integers(1, 4),
       st.lists(op, max_size=60), st.integers(0, 2**32 - 1))
def test_motivation_invariants(phase, strategy, boredom_rate, mu, ops, seed):
    clock = ManualClock()
    params = AllianceParams(phase=phase, strategy=strategy, boredom_rate=boredom_rate, boredom_threshold=1.0, mu=mu,
                            tau=2.0, min_delay=0.5, max_delay=3.0, lambda_factor=1.5)
    core = AllianceCore("A", SETS, params, clock, np.random.default_rng(seed))
    for kind, a, b in ops:
        if kind == "step":
            clock.advance(a)
            s = core.step(b)
            assert all(m >= 0 for m in s.motivation.values())
            over = {j for j, m in s.motivation.items() if m >= params.theta}
            assert over <= ({s.active} if s.active else set())
            for j, on in b.items():
                if not on:
                    assert s.active != j
            assert s.active == core.active
        elif kind == "hear":
            core.hear(a, b, clock.now())
        elif kind == "done":
            core.hear_completion(a, "x", clock.now(), clock.now() + b)
        elif core.active is not None:
            core.complete(core.active)
