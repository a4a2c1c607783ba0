"""Impairment maths (pure, no Zenoh): loss, Gilbert-Elliott bursts, duplication,
latency/jitter, partitions, rule validation and lockstep determinism."""

from __future__ import annotations

import pytest

from swarm_bus import ImpairmentEngine, partition_rules, validate_rule
from swarm_bus._impairment import is_exempt

KEY = "swarm/s1/robot/r2/activity"
N = 100_000


def _outcomes(engine: ImpairmentEngine, n: int = N, src: str = "robot/r2", key: str = KEY, tick=None) -> list[list[float]]:
    return [engine.decide(src, key, seq, 0.0, tick=tick) for seq in range(1, n + 1)]


@pytest.mark.parametrize("lockstep", [True, False])
@pytest.mark.parametrize("loss", [0.05, 0.3])
def test_loss_rate_within_one_point(lockstep, loss):
    e = ImpairmentEngine("robot/r1", seed=11, lockstep=lockstep, rules=[{"id": "l", "loss": loss}])
    dropped = sum(1 for d in _outcomes(e) if not d)
    assert abs(dropped / N - loss) < 0.01
    assert e.dropped_by_rule["l"] == dropped


@pytest.mark.parametrize("lockstep", [True, False])
def test_gilbert_elliott_bursts(lockstep):
    p_enter, p_exit = 0.02, 0.25
    e = ImpairmentEngine("robot/r1", seed=5, lockstep=lockstep,
                         rules=[{"id": "b", "burst": {"p_enter": p_enter, "p_exit": p_exit, "loss_bad": 1.0, "loss_good": 0.0}}])
    lost = [not d for d in _outcomes(e)]
    bursts, run = [], 0
    for x in lost:
        if x:
            run += 1
        elif run:
            bursts.append(run)
            run = 0
    stationary = p_enter / (p_enter + p_exit)
    assert abs(sum(lost) / N - stationary) < 0.01
    mean_burst = sum(bursts) / len(bursts)
    assert abs(mean_burst - 1 / p_exit) < 0.25, mean_burst  # geometric, mean 1/p_exit = 4
    # Bursty, not independent: P(loss | previous lost) is 1 - p_exit, far above the mean rate.
    after_loss = [b for a, b in zip(lost, lost[1:]) if a]
    assert abs(sum(after_loss) / len(after_loss) - (1 - p_exit)) < 0.02


def test_gilbert_elliott_partial_loss_in_each_state():
    b = {"p_enter": 0.1, "p_exit": 0.1, "loss_bad": 0.5, "loss_good": 0.1}
    e = ImpairmentEngine("world", seed=2, lockstep=True, rules=[{"id": "b", "burst": b}])
    rate = sum(1 for d in _outcomes(e) if not d) / N
    assert abs(rate - (0.5 * 0.5 + 0.5 * 0.1)) < 0.01


@pytest.mark.parametrize("lockstep", [True, False])
def test_duplication_rate(lockstep):
    e = ImpairmentEngine("robot/r1", seed=3, lockstep=lockstep, rules=[{"id": "d", "duplicate": 0.2}])
    copies = [len(d) for d in _outcomes(e)]
    assert set(copies) == {1, 2}
    assert abs(copies.count(2) / N - 0.2) < 0.01


def test_realtime_latency_and_jitter_distribution():
    e = ImpairmentEngine("robot/r1", seed=4, rules=[{"id": "lat", "latency": 0.05, "jitter": 0.02}])
    delays = [d[0] for d in _outcomes(e, 50_000)]
    assert min(delays) >= 0.03 - 1e-12 and max(delays) <= 0.07 + 1e-12  # uniform in latency +- jitter
    mean = sum(delays) / len(delays)
    var = sum((x - mean) ** 2 for x in delays) / len(delays)
    assert abs(mean - 0.05) < 0.0005
    assert abs(var - 0.02 ** 2 / 3) < 0.2 * 0.02 ** 2 / 3  # variance of U(-j, j) is j^2/3
    # Jitter never makes a negative delay.
    e2 = ImpairmentEngine("robot/r1", seed=4, rules=[{"id": "lat", "latency": 0.001, "jitter": 0.01}])
    assert min(d[0] for d in _outcomes(e2, 5000)) >= 0.0


def test_lockstep_delays_are_whole_ticks():
    e = ImpairmentEngine("robot/r1", seed=4, lockstep=True, rules=[{"id": "lat", "latency": 2, "jitter": 1}])
    delays = [d[0] for d in _outcomes(e, 30_000)]
    assert set(delays) == {1.0, 2.0, 3.0}
    assert abs(sum(delays) / len(delays) - 2.0) < 0.02
    fixed = ImpairmentEngine("robot/r1", seed=4, lockstep=True, rules=[{"id": "lat", "latency": 3}])
    assert {d[0] for d in _outcomes(fixed, 1000)} == {3.0}


def test_duplicate_copies_get_their_own_jitter():
    e = ImpairmentEngine("robot/r1", seed=8, rules=[{"id": "x", "duplicate": 1.0, "latency": 0.1, "jitter": 0.05}])
    pairs = [d for d in _outcomes(e, 2000)]
    assert all(len(p) == 2 for p in pairs)
    assert sum(1 for a, b in pairs if a != b) > 1900


def test_rules_match_src_dst_and_key():
    rules = [{"id": "a", "src": "robot/r2", "dst": ["robot/r1", "world"], "key": "robot/*/activity", "loss": 1.0}]
    here = ImpairmentEngine("robot/r1", rules=rules)
    assert here.decide("robot/r2", KEY, 1) == []
    assert here.decide("robot/r3", "swarm/s1/robot/r3/activity", 1) == [0.0]  # other sender
    assert here.decide("robot/r2", "swarm/s1/robot/r2/command", 1) == [0.0]  # other key
    assert ImpairmentEngine("world", rules=rules).decide("robot/r2", KEY, 1) == []
    elsewhere = ImpairmentEngine("robot/r3", rules=rules)
    assert not elsewhere.active  # dst does not match: near-zero cost
    assert elsewhere.decide("robot/r2", KEY, 1) == [0.0]
    # Bare robot ids and globs name robot processes.
    bare = ImpairmentEngine("robot/r1", rules=[{"id": "b", "src": "r2", "dst": "r*", "block": True}])
    assert bare.decide("robot/r2", KEY, 1) == [] and bare.decide("world", KEY, 1) == [0.0]


def test_partition_isolates_exactly_the_named_groups():
    names = ["robot/r0", "robot/r1", "robot/r2", "robot/r3", "world"]
    rules = partition_rules("p", [["r0", "r1"], ["r2"]])
    hears = {(dst, src): ImpairmentEngine(dst, rules=rules).decide(src, "swarm/s/robot/x/activity", 1) != []
             for dst in names for src in names if src != dst}
    for (dst, src), heard in hears.items():
        group = {"robot/r0": 0, "robot/r1": 0, "robot/r2": 1}
        cut = dst in group and src in group and group[dst] != group[src]
        assert heard == (not cut), (dst, src)


def test_oneway_partition():
    rules = partition_rules("p", [["r0"], ["r1", "r2"]], oneway=True)
    assert ImpairmentEngine("robot/r0", rules=rules).decide("robot/r1", KEY, 1) == []
    assert ImpairmentEngine("robot/r1", rules=rules).decide("robot/r0", KEY, 1) == [0.0]
    assert ImpairmentEngine("robot/r2", rules=rules).decide("robot/r1", KEY, 1) == [0.0]


def test_apply_ops_and_heal_by_id():
    e = ImpairmentEngine("robot/r1")
    assert not e.active
    e.apply("add", partition_rules("p", [["r1"], ["r2"]]))
    e.apply("add", [{"id": "l", "loss": 0.5}])
    assert e.active and {r["id"] for r in e.rules} == {"p", "l"}
    e.apply("remove", ["p"])
    assert [r["id"] for r in e.rules] == ["l"]
    e.apply("set", [{"id": "x", "block": True}])
    assert [r["id"] for r in e.rules] == ["x"] and e.decide("robot/r2", KEY, 1) == []
    e.apply("clear")
    assert not e.active and e.decide("robot/r2", KEY, 1) == [0.0]
    with pytest.raises(ValueError, match="allowed values are set, add, remove, clear"):
        e.apply("heal", [])


def test_a_bad_rule_changes_nothing():
    e = ImpairmentEngine("robot/r1", rules=[{"id": "keep", "loss": 0.1}])
    with pytest.raises(ValueError):
        e.apply("set", [{"id": "ok", "loss": 0.2}, {"id": "bad", "loss": 2}])
    assert [r["id"] for r in e.rules] == ["keep"]


@pytest.mark.parametrize("rule, message", [
    ({"id": "x", "loss": 1.5}, "field 'loss': 1.5 is not a probability; allowed values are numbers in [0, 1]"),
    ({"id": "x", "loss": "high"}, "field 'loss'"),
    ({"id": "x", "loss": float("nan")}, "field 'loss'"),
    ({"id": "x", "latency": -1}, "field 'latency': -1; allowed values are numbers in [0, 1e6]"),
    ({"id": "x", "jitter": True}, "field 'jitter'"),
    ({"id": "x", "duplicate": 2}, "field 'duplicate'"),
    ({"id": "x", "block": "yes"}, "field 'block': 'yes'; allowed values are true, false"),
    ({"id": "x", "src": 3}, "field 'src'"),
    ({"id": "x", "dst": []}, "field 'dst'"),
    ({"id": "x", "key": ""}, "field 'key'"),
    ({"id": "x", "los": 0.1}, "unknown field 'los'; allowed fields are id, src, dst, key, loss, burst"),
    ({"id": "x", "burst": {"p_enter": 0.1}}, "field 'burst.p_exit': is required"),
    ({"id": "x", "burst": {"p_enter": 0.1, "p_exit": 1.2}}, "field 'burst.p_exit'"),
    ({"id": "x", "burst": {"p_enter": 0.1, "p_exit": 0.2, "lossbad": 1}}, "field 'burst.lossbad': unknown; allowed fields are p_enter, p_exit, loss_bad, loss_good"),
    ({"id": 5}, "field 'id'"),
    ("loss", "expected a map"),
])
def test_rule_validation_names_field_and_allowed_values(rule, message):
    with pytest.raises(ValueError) as err:
        validate_rule(rule)
    assert message in str(err.value)


def test_lockstep_is_deterministic_across_engines_and_swarms():
    rules = [{"id": "mix", "loss": 0.2, "duplicate": 0.1, "latency": 1, "jitter": 1,
              "burst": {"p_enter": 0.05, "p_exit": 0.3}}]
    a = ImpairmentEngine("robot/r1", seed=42, lockstep=True, rules=rules)
    b = ImpairmentEngine("robot/r1", seed=42, lockstep=True, rules=rules)
    run_a = _outcomes(a, 5000)
    # A rerun in another swarm id (another test run) replays the same decisions.
    assert run_a == _outcomes(b, 5000, key="swarm/other/robot/r2/activity")
    assert run_a != _outcomes(ImpairmentEngine("robot/r1", seed=43, lockstep=True, rules=rules), 5000)
    assert run_a != _outcomes(ImpairmentEngine("robot/r3", seed=42, lockstep=True, rules=rules), 5000)


def test_lockstep_decision_depends_on_the_message_not_the_order():
    rules = [{"id": "l", "loss": 0.5}]
    a = ImpairmentEngine("robot/r1", seed=1, lockstep=True, rules=rules)
    b = ImpairmentEngine("robot/r1", seed=1, lockstep=True, rules=rules)
    seqs = list(range(1, 500))
    forward = {s: a.decide("robot/r2", KEY, s) for s in seqs}
    backward = {s: b.decide("robot/r2", KEY, s) for s in reversed(seqs)}
    assert forward == backward


def test_realtime_is_seeded():
    rules = [{"id": "l", "loss": 0.5, "latency": 0.1, "jitter": 0.05}]
    same = [_outcomes(ImpairmentEngine("robot/r1", seed=9, rules=rules), 2000) for _ in range(2)]
    assert same[0] == same[1]
    assert same[0] != _outcomes(ImpairmentEngine("robot/r1", seed=10, rules=rules), 2000)


def test_lockstep_change_applies_from_its_tick():
    e = ImpairmentEngine("robot/r1", seed=1, lockstep=True)
    e.apply("add", [{"id": "cut", "block": True}], tick=10)
    assert e.decide("robot/r2", KEY, 1, tick=9) == [0.0]  # in flight from before the change
    assert e.decide("robot/r2", KEY, 2, tick=10) == []
    e.apply("remove", ["cut"], tick=20)
    assert e.decide("robot/r2", KEY, 3, tick=15) == [] and e.decide("robot/r2", KEY, 4, tick=20) == [0.0]


def test_exempt_kinds_and_roles():
    assert is_exempt("impairment", "robot/r1") and is_exempt("barrier_ack", "world")
    assert is_exempt("activity", "monitor") and is_exempt("sensors", "supervisor") and is_exempt("event", "cli")
    assert not is_exempt("activity", "robot/r1") and not is_exempt("sensors", "world")


def test_no_matching_rule_is_cheap():
    """A receiver no rule concerns does no per-message work beyond a lookup: the bus skips
    decide() (not active), and decide() itself draws nothing. Checked by what it does, not by
    a time bound (bench/bus.py measures the cost; a timed unit test fails on a loaded machine)."""
    e = ImpairmentEngine("robot/r1", rules=[{"id": "other", "dst": "world", "loss": 1.0}])

    def no_draw(*args):
        raise AssertionError("a draw for a message no rule concerns")

    e._hashed = e._drawn = no_draw
    assert not e.active
    assert all(e.decide("robot/r2", KEY, s) == [0.0] for s in range(1000)) and e.decisions == 0
    # the ablation: a rule that does concern it draws
    e.apply("set", [{"id": "mine", "dst": "robot/r1", "loss": 0.5}])
    try:
        e.decide("robot/r2", KEY, 1)
    except AssertionError:
        pass
    else:
        raise AssertionError("a concerning rule made no draw")
