"""One or more tests per formula of seed section 3.1.3, on a ManualClock, with hand-computed values."""

import math

import numpy as np
import pytest

from swarm_bus import ManualClock
from robot_agent.alliance import AllianceCore, AllianceParams, BehaviourSet

X = [BehaviourSet("x", "x")]
XY = [BehaviourSet("x", "x"), BehaviourSet("y", "y")]


def make(sets=X, **params):
    clock = ManualClock()
    core = AllianceCore("A", sets, AllianceParams(**params), clock, np.random.default_rng(0))
    return clock, core


def at(clock, core, t, feedback):
    clock.set(t)
    return core.step(feedback)


# --- robots_present, tau --------------------------------------------------------------
def test_robots_present_drops_a_teammate_silent_for_more_than_tau():
    clock, core = make(tau=3.0)
    core.hear("B", "", 0.0)  # an idle broadcast still proves B alive
    assert at(clock, core, 3.0, {}).robots_present == ["B"]  # silent exactly tau: still present
    state = at(clock, core, 3.5, {})
    assert state.robots_present == [] and "lost B (silent > tau)" in state.events
    core.hear("B", "x", 3.5)
    assert core.robots_present() == ["B"]
    core.hear("A", "x", 3.5)  # its own broadcast echoed back is not a teammate
    assert core.robots_present() == ["B"]


# --- plain ALLIANCE: delta_slow while a teammate does the task, delta_fast after tau --------
def test_teammate_broadcast_slows_impatience_and_silence_over_tau_makes_it_fast():
    clock, core = make(phase="none", tau=3.0, fixed_delta_fast=0.5, fixed_delta_slow=0.1, initial_task_time=100.0)
    fb = {"x": True}
    core.hear("B", "x", 0.0)
    assert at(clock, core, 0.0, fb).motivation["x"] == 0.0  # impatience_reset: B just started x
    expected = 0.0
    for t in (1, 2, 3, 4):
        core.hear("B", "x", float(t))
        s = at(clock, core, float(t), fb)
        expected += 0.1
        assert s.impatience["x"] == pytest.approx(0.1) and s.motivation["x"] == pytest.approx(expected)
    for t in (5, 6, 7):  # B silent since 4 but not yet for more than tau = 3
        s = at(clock, core, float(t), fb)
        expected += 0.1
        assert s.impatience["x"] == pytest.approx(0.1) and s.robots_present == ["B"]
        assert s.motivation["x"] == pytest.approx(expected)
    s = at(clock, core, 8.0, fb)  # silent 4 s > tau: B presumed dead, delta_fast = 0.5
    assert s.robots_present == [] and s.impatience["x"] == pytest.approx(0.5)
    assert s.motivation["x"] == pytest.approx(0.7 + 0.5)
    assert s.active == "x" and "activated x" in s.events


def test_new_teammate_on_the_task_resets_impatience():
    clock, core = make(phase="none", fixed_delta_fast=0.5, fixed_delta_slow=0.1, initial_task_time=100.0)
    fb = {"x": True}
    at(clock, core, 0.0, fb)
    assert at(clock, core, 1.0, fb).motivation["x"] == pytest.approx(0.5)
    core.hear("B", "x", 1.5)
    s = at(clock, core, 2.0, fb)
    assert s.motivation["x"] == 0.0 and "impatience_reset x" in s.events
    s = at(clock, core, 3.0, fb)
    assert s.motivation["x"] == pytest.approx(0.1)  # B keeps x: delta_slow, no further reset
    core.hear("B", "x", 3.0)
    assert at(clock, core, 4.0, fb).motivation["x"] == pytest.approx(0.2)
    core.hear("C", "x", 4.5)  # a second teammate starts x: reset again
    assert at(clock, core, 5.0, fb).motivation["x"] == 0.0


def test_plain_alliance_defaults_and_no_learned_influence():
    # fixed_delta_fast = 0 -> theta/min_delay; category 2 does not zero motivation in plain ALLIANCE.
    clock, core = make(phase="none", theta=2.0, min_delay=4.0)
    core.monitors.record("B", "x", 0.1)  # B known to be much better at x
    core.hear("B", "", 0.0)
    at(clock, core, 0.0, {"x": True})
    s = at(clock, core, 1.0, {"x": True})
    assert s.impatience["x"] == pytest.approx(0.5) and s.motivation["x"] == pytest.approx(0.5)
    assert s.category["x"] == 2


# --- performance monitors, task_time, mu ----------------------------------------------
def test_task_time_is_mean_plus_std_over_last_mu_trials():
    clock, core = make(mu=3, initial_task_time=5.0)
    assert at(clock, core, 0.0, {}).task_times == {"A:x": 5.0}  # prior before any trial
    for d in (1.0, 2.0, 3.0):
        core.hear_completion("B", "x", 10.0, 10.0 + d)
    assert core.task_time("B", "x") == pytest.approx(2.0 + math.sqrt(2 / 3))
    core.hear_completion("B", "x", 20.0, 30.0)  # rolls the 1.0 out: [2, 3, 10]
    assert core.monitors.trials("B", "x") == [2.0, 3.0, 10.0]
    assert core.task_time("B", "x") == pytest.approx(5.0 + math.sqrt(38 / 3))
    core.hear_completion("B", "z", 0.0, 1.0)  # a task A cannot do is not tracked
    state = at(clock, core, 1.0, {})
    assert state.task_times == {"A:x": 5.0, "B:x": pytest.approx(5.0 + math.sqrt(38 / 3))}


def test_complete_records_activation_to_now_and_resets():
    clock, core = make(min_delay=2.0, max_delay=2.0)  # alone: delta_fast = theta/2
    at(clock, core, 0.0, {"x": True})
    at(clock, core, 1.0, {"x": True})
    assert at(clock, core, 2.0, {"x": True}).active == "x"
    clock.set(5.5)
    core.complete("x")
    assert core.active is None and core.monitors.trials("A", "x") == [3.5]
    s = core.step({"x": True})  # same instant: the suppressed time before the completion does not count
    assert s.motivation["x"] == 0.0 and s.active is None
    assert "completed x in 3.500s" in s.events
    assert at(clock, core, 6.5, {"x": True}).motivation["x"] == pytest.approx(0.5)


# --- delta_fast, high/low, scale_factor, task_category, boredom, learned_robot_influence ---
def test_delta_fast_by_category_with_scale_factor():
    clock, core = make(XY, min_delay=1.0, max_delay=10.0, boredom_rate=0.5, boredom_threshold=1.0)
    for d in (2.0, 4.0):
        core.monitors.record("A", "x", d)  # A:x = 3 + 1 = 4
    core.monitors.record("A", "y", 10.0)  # A:y = 10
    core.monitors.record("B", "x", 1.0)  # B:x = 1
    core.monitors.record("B", "y", 20.0)  # B:y = 20
    core.hear("B", "", 0.0)
    at(clock, core, 0.0, {"x": True, "y": True})
    s = at(clock, core, 1.0, {"x": True, "y": True})
    # high = 20, low = 1, scale_factor = 9/19
    assert s.category == {"x": 2, "y": 1}
    assert s.impatience["x"] == pytest.approx(1 / (1 + 3 * 9 / 19))  # category 2: min_delay + (4-1)*sf
    assert s.impatience["y"] == pytest.approx(1 / (10 - 9 * 9 / 19))  # category 1: max_delay - (10-1)*sf
    assert s.boredom == pytest.approx(0.5)
    assert s.motivation["x"] == 0.0  # learned_robot_influence: category 2 and not bored
    assert s.motivation["y"] == pytest.approx(19 / 109)
    s = at(clock, core, 2.0, {"x": True, "y": True})  # boredom reaches its threshold: B is ignored
    assert s.boredom == pytest.approx(1.0) and s.motivation["x"] == pytest.approx(19 / 46)


def test_category_two_when_a_teammate_is_doing_the_task_and_scale_factor_guard():
    clock, core = make(min_delay=2.0, max_delay=8.0)
    core.hear("B", "x", 0.0)
    s = at(clock, core, 0.5, {"x": True})
    assert s.category["x"] == 2  # equal task times (guard: high == low -> scale_factor 0) but B is on x
    assert s.task_times == {"A:x": 5.0}
    clock2, alone = make(min_delay=2.0, max_delay=8.0)
    # no learned knowledge yet: category 2 (the seed's prose), theta/min_delay
    assert at(clock2, alone, 1.0, {"x": True}).category["x"] == 2
    assert at(clock2, alone, 1.0, {"x": True}).impatience["x"] == pytest.approx(1 / 2)
    alone.monitors.record("A", "x", 5.0)  # one trial: the formula decides, category 1 alone
    assert at(clock2, alone, 1.0, {"x": True}).impatience["x"] == pytest.approx(1 / 8)  # category 1: theta/max_delay


def test_boredom_resets_while_a_set_is_active():
    clock, core = make(XY, boredom_rate=1.0, min_delay=1.0, max_delay=1.0)
    at(clock, core, 0.0, {})
    assert at(clock, core, 0.5, {}).boredom == pytest.approx(0.5)
    s = at(clock, core, 1.5, {"x": True})
    assert s.active == "x" and s.boredom == 0.0
    assert at(clock, core, 2.0, {"x": True}).boredom == 0.0


# --- delta_slow(k) = theta/phi(k); strategies II vs III ----------------------------------
def _slow_setup(strategy):
    clock, core = make(strategy=strategy, tau=3.0, min_delay=1.0, max_delay=10.0)
    for d in (2.0, 4.0):
        core.monitors.record("A", "x", d)  # A:x = 4
    core.monitors.record("B", "x", 10.0)  # B:x = 10
    return clock, core


@pytest.mark.parametrize("strategy, rate_at_1, rate_at_5", [("III", 0.1, 0.1), ("II", 0.25, 1.0), ("I", 0.25, 1.0)])
def test_delta_slow_phi_per_strategy(strategy, rate_at_1, rate_at_5):
    clock, core = _slow_setup(strategy)
    for t in range(0, 6):
        core.hear("B", "x", float(t))
        s = at(clock, core, float(t), {"x": True})
        if t == 1:
            assert s.impatience["x"] == pytest.approx(rate_at_1)
    # t = 5: B's attempt is 5 s old. III: phi = B's 10 s, still slow. II/I: phi = A's own 4 s,
    # exceeded -> delta_fast = theta/(min_delay + (4 - 4) * 1.5) = 1.0 (category 2: B is on x).
    assert s.impatience["x"] == pytest.approx(rate_at_5)


def _yield_time(strategy, lambda_factor=3.0, teammate=True):
    clock, core = make(strategy=strategy, tau=3.0, min_delay=1.0, max_delay=1.0, lambda_factor=lambda_factor)
    for d in (2.0, 4.0):
        core.monitors.record("A", "x", d)  # A:x = 4
    core.hear_completion("B", "x", 0.0, 10.0)  # B:x = 10
    at(clock, core, 0.0, {"x": True})
    assert at(clock, core, 1.0, {"x": True}).active == "x"  # alone: delta_fast = 1/s
    for t in range(2, 40):
        if teammate:
            core.hear("B", "x", float(t) - 0.5)
        s = at(clock, core, float(t), {"x": True})
        if s.active is None:
            assert s.acquiescence["x"] == 0 and s.motivation["x"] == 0.0
            return t, s.events
    return None, []


def test_acquiescence_psi_strategy_III_yields_after_own_task_time():
    t, events = _yield_time("III")
    assert t == 6 and any(e.startswith("acquiesced x to B") for e in events)  # active 5 s > psi = A:x = 4


def test_acquiescence_psi_strategy_II_yields_after_best_present_time():
    t, events = _yield_time("II")
    assert t == 12 and any(e.startswith("acquiesced x to B") for e in events)  # active 11 s > psi = B:x = 10


def test_acquiescence_lambda_gives_up_regardless():
    t, events = _yield_time("III", lambda_factor=2.0, teammate=False)  # lambda = 2 x 4 = 8
    assert t == 10 and any(e.startswith("gave up x") for e in events)
    assert _yield_time("III", lambda_factor=0.0, teammate=False)[0] is None  # 0 = never give up


def test_strategy_I_ignores_teammates_task_times():
    clock, core = make(strategy="I", min_delay=1.0, max_delay=10.0)
    core.monitors.record("B", "x", 0.5)  # B much better: strategies II/III would make x category 2
    core.hear("B", "", 0.0)
    s = at(clock, core, 1.0, {"x": True})
    assert s.category["x"] == 1 and s.motivation["x"] == pytest.approx(0.1)
    clock, core = make(strategy="III", min_delay=1.0, max_delay=10.0)
    core.monitors.record("B", "x", 0.5)
    core.hear("B", "", 0.0)
    s = at(clock, core, 1.0, {"x": True})
    assert s.category["x"] == 2 and s.motivation["x"] == 0.0


# --- sensory feedback, activity suppression ----------------------------------------------
def test_feedback_off_zeroes_and_deactivates():
    clock, core = make(XY, min_delay=1.0, max_delay=1.0)
    s = at(clock, core, 0.5, {"x": True, "y": False})
    assert s.motivation == {"x": 0.5, "y": 0.0}
    s = at(clock, core, 1.0, {"x": True, "y": True})
    assert s.active == "x" and s.motivation["y"] == 0.0  # activity suppression
    s = at(clock, core, 3.0, {"x": True, "y": True})
    assert s.active == "x" and s.motivation["y"] == 0.0
    s = at(clock, core, 3.5, {"x": False, "y": True})
    assert s.active is None and s.motivation["x"] == 0.0 and "deactivated x (feedback off)" in s.events


# --- L-ALLIANCE action selection ---------------------------------------------------------
def test_category_1_longest_task_first():
    clock, core = make(XY, min_delay=1.0, max_delay=10.0)
    core.monitors.record("A", "x", 2.0)
    core.monitors.record("A", "y", 6.0)
    s = at(clock, core, 100.0, {"x": True, "y": True})  # both cross theta in one step
    assert s.category == {"x": 1, "y": 1} and s.active == "y"


def test_category_2_shortest_task_first():
    clock, core = make(XY, min_delay=1.0, max_delay=10.0, boredom_rate=1.0, boredom_threshold=0.0)
    core.monitors.record("A", "x", 2.0)
    core.monitors.record("A", "y", 6.0)
    core.monitors.record("B", "x", 1.0)
    core.monitors.record("B", "y", 1.0)
    core.hear("B", "", 99.0)
    s = at(clock, core, 100.0, {"x": True, "y": True})
    assert s.category == {"x": 2, "y": 2} and s.active == "x"


# --- active learning phase ----------------------------------------------------------------
def test_active_phase_random_increment_scaled_by_dt():
    clock, core = make(XY, phase="active", theta=2.0, rho=0.5)  # increment period 1/rho = 2 s
    expected_rng = np.random.default_rng(0)
    s = at(clock, core, 0.5, {"x": True, "y": True})
    ux, uy = expected_rng.random(), expected_rng.random()
    assert s.motivation["x"] == pytest.approx(2.0 * ux * 0.5 / 2.0)
    assert s.motivation["y"] == pytest.approx(2.0 * uy * 0.5 / 2.0)
    assert s.impatience["x"] == pytest.approx(0.5)  # mean rate theta/2 per period


def test_active_phase_learning_impatience_and_maximal_patience():
    clock, core = make(XY, phase="active", tau=3.0, random_increment_period=0.1)
    core.hear("B", "x", 0.0)
    for t in (0.5, 1.0, 2.0):  # B executes x (its latest broadcast names it)
        core.hear("B", "x", t)
        s = at(clock, core, t, {"x": True, "y": False})
        assert s.motivation["x"] == 0.0 and s.active is None
    core.hear("B", "", 2.5)  # B went idle: x is no longer being executed by any other robot
    s = at(clock, core, 3.0, {"x": True, "y": False})
    assert s.active == "x"
    # Minimally acquiescent: a teammate on x and lambda long past do not make A give up.
    for t in range(5, 60):
        core.hear("C", "x", float(t))
        s = at(clock, core, float(t), {"x": True, "y": False})
        assert s.active == "x"


# --- a per-robot task (CMOMMT's track): no teammate's broadcast concerns this robot's instance ---
@pytest.mark.parametrize("phase", ["adaptive", "none"])
def test_a_per_robot_task_is_neither_slowed_reset_nor_yielded_by_teammates_doing_theirs(phase):
    own = [BehaviourSet("x", "x", per_robot=True)]
    clock, core = make(own, phase=phase, tau=3.0, min_delay=1.0, max_delay=10.0, initial_task_time=5.0,
                       lambda_factor=0.0, boredom_threshold=1e9)
    fb = {"x": True}
    states = []
    for t in range(0, 21):  # B and C start a new episode of x every second, and can do x themselves
        for mate, on in (("B", t % 2 == 0), ("C", t % 2 == 1)):
            core.hear(mate, "x" if on else "", float(t), tasks={"x"})
        states.append(at(clock, core, float(t), fb))
    assert all(s.impatience["x"] == pytest.approx(1.0) for s in states[1:])  # delta_fast = theta / min_delay
    assert states[1].active == "x" and states[1].motivation["x"] == pytest.approx(1.0)  # activated after 1 s
    assert all(s.active == "x" for s in states[1:])  # no yield (psi) to the teammates doing theirs
    assert not any("impatience_reset" in e or "acquiesced" in e for s in states for e in s.events)


def test_per_robot_must_agree_between_sets_of_one_task():
    with pytest.raises(ValueError, match="per_robot"):
        make([BehaviourSet("x1", "x", per_robot=True), BehaviourSet("x2", "x")])
