"""A pure two-robot, two-task toy (no world, no bus): robot B takes over robot A's task within
tau + theta/delta_fast after A falls silent, and gives it back when A returns.

The toy world: tasks t1 and t2 recur; a task is pending again `cooldown` seconds after it was
completed. A does t1 in 2 s and t2 in 4 s; B the reverse. Robots broadcast their task every 1/rho
seconds and at once on a completion; as on the real bus, a broadcast of tick t is heard from
tick t+1 on.
"""

import numpy as np

from swarm_bus import ManualClock
from robot_agent.alliance import AllianceCore, AllianceParams, BehaviourSet

TICK = 0.1
DURATION = {"A": {"t1": 2.0, "t2": 4.0}, "B": {"t1": 4.0, "t2": 2.0}}
# Boredom starts the robots: before any trial (no learned knowledge) all their tasks are category
# 2, and a teammate able to do them is present (the seed's prose; see robot_agent/alliance/_core.py).
PARAMS = AllianceParams(tau=3.0, rho=1.0, theta=1.0, mu=5, strategy="III", phase="adaptive", min_delay=1.0,
                        max_delay=4.0, initial_task_time=3.0, boredom_rate=1.0, boredom_threshold=8.0)
COOLDOWN = 5.0


def make_robot(rid, clock):
    sets = [BehaviourSet(f"do_{t}", t, prior_task_time=DURATION[rid][t]) for t in ("t1", "t2")]
    return AllianceCore(rid, sets, PARAMS, clock, np.random.default_rng(1))


def run(kill_at, return_at, end):
    clock = ManualClock()
    robots = {"A": make_robot("A", clock), "B": make_robot("B", clock)}
    alive = {"A": True, "B": True}
    last_done = {"t1": -COOLDOWN, "t2": -COOLDOWN}
    started: dict[str, float] = {}  # robot -> start of its current attempt
    last_cast = {"A": -1e9, "B": -1e9}
    inbox: list[tuple] = []  # broadcasts delivered at the next tick
    log = []  # (time, robot, event)
    last_broadcast = {}
    tick = 0
    while clock.now() < end:
        t = clock.now()
        if abs(t - kill_at) < TICK / 2:
            alive["A"] = False
            started.pop("A", None)
        if abs(t - return_at) < TICK / 2:
            alive["A"] = True
            robots["A"] = make_robot("A", clock)  # restarted: a fresh process, nothing learned
        for msg in inbox:
            sender, task, sent, completion = msg
            for rid, core in robots.items():
                if rid != sender and alive[rid]:
                    core.hear(sender, task, sent)
                    if completion:
                        core.hear_completion(sender, *completion)
        inbox = []
        for rid, core in robots.items():
            if not alive[rid]:
                continue
            pending = {s.name: t - last_done[s.task] >= COOLDOWN for s in core.behaviour_sets}
            completion = None
            active = core.active
            if active is not None:
                task = active[3:]
                if rid not in started:
                    started[rid] = t
                if t - started[rid] >= DURATION[rid][task] - 1e-9:
                    core.complete(active)
                    last_done[task] = t
                    completion = (task, started.pop(rid), t)
                    pending = {s.name: t - last_done[s.task] >= COOLDOWN for s in core.behaviour_sets}
            state = core.step(pending)
            for e in state.events:
                log.append((t, rid, e, dict(state.impatience)))
            if state.active is None:
                started.pop(rid, None)
            if completion or t - last_cast[rid] >= 1 / PARAMS.rho - 1e-9:
                last_cast[rid] = t
                task = state.active[3:] if state.active else ""
                inbox.append((rid, task, t, completion))
                last_broadcast[rid] = t
        tick += 1
        clock.set(tick * TICK)
    return log


def activations(log, robot, set_name):
    return [(t, imp) for t, rid, e, imp in log if rid == robot and e == f"activated {set_name}"]


def test_each_robot_keeps_its_own_task_while_both_live():
    log = run(kill_at=1e9, return_at=1e9, end=60.0)
    assert len(activations(log, "A", "do_t1")) >= 5 and len(activations(log, "B", "do_t2")) >= 5
    assert not activations(log, "A", "do_t2") and not activations(log, "B", "do_t1")


def test_b_takes_over_within_tau_plus_theta_over_delta_fast_and_gives_it_back():
    kill_at, return_at = 30.0, 70.0
    log = run(kill_at=kill_at, return_at=return_at, end=120.0)
    # A's last broadcast before the kill: it broadcasts every 1/rho = 1 s, so at most 1 s before.
    last_heard = max(t for t, rid, e, _ in log if rid == "A" and t < kill_at)
    takeovers = [(t, imp) for t, imp in activations(log, "B", "do_t1") if t > kill_at]
    assert takeovers, "B never took over t1"
    first, impatience = takeovers[0]
    bound = PARAMS.tau + PARAMS.theta / impatience["do_t1"]
    # B may be finishing one trial of its own task (2 s) when A's silence passes tau.
    assert PARAMS.tau <= first - (kill_at - 1.0) and first - kill_at <= bound + DURATION["B"]["t2"] + 2 * TICK, (first, bound)
    assert len([t for t, _ in takeovers if t < return_at]) >= 4  # B keeps doing both tasks
    # A returns: B stops starting t1 once A is present again, and A takes t1 back.
    back = [t for t, _ in activations(log, "A", "do_t1") if t >= return_at]
    assert back and back[0] - return_at <= PARAMS.tau + 1 / PARAMS.rho + PARAMS.max_delay + DURATION["B"]["t1"]
    assert not [t for t, _ in takeovers if t > back[0]]
    assert len(back) >= 4
