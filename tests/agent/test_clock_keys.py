"""The world's Clock(tick) goes on a key of its own (keys.tick_clock) that a lockstep robot does
not subscribe to: its sensors carry every tick, so that clock only woke each robot once a
tick (N deliveries a tick). Real: `swarm up` over Zenoh, the processes' own bus counters."""

from __future__ import annotations

import pytest

from swarm_bus import BARRIER_STRIDE, keys
from tests.helpers import run_swarm_up, stopping_bus_stats

TICKS = 60
SCENARIO = f"""
name = "clock-keys"
ticks = {TICKS}
seed = 4
[world]
targets = 3
[[robots]]
name = "r"
count = 3
[monitor]
plots = false
"""


def test_the_clock_keys_split_the_phases():
    assert keys.tick_clock("s").startswith(keys.clock("s") + "/")
    assert keys.all_clocks("s") == keys.clock("s") + "/**"  # ** matches zero chunks: both keys


@pytest.mark.integration
def test_a_lockstep_robot_hears_the_barrier_and_end_clocks_not_one_a_tick(tmp_path):
    sc = tmp_path / "clock-keys.toml"
    sc.write_text(SCENARIO)
    out = tmp_path / "run"
    code, text = run_swarm_up(str(sc), "--out", str(out), timeout=240)
    assert code == 0, text
    robot = stopping_bus_stats(out / "logs", "robot-r0")["by_kind"]["received"].get("clock", 0)
    # the barriers (one every BARRIER_STRIDE ticks at most apart: often fewer), the end, and the
    # launcher's relay of it; before the split it was one a tick, TICKS + 1
    assert 1 <= robot <= TICKS // 2, robot
    assert robot < TICKS // BARRIER_STRIDE + 10, robot
