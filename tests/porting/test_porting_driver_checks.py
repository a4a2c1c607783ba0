"""The driver checks on made-up timelines (pure: no bus, no wall time)."""

from __future__ import annotations

import math

from deploy._driver_checks import (CHECKS, Limits, Observation, Sample, angle_difference, evaluate, percentile,
                                   report, settle_time)

LIM = Limits(speed=5.0)  # the timeline's robot moves 5 units a tick


def timeline(period=0.1, jitter=None, move_effect_after=1, stop_after=1, silence_after=2, restart_after=0.3,
             bad_every=0, token=True, gone_after=1, heard_while_gone=True) -> Observation:
    """A driver as the script sees it: a sample every `period` s, moving while the script
    commands a move (from `move_effect_after` samples on), and so on; `gone_after` samples
    still moving once the agent's token went away, heard only if `heard_while_gone`."""
    obs = Observation(robot="r0")
    durations = {"listen": 1.5, "move": 1.0, "stop": 1.1, "move2": 0.6, "silence": 2.0, "move3": 0.6, "gap": 1.1,
                 "restart": restart_after + 0.05, "restart_move": 1.0, "end": 0.5}
    t = 0.0
    for phase, d in durations.items():
        obs.phase_starts[phase] = t
        t += d
    obs.finished = t
    obs.last_command = {"move2": obs.phase_starts["silence"] - 0.05}
    if token:
        obs.tokens.append((0.05, "world", True))
    x, tick, now, k = 0.0, 0, 0.0, 0
    counters = {}
    while now < obs.finished:
        phase = [p for p, s in obs.phase_starts.items() if s <= now][-1]
        n = counters[phase] = counters.get(phase, -1) + 1
        moving = ((phase == "move" and n >= move_effect_after)
                  or (phase == "stop" and n < stop_after)
                  or phase == "move2"
                  or (phase == "silence" and n < silence_after)
                  or phase == "move3"
                  or (phase == "gap" and n < gone_after)
                  or (phase == "restart_move" and n >= 1))
        if moving:
            x += 5.0
        present = (phase != "gap" or heard_while_gone) and not (phase == "restart" and now - obs.phase_starts["restart"] < restart_after)
        if present:
            err = "field 'pose[0]': nan is not a finite number" if bad_every and tick % bad_every == bad_every - 1 else None
            obs.samples.append(Sample(now, phase, "r0", tick, None if err else (x, 0.0, 0.0), err))
        tick += 1
        k += 1
        step = period if jitter is None else period * (1 - jitter if k % 2 else 1 + jitter)
        now = round(now + step, 9)
    return obs


def failed(obs, limits=LIM):
    return [r.name for r in evaluate(obs, limits) if not r.passed]


def test_a_good_driver_passes_every_check():
    results = evaluate(timeline(), LIM)
    assert [r.name for r in results] == list(CHECKS)
    assert all(r.passed for r in results), [r for r in results if not r.passed]


def test_each_fault_fails_its_own_check():
    assert failed(timeline(bad_every=4)) == ["schema"]
    assert failed(timeline(period=0.2)) == ["rate"]
    assert failed(timeline(jitter=0.7)) == ["jitter"]
    assert failed(timeline(move_effect_after=8)) == ["latency"]
    assert failed(timeline(stop_after=100)) == ["stop"]
    assert failed(timeline(silence_after=100)) == ["silence"]
    assert failed(timeline(token=False)) == ["liveliness"]
    assert failed(timeline(restart_after=10)) == ["restart"]
    assert failed(timeline(gone_after=100)) == ["agent-gone"]
    assert failed(timeline(gone_after=100, heard_while_gone=False)) == ["agent-gone"]


def test_agent_gone_is_judged_while_heard_and_by_the_pose_after_a_silence():
    heard = {r.name: r for r in evaluate(timeline(gone_after=3), LIM)}["agent-gone"]
    assert heard.passed and math.isclose(heard.value, 0.2)  # its third sample after the loss is its last move
    slow = {r.name: r for r in evaluate(timeline(gone_after=7), LIM)}["agent-gone"]
    assert not slow.passed and "went away" in slow.detail
    silent = {r.name: r for r in evaluate(timeline(heard_while_gone=False), LIM)}["agent-gone"]
    assert silent.passed and silent.value == 5.0 and silent.limit == 30.0 + LIM.position_noise
    # silent while gone and never back: nothing to judge by, so it cannot pass
    nothing = timeline(heard_while_gone=False)
    nothing.samples = [s for s in nothing.samples if s.t < nothing.phase_starts["gap"]]
    assert "agent-gone" in failed(nothing)


def test_limits_are_the_thresholds():
    # the last move at the 8th sample (0.7 s) fails the default 0.5 s and passes a 0.8 s limit
    slow_stop = timeline(stop_after=8)
    assert failed(slow_stop) == ["stop"]
    assert failed(slow_stop, Limits(stop_timeout=0.8)) == []
    # odometry noise below position_noise is standing still
    noisy = timeline()
    for i, s in enumerate(noisy.samples):
        if s.pose is not None:
            s.pose = (s.pose[0] + (0.0005 if i % 2 else 0.0), 0.0, 0.0)
    assert failed(noisy) == []
    assert "stop" in failed(noisy, Limits(position_noise=1e-4))


def test_a_wrong_robot_or_backwards_ticks_fail_schema():
    obs = timeline()
    obs.samples[3].robot = "r1"
    assert failed(obs) == ["schema"]
    obs = timeline()
    obs.samples[5].tick = obs.samples[4].tick
    res = {r.name: r for r in evaluate(obs, LIM)}
    assert not res["schema"].passed and "did not advance" in res["schema"].detail


def test_a_token_lost_during_the_test_fails_liveliness():
    obs = timeline()
    obs.tokens.append((3.0, "world", False))
    assert failed(obs) == ["liveliness"]


def test_small_pieces():
    assert math.isclose(angle_difference(3.1, -3.1), 2 * math.pi - 6.2)
    assert percentile([1, 2, 3, 4, 5], 0.5) == 3 and percentile([0, 10], 0.9) == 9
    s = [Sample(i * 0.1, "stop", pose=(p, 0.0, 0.0)) for i, p in enumerate([0, 5, 10, 10, 10])]
    assert settle_time(s, LIM) == 0.2
    assert settle_time(s[:3], LIM) is None


def test_report_names_the_failures():
    rep = report(timeline(period=0.2), LIM, evaluate(timeline(period=0.2), LIM))
    assert rep["passed"] is False and rep["failed"] == ["rate"]
    assert {c["name"] for c in rep["checks"]} == set(CHECKS) and rep["limits"]["rate_hz"] == 10.0
