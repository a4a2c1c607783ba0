"""bench/protocol_skeleton.py's tick spread: the slowest tick of each broadcast cycle is the one
that says whether the skeleton itself keeps a realtime period."""

from __future__ import annotations

from tests.helpers import bench_module


def _skeleton():
    return bench_module("protocol_skeleton")


def test_the_spread_takes_each_cycles_slowest_tick():
    # two cycles of 4 ticks: the broadcast tick is the second of each (0.2 s, then 0.1 s)
    spread = _skeleton().tick_spread([0.001, 0.2, 0.002, 0.001, 0.003, 0.1, 0.001, 0.002], every=4)
    assert spread == {"p50": 2.0, "max": 200.0, "slowest_per_cycle_mean": 150.0}


def test_an_unfinished_cycle_is_left_out_and_no_ticks_give_none():
    sk = _skeleton()
    assert sk.tick_spread([0.001, 0.002, 0.5], every=2)["slowest_per_cycle_mean"] == 2.0
    assert sk.tick_spread([], every=10) == {"p50": None, "max": None, "slowest_per_cycle_mean": None}
