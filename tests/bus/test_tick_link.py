"""swarm_bus.TickLink: a lockstep sensors or command link decided at physical arrival, by the
seeded draw of the message's tick (pure: no Zenoh)."""

from __future__ import annotations

from swarm_bus import Command, ImpairmentEngine, Sensors, TickLink, keys, restamped

KEY = keys.command("s", "r1")


def link(rules, receiver="world", src="robot/r1", key=KEY, seed=3) -> TickLink:
    return TickLink(ImpairmentEngine(receiver, seed=seed, lockstep=True, rules=rules), src, key)


def cmd(t: int) -> Command:
    return Command(robot="r1", tick=t, speed=float(t))


def test_without_rules_each_message_is_delivered_at_its_own_tick():
    ln = link([])
    for t in range(5):
        ln.arrive(cmd(t))
        assert ln.deliver(t).tick == t


def test_latency_delivers_each_message_its_ticks_later_and_nothing_before():
    ln = link([{"id": "lat", "latency": 3}])
    got = []
    for t in range(10):
        ln.arrive(cmd(t))
        c = ln.deliver(t)
        got.append(None if c is None else c.tick)
    assert got == [None, None, None, 0, 1, 2, 3, 4, 5, 6]


def test_loss_is_the_engine_draw_of_the_tick_and_the_same_for_a_resend():
    rules = [{"id": "l", "loss": 0.5}]
    ln = link(rules)
    lost = []
    for t in range(200):
        ln.arrive(cmd(t))
        ln.arrive(cmd(t))  # a repeat of the tick (a resend) changes nothing
        if ln.deliver(t) is None:
            lost.append(t)
    assert 60 < len(lost) < 140
    again = ImpairmentEngine("world", seed=3, lockstep=True, rules=rules)
    assert lost == [t for t in range(200) if not again.decide_tick("robot/r1", KEY, t)]
    assert ln.counts["dropped"] == len(lost) and ln.counts["repeated"] == 200
    other = link(rules, seed=4)
    assert [t for t in range(200) if not (other.arrive(cmd(t)) or other.deliver(t))] != lost  # the seed decides


def test_a_late_copy_older_than_what_was_taken_is_stale():
    ln = link([])
    ln.arrive(cmd(5))
    assert ln.deliver(5).tick == 5
    ln._in_flight.append((6, -1, cmd(4)))  # an older message falling due later (jitter)
    ln.arrive(cmd(6))
    assert ln.deliver(6).tick == 6 and ln.counts["stale"] == 1
    ln._in_flight.append((7, -1, cmd(3)))
    assert ln.deliver(7) is None  # only a stale copy: nothing new this tick


def test_a_gilbert_elliott_state_steps_once_per_tick_whatever_the_repeats():
    burst = [{"id": "b", "burst": {"p_enter": 0.3, "p_exit": 0.3}}]
    once, twice = link(burst), link(burst)
    a, b = [], []
    for t in range(100):
        once.arrive(cmd(t))
        a.append(once.deliver(t) is None)
        for _ in range(3):
            twice.arrive(cmd(t))
            twice.engine.decide_tick("robot/r1", KEY, t)  # a resend decided again: the cache answers
        b.append(twice.deliver(t) is None)
    assert a == b and 10 < sum(a) < 90


def test_a_rule_change_at_tick_T_redraws_only_ticks_from_T():
    engine = ImpairmentEngine("world", seed=1, lockstep=True, rules=[])
    assert engine.decide_tick("robot/r1", KEY, 10) == [0.0]
    engine.apply("add", [{"id": "all", "loss": 1.0}], tick=10)
    assert engine.decide_tick("robot/r1", KEY, 10) == []  # decided before the control came: drawn again
    assert engine.decide_tick("robot/r1", KEY, 9) == [0.0]  # before the rule's tick: untouched


def test_the_link_counts_into_its_bus_tally():
    class Tally:
        def __init__(self):
            from collections import Counter

            self.dropped, self.delayed_count, self.duplicated = Counter(), Counter(), Counter()

    tally = Tally()
    ln = TickLink(ImpairmentEngine("world", seed=1, lockstep=True, rules=[{"id": "l", "loss": 1.0}]), "robot/r1", KEY,
                  "command", tally=tally)
    ln.arrive(cmd(0))
    assert tally.dropped["command"] == 1


def test_delayed_sensors_are_stamped_with_the_tick_they_are_acted_on():
    old = Sensors(robot="r1", tick=3, time=0.3, pose=[1.0, 2.0, 0.0], sensing_range=10.0, targets=[[1.0, 1.0]])
    now = Sensors(robot="r1", tick=6, time=0.6, pose=[5.0, 5.0, 0.0], sensing_range=10.0, activity_seqs={"r2": 4})
    s = restamped(old, now)
    assert (s.tick, s.time, s.pose, s.targets, s.activity_seqs) == (6, 0.6, [1.0, 2.0, 0.0], [[1.0, 1.0]], {"r2": 4})
    assert restamped(now, now) is now


def test_deliver_all_takes_each_links_delivery_of_the_tick_and_leaves_out_the_empty_ones():
    from swarm_bus import deliver_all

    class _Link:
        def __init__(self, in_flight, message):
            self.in_flight, self.message, self.asked = in_flight, message, []

        def deliver(self, tick):
            self.asked.append(tick)
            return self.message

    links = {"r0": _Link(True, "c0"), "r1": _Link(True, None), "r2": _Link(False, "never asked")}
    assert deliver_all(links, 7) == {"r0": "c0"}
    assert links["r0"].asked == [7] and links["r2"].asked == []
