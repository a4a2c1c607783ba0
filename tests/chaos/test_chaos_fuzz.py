"""Fuzzing: generated and mutated messages of every kind through the codec and every
process's handlers (world, monitor, robot shell and brain, supervisor, launcher). No
exception escapes (a handler that raised is counted by the bus: that count must stay 0),
and each message that does not decode is counted once by each receiver.

300 per kind here (30 drawn by hypothesis, each with 9 byte-level mutants); ``make chaos`` (SWARM_CHAOS=long) runs 10,000 per kind.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.chaos.fuzz_tools import KINDS, Receivers, feed, mutants, payloads, valid_messages

LONG = os.environ.get("SWARM_CHAOS") == "long"
PER_KIND = int(os.environ.get("SWARM_FUZZ_EXAMPLES", "10000" if LONG else "300"))
MUTANTS = 9  # byte-level mutants fed after each drawn payload: 10 messages per hypothesis example


@pytest.fixture(scope="module")
def receivers(tmp_path_factory):
    import robot_agent._shell as process

    saved = process.SYNC_WAIT
    process.SYNC_WAIT = 0.0  # the robot's bounded wait for listed broadcasts: none arrive here
    rx = Receivers(tmp_path_factory.mktemp("fuzz"))
    try:
        yield rx
    finally:
        process.SYNC_WAIT = saved
        rx.close()


@pytest.mark.parametrize("kind", KINDS)
def test_fuzzed_messages_are_dropped_and_counted_or_handled_never_raise(kind, receivers):
    counts = {"valid": 0, "invalid": 0}

    @settings(max_examples=PER_KIND // (MUTANTS + 1), deadline=None, database=None, derandomize=not LONG,
              suppress_health_check=list(HealthCheck))
    @given(data=payloads(kind), seed=st.integers(0, 2**32))
    def run(data, seed):
        for payload in [data, *mutants(data, seed, MUTANTS)]:
            counts["valid" if feed(receivers, kind, payload) else "invalid"] += 1
            assert receivers.errors() == 0, f"a {kind} handler raised: {payload!r}"

    run()
    assert counts["valid"] + counts["invalid"] >= PER_KIND, counts
    assert counts["invalid"] > 0, counts  # the generator does make bad messages
    assert feed(receivers, kind, _valid_bytes(kind))  # and the receivers still take a good one


def _valid_bytes(kind: str) -> bytes:
    from swarm_bus import encode

    return encode(valid_messages()[kind], src="robot/r1", seq=1)
