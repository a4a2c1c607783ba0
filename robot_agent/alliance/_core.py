"""The ALLIANCE / L-ALLIANCE motivational core of one robot (seed section 3.1.3).

Formula by formula, with the choices made where the seed is silent. i is this
robot, j one of its behaviour sets, k a teammate, t = clock.now() at a step.

Time. Motivation is updated once per ``step()``, with dt = t - (time of the
previous step, or of construction, or of the latest ``begin()``). A robot's brain
calls ``begin()`` just before its first step: a process restarted mid-run builds
its core before its first sensors, when its clock still reads 0, and nothing
may accrue for the time before it existed. The seed's per-iteration increments become rates per second:
adaptive/plain ALLIANCE add impatience_ij(t) * dt (impatience rates are
theta/seconds); the active phase adds theta * U(0,1) * dt / increment_period
(increment_period = 1/rho unless set), so a set takes on average two periods
to reach theta whatever the tick length.

comm_received(i,k,j,t1,t2): kept as, per teammate k, the last time k was heard
naming each task, the start of k's current *episode* on a task, and whether k
ever named it. ``hear()`` times must be on this robot's clock (the brain passes
the receipt time: in lockstep the tick at which the broadcast is handed over,
one after the sender's tick).

Performing. comm_received(i,k,j,t-tau,t) = 1 is read as "k's latest broadcast,
heard within tau, names j". The seed's robots broadcast their *current* action,
so k's later broadcast naming another task, or none (the broadcast that carries
a completion names none), says k no longer performs j. Read literally (any
message about j in the last tau), a teammate that finished a push would still
count as pushing for tau seconds after its completion broadcast, and the
teammate waiting at the other end would take that end at delta_fast.

robots_present(i,t) = teammates heard within tau: t - last_heard <= tau (a
silence of more than tau removes one). Broadcasts naming no task ("" = idle)
still count: they prove the teammate is alive.

Episodes. The seed writes comm_received(i,k,j,0,t-phi) = 0 ("k's first message
about j is younger than phi") and impatience_reset as "k's first message about j
arrived in the last step". Read over the whole run, a recurring task (every push
of the box) would let a teammate's first push ever disable delta_slow and reset
forever. We read "first message" as the first of k's current episode on j: a run
of broadcasts naming j with no gap over tau and no other task named in between.
So impatience_reset fires whenever a teammate (re)starts the task, and delta_slow
toward k holds for phi_ij(k) seconds of each of k's attempts.

learning_impatience (active phase): 0 while a present teammate performs task j
(see Performing), i.e. the seed's prose ("tasks currently not being executed
by any other robot"). The formula's window (0, t) - ever - deadlocks a recurring
mission: once each robot has done every task once, every task is some live
teammate's and nobody acts again (seen in box pushing).

task_time_i(k,j) "as measured by r_i": r_i cannot see k's behaviour sets, only
its broadcasts. A trial of task j runs from the activation of the behaviour set
to the completion of the task, acquiring an end of the box included. k's
completion broadcast carries the start (k's activation time) and the finish on
the run clock, and r_i's monitor mon_ij records finished - started from it
(``hear_completion``); r_i's own trials are measured the same way
(``complete``). ``learn_teammates = false`` (an ablation, not the seed's) records
no teammate trial: every teammate keeps initial_task_time.

Capabilities. A teammate takes part in min() and high/low for task j only if it
can do j: a teammate's broadcast lists its task_times "k:task" for every task of
its own (``hear(..., tasks=...)``). The seed's monitors keep nothing about
capabilities a robot does not share; equally, a teammate that cannot push the
right end (GENGHIS) must not lower the minimum of push_right with a prior.
Until a teammate's tasks are known it is counted for every task of this robot.

task_category: task_time(i,j) = min over robots_present(i,t) able to do j and i
itself (a robot compares itself with its present teammates; float ties count as
the minimum, so two equally good robots are both category 1), and no present
teammate performing j. "If a robot has no learned knowledge about team
member capabilities, all of its tasks fall into the second category" (the
seed's prose): until this robot's monitors hold a trial of any robot, itself
included (a monitor observes "any robot team member (including itself)"), every
task is category 2; the formula alone would make every task category 1 at
equal priors.

learned_robot_influence = 0 when the task is category 2, the robot is not bored,
a present teammate can do the task and none is performing it. The seed defines
boredom_threshold as the level "at which r_i ignores the presence of other robots
able to perform some task not currently being executed": the factor is about
tasks nobody is executing. A task a teammate is executing is always category 2
(condition 2 of the category), so zeroing it too would leave the seed's robot
impatience (delta_slow, phi) no case in which it acts; there delta_slow toward
that teammate, impatience_reset and acquiescence decide, as in ALLIANCE. And with
no present teammate able to do the task there is no "presence of other robots" to
defer to: a robot alone (or one with no knowledge yet, whose tasks are all
category 2) is not stopped by the factor.

high/low: over this robot's tasks j and the robots i and robots_present able to
do j (strategy I: over i only). scale_factor = (max_delay - min_delay)/(high - low),
and 0 when high == low (all known task times equal): delta_fast is then
theta/min_delay in category 2 and theta/max_delay in category 1.

Strategies (phi = delta_slow's window, psi = time before yielding). The seed
defines two:
  III  phi = task_time(k,j)  psi = task_time(i,j)
  II   phi = task_time(i,j)  psi = min_{k present} task_time(k,j)
"I" is our extension, not the seed's (this seed defines no strategy I): phi = psi
= task_time(i,j), and category and high/low use only i's own task times
(teammates' trials are still recorded and published, never used).
lambda_ij = lambda_factor * task_time(i,j); lambda_factor = 0 disables giving up.

Which factors apply to which sets. The motivation product is applied to the
sets that are not active. The active set is governed by acquiescence (psi, lambda;
not in the active phase: minimally acquiescent), by its sensory feedback (the
task no longer applicable) and by ``complete()``; any of these zeroes its
motivation and deactivates it. Applying learned_robot_influence or
impatience_reset to the active set too would make it drop the instant a teammate
starts the same task, so psi would never matter. learned_robot_influence exists
only in the adaptive phase; plain ALLIANCE ("none") has no learned factors.

Per-robot tasks (``BehaviourSet.per_robot``; CMOMMT's track and search). comm_received
concerns task h_i(a_ij); a task whose instance is the robot's own (observing what is in
its own view) is one no teammate's broadcast concerns, even when the teammate names a task
of the same name (its own instance). So for such a task no teammate performs it (no
delta_slow, impatience_reset or acquiescence toward one) or can do it (it takes no part
in min(), high/low, or learned_robot_influence's "other robots able to perform" it).

Boredom accrues at boredom_rate per second while no set is active and is reset
by activity_suppression (any set active).

Activation: when several inactive sets cross theta in the same step, the L-ALLIANCE
action selection picks one: category 1 before 2; within category 1 the longest own
task_time first, within category 2 the shortest first; then the declared order.
Activation zeroes the others at once (activity_suppression).

Own trials: ``complete(set, started=None)`` records (now - started) as a trial of
i on the set's task, started defaulting to the activation time of that set (the
seed's trial: activation to completion), also when the set had just been deactivated
(acquiescence racing the completion); it is ignored if the set was never activated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ._monitor import PerformanceMonitors
from ._params import AllianceParams, BehaviourSet
from .formulas import EPS as _EPS
from .formulas import (acquiescence, action_selection, activity_suppression, boredom, delta_fast, delta_slow, give_up_time,
                       impatience, impatience_reset, learned_robot_influence, learning_impatience, motivation, phi, psi,
                       random_increment, scale_factor, sensory_feedback, task_category)



@dataclass
class MotivationState:
    """Everything a process publishes and the monitor plots (the seed's Figures 21 and 23)."""

    time: float
    active: str | None
    motivation: dict[str, float]
    impatience: dict[str, float]  # rate in force, motivation per second
    acquiescence: dict[str, int]  # 0 = acquiescing this step
    category: dict[str, int]
    boredom: float
    robots_present: list[str]
    threshold: float
    task_times: dict[str, float]  # "robot:task" -> task_time (seconds)
    events: list[str] = field(default_factory=list)


class _Teammate:
    __slots__ = ("last_heard", "task", "last_named", "episode_start", "ever_named", "tasks")

    def __init__(self) -> None:
        self.last_heard = -math.inf
        self.task = ""
        self.last_named: dict[str, float] = {}  # task -> last time heard naming it
        self.episode_start: dict[str, float] = {}  # task -> start of the latest episode on it
        self.ever_named: set[str] = set()
        self.tasks: frozenset[str] | None = None  # the tasks it can do (None = not yet known)


class AllianceCore:
    """One robot's motivational behaviours: feed it teammates' broadcasts and call step()."""

    def __init__(self, robot_id: str, behaviour_sets: list[BehaviourSet], params: AllianceParams, clock, rng: np.random.Generator):
        if not behaviour_sets:
            raise ValueError("an AllianceCore needs at least one behaviour set")
        names = [b.name for b in behaviour_sets]
        if len(set(names)) != len(names):
            raise ValueError(f"behaviour set names must be unique, got {names}")
        self.robot_id = robot_id
        self.behaviour_sets = list(behaviour_sets)
        self.params = params
        self.clock = clock
        self.rng = rng
        self._sets = {b.name: b for b in self.behaviour_sets}
        self._tasks = {b.task for b in self.behaviour_sets}
        per_robot = {b.task for b in self.behaviour_sets if b.per_robot}
        mixed = sorted(task for task in per_robot if any(b.task == task and not b.per_robot for b in self.behaviour_sets))
        if mixed:
            raise ValueError(f"behaviour sets of task {mixed[0]!r} disagree on per_robot; a task is per-robot or shared")
        self._shared = self._tasks - per_robot  # the tasks a teammate's broadcast can concern
        self.monitors = PerformanceMonitors(self._tasks, params.mu)
        self._motivation = {b.name: 0.0 for b in self.behaviour_sets}
        self._active: str | None = None
        self._activated_at: dict[str, float] = {}  # set -> time of its latest activation (until completed)
        self._boredom = 0.0
        self._last_step = float(clock.now())
        self._teammates: dict[str, _Teammate] = {}
        self._new_episodes: set[str] = set()  # tasks a teammate (re)started since the last step
        self._present_before: set[str] = set()
        # Liveness hook (robot_agent/alliance/_liveness.py): teammate -> the newest time anyone
        # is known to have heard it; None = the seed's rule (only this robot's own hearing).
        self.heard_elsewhere = None
        self._pending_events: list[str] = []
        # Own prior per task: the smallest prior among the sets achieving it.
        self._own_prior: dict[str, float] = {}
        self._tasks_version = 0  # bumped when a teammate's tasks change (the cache of _known_task_times)
        # robots_present, kept between steps (see _present_view): the sorted list, the set, the
        # time it was computed at and the oldest last_heard in it; None = recompute
        self._present_state: tuple | None = None
        self._present_list: list[str] = []
        self._present_public: list[str] = []
        self._present_set: frozenset[str] = frozenset()
        self.present_version = 0  # bumped whenever robots_present's membership changes
        self._mate_task_version = 0  # bumped whenever a teammate's current task changes (the cache of doing)
        self._doing_cache: tuple | None = None
        self._times_cache: tuple | None = None
        self._table_cache: tuple | None = None  # (monitors.version, _task_time_table)
        for b in self.behaviour_sets:
            prior = params.initial_task_time if b.prior_task_time is None else b.prior_task_time
            self._own_prior[b.task] = min(prior, self._own_prior.get(b.task, math.inf))

    # --- inputs -------------------------------------------------------------
    def hear(self, teammate: str, task: str, time: float, tasks=None) -> None:
        """A teammate's activity broadcast naming its current task ("" = idle); ``tasks``:
        the tasks it can do, if the broadcast says (its "k:task" task_times keys)."""
        if teammate == self.robot_id or not isinstance(teammate, str) or not teammate:
            return
        task = task or ""
        mate = self._teammates.get(teammate)
        if mate is None:
            mate = self._teammates[teammate] = _Teammate()
        if time < mate.last_heard:
            return  # a late, reordered broadcast says nothing new
        if tasks and tasks is not mate.tasks:  # the brain hands the same frozenset while they stay
            can = frozenset(tasks)
            if can != mate.tasks:
                mate.tasks = can
                self._tasks_version += 1
        if task:
            continuing = mate.task == task and time - mate.last_heard <= self.params.tau
            if not continuing:
                mate.episode_start[task] = time
                if task in self._shared:
                    self._new_episodes.add(task)
            mate.last_named[task] = time
            mate.ever_named.add(task)
        if mate.task != task:
            mate.task = task
            self._mate_task_version += 1
        mate.last_heard = time
        if teammate not in self._present_set:
            self._present_state = None  # a teammate that was not present may be now

    def hear_completion(self, teammate: str, task: str, started: float, finished: float) -> None:
        """A teammate finished a trial of `task`: its performance monitor records it.

        task_time_i(k, j) "as measured by r_i": from k's completion broadcast, finished - started
        (k's activation of the set to the completion, acquiring included), both on the run clock."""
        if teammate == self.robot_id or not self.params.learn_teammates:
            return
        self.monitors.record(teammate, task, finished - started)

    def complete(self, set_name: str, started: float | None = None) -> None:
        """This robot's own set finished its task: record the trial, motivation -> 0, deactivate.

        ``started``: when the trial began, if the mission measures it (box pushing: the
        start of the push itself); default the set's activation."""
        if set_name not in self._sets:
            raise ValueError(f"unknown behaviour set {set_name!r}; sets are {', '.join(self._sets)}")
        now = float(self.clock.now())
        activated = self._activated_at.pop(set_name, None)
        if activated is not None and started is not None:
            started = min(float(started), now)
        elif activated is not None:
            started = activated
        if activated is not None:
            self.monitors.record(self.robot_id, self._sets[set_name].task, now - started)
            self._pending_events.append(f"completed {set_name} in {now - started:.3f}s")
        else:
            self._pending_events.append(f"completion of {set_name} ignored (never activated)")
        self._motivation[set_name] = 0.0
        if self._active == set_name:
            self._active = None
            # Until now every other set was suppressed by this one, so no motivation accrues
            # for the time before the completion: the next step's dt starts here.
            self._last_step = max(self._last_step, now)

    def begin(self) -> None:
        """Count time from now: the next step accrues nothing for the time before."""
        self._last_step = float(self.clock.now())

    # --- queries ------------------------------------------------------------
    @property
    def active(self) -> str | None:
        return self._active

    def robots_present(self) -> list[str]:
        return list(self._present_view(float(self.clock.now())))

    def present_view(self) -> list[str]:
        """robots_present() now without the copy: read only (see _present_view); present_version
        says when it changed."""
        return self._present_view(float(self.clock.now()))

    def _present_view(self, t: float) -> list[str]:
        """robots_present at t: the sorted teammates with t - last_heard <= tau (read only:
        the list is kept until the membership changes, and then replaced, never mutated).

        Without gossip it is recomputed only when it may have changed: a teammate that was
        not in it is heard (hear() drops the state), or t passes the oldest last_heard in it
        + tau, or the clock went back. Between those the membership is the same as a scan
        would give, float for float: members' last_heard only rise (t - last_heard only
        falls), and a non-member's t - last_heard only grows with t."""
        tau = self.params.tau
        if self.heard_elsewhere is not None:
            present = sorted(k for k, m in self._teammates.items() if t - max(m.last_heard, self.heard_elsewhere(k)) <= tau)
            if present != self._present_list:
                self._set_present(present)
            return self._present_list
        state = self._present_state
        if state is not None and t >= state[0] and t - state[1] <= tau:
            return self._present_list
        mates = self._teammates
        present = sorted(k for k, m in mates.items() if t - m.last_heard <= tau)
        if present != self._present_list:
            self._set_present(present)
        self._present_state = (t, min((mates[k].last_heard for k in present), default=math.inf))
        return self._present_list

    def _set_present(self, present: list[str]) -> None:
        self._present_list = present
        self._present_public = list(present)  # MotivationState's: shared by the states until it changes
        self._present_set = frozenset(present)
        self.present_version += 1

    def _doing(self, t: float, present: list[str]) -> dict[str, list[str]]:
        """Who is performing which task: comm_received(i,k,j,t-tau,t), read as k's latest
        broadcast (heard within tau) naming j; see "Performing" in the module docstring.
        Read only (kept while the membership and every teammate's task stay the same)."""
        tau = self.params.tau
        mates = self._teammates
        if self.heard_elsewhere is None:
            # Without gossip a present k was heard within tau, and hear() sets last_named[task]
            # and last_heard together: the window check below holds for every present k.
            key = (self.present_version, self._mate_task_version)
            cache = self._doing_cache
            if cache is not None and cache[0] == key:
                return cache[1]
            doing: dict[str, list[str]] = {task: [] for task in self._tasks}
            shared = self._shared
            for k in present:
                task = mates[k].task
                if task in shared:
                    doing[task].append(k)
            self._doing_cache = (key, doing)
            return doing
        doing = {task: [] for task in self._tasks}
        for k in present:
            mate = mates[k]
            if mate.task in self._shared and t - mate.last_named.get(mate.task, -math.inf) <= tau:
                doing[mate.task].append(k)
        return doing

    def task_time(self, robot: str, task: str) -> float:
        prior = self._own_prior.get(task, self.params.initial_task_time) if robot == self.robot_id else self.params.initial_task_time
        return self.monitors.task_time(robot, task, prior)

    # --- the motivation update ---------------------------------------------
    def step(self, feedback: dict[str, bool]) -> MotivationState:
        p = self.params
        t = float(self.clock.now())
        dt = max(0.0, t - self._last_step)
        self._last_step = t
        events, self._pending_events = self._pending_events, []
        present = self._present_view(t)
        self._presence_events(events)
        new_episodes, self._new_episodes = self._new_episodes, set()

        me = self.robot_id
        # high/low over the known robots (this one and, but for strategy I, the present ones)
        # able to do each of this robot's tasks.
        times, high, low, others_min = self._known_task_times(present if p.strategy != "I" else [])
        no_knowledge = p.phase != "none" and not self.monitors.version  # no trial of any robot yet (the seed's prose): all tasks in category 2
        scale = scale_factor(p.min_delay, p.max_delay, high, low)
        doing = self._doing(t, present)

        prev_active = self._active
        self._boredom = boredom(self._boredom, p.boredom_rate, dt, prev_active is not None)
        bored = self._boredom >= p.boredom_threshold

        levels = self._motivation
        rates: dict[str, float] = {}
        acquiescing: dict[str, int] = {}
        category: dict[str, int] = {}
        for b in self.behaviour_sets:
            j, task = b.name, b.task
            known, performers = times[task], doing[task]
            own = known[me]
            category[j] = cat = task_category(own, others_min[task], bool(performers), no_knowledge)
            rates[j] = rate = self._impatience(task, own, cat, low, scale, performers, known, t)
            fb = sensory_feedback(feedback, j)
            if j == prev_active:
                levels[j], acquiescing[j] = self._step_active(j, levels[j], fb, own, performers, present, known, rate * dt, t, events)
                continue
            acquiescing[j] = 1
            levels[j] = self._step_inactive(j, levels[j], fb, activity_suppression(j, prev_active), cat, rate * dt, dt, bool(performers),
                                            len(known) > 1, bored, task in new_episodes, events)

        # Activation (only when nothing is active; L-ALLIANCE action selection on ties).
        if self._active is None:
            self._activate(prev_active, feedback, category, times, t, events)

        return MotivationState(
            time=t,
            active=self._active,
            motivation=dict(levels),
            impatience=rates,
            acquiescence=acquiescing,
            category=category,
            boredom=self._boredom,
            robots_present=self._present_public,
            threshold=p.theta,
            task_times=self._task_time_table(),
            events=events,
        )

    def _presence_events(self, events: list[str]) -> None:
        """'lost k' / 'present k' for each change of robots_present since the last step."""
        present_set = self._present_set
        if present_set is not self._present_before:  # the membership changed since the last step
            for k in sorted(self._present_before - present_set):
                events.append(f"lost {k} (silent > tau)")
            for k in sorted(present_set - self._present_before):
                events.append(f"present {k}")
            self._present_before = present_set

    def _impatience(self, task: str, own: float, cat: int, low: float, scale: float, performers: list[str],
                    known: dict[str, float], t: float) -> float:
        """The rate in force for one set: impatience_ij(t); the active phase's is the mean of its
        random increment; plain ALLIANCE's delta_fast and delta_slow are the fixed ones."""
        p = self.params
        if p.phase == "active":
            return p.theta * 0.5 / p.increment_period  # mean of theta*U(0,1) per period
        learning = p.phase != "none"
        if learning:
            fast = delta_fast(p.theta, cat, own, low, scale, p.min_delay, p.max_delay)
        else:
            fast = p.fixed_delta_fast or p.theta / max(p.min_delay, _EPS)
        slow = []
        for k in performers:  # task_time() only for a k that known leaves out (it cannot do the task)
            phi_k = phi(p.strategy, known[k] if k in known else self.task_time(k, task), own)
            if t - self._teammates[k].episode_start.get(task, -math.inf) < phi_k:  # k's attempt is younger than phi_ij(k)
                slow.append(delta_slow(p.theta, phi_k) if learning else p.fixed_delta_slow or p.theta / max(p.max_delay, _EPS))
        return impatience(fast, slow)

    def _step_active(self, j: str, level: float, fb: int, own: float, performers: list[str], present: list[str],
                     known: dict[str, float], increment: float, t: float, events: list[str]) -> tuple[float, int]:
        """(motivation, acquiescence) of the active set: acquiescence (not in the active phase:
        minimally acquiescent) or its feedback going off zeroes it and deactivates it."""
        p = self.params
        active_for = t - self._activated_at.get(j, t)
        acquiesce, reason = 1, ""
        if not fb:
            reason = f"deactivated {j} (feedback off)"
        elif p.phase != "active":
            if p.phase == "none":
                psi_ij = p.fixed_psi or p.initial_task_time
                lambda_ij = p.fixed_lambda or give_up_time(p.lambda_factor, p.initial_task_time)
            else:
                psi_ij = psi(p.strategy, own, [known[k] for k in present if k in known] if p.strategy == "II" else [])
                lambda_ij = give_up_time(p.lambda_factor, own)
            acquiesce = acquiescence(active_for, psi_ij, lambda_ij, bool(performers))
            if active_for > psi_ij and performers:
                reason = f"acquiesced {j} to {','.join(performers)} after {active_for:.3f}s > psi {psi_ij:.3f}"
            elif not acquiesce:
                reason = f"gave up {j} after {active_for:.3f}s > lambda {lambda_ij:.3f}"
        if not reason:
            return motivation(level, increment), acquiesce
        events.append(reason)
        self._active = None
        # _activated_at is kept: a push the world finishes after the yield is still a trial
        return 0.0, acquiesce

    def _step_inactive(self, j: str, level: float, fb: int, suppression: int, cat: int, increment: float, dt: float,
                       performed: bool, teammate_able: bool, bored: bool, restarted: bool, events: list[str]) -> float:
        """The motivation product of a set that is not active: the active phase's (random
        increment, learning_impatience) or the adaptive one's (plain ALLIANCE: no learned factor)."""
        p = self.params
        if p.phase == "active":
            if not (fb and suppression and learning_impatience(performed)):
                return 0.0
            return motivation(level, random_increment(p.theta, float(self.rng.random()), dt, p.increment_period))
        reset = impatience_reset(restarted)
        if fb and suppression and not reset and level > 0:
            events.append(f"impatience_reset {j}")
        influence = learned_robot_influence(cat, bored, performed, teammate_able) if p.phase != "none" else 1
        return motivation(level, increment, fb, suppression, reset, influence)

    def _activate(self, prev_active: str | None, feedback: dict[str, bool], category: dict[str, int],
                  times: dict[str, dict[str, float]], t: float, events: list[str]) -> None:
        """Activate the chosen set of those at theta (L-ALLIANCE action selection on ties);
        activity_suppression zeroes the others at once."""
        levels = self._motivation
        ready = [(b.name, category[b.name], times[b.task][self.robot_id]) for b in self.behaviour_sets
                 if b.name != prev_active and levels[b.name] >= self.params.theta - _EPS and feedback.get(b.name, False)]
        if not ready:
            return
        chosen = action_selection(ready)
        self._active = chosen
        self._activated_at[chosen] = t
        events.append(f"activated {chosen}")
        for other in levels:
            if other != chosen:
                levels[other] = 0.0
        self._boredom = 0.0

    def _known_task_times(self, mates_known: list[str]) -> tuple[dict[str, dict[str, float]], float, float, dict]:
        """(times, high, low, others_min). times: task -> {robot: task_time} over the known
        robots (this one, then `mates_known`) able to do it: what ``{task: {k: self.task_time(k,
        task) for k in known if self._can_do(k, task)}}`` says, with the lookups hoisted out of
        the loop. high/low: the largest and smallest of all those times; others_min: task ->
        the smallest time of a robot other than this one (None: no other). Kept (read only by
        step) while the present teammates, the trials and the teammates' tasks stay the same."""
        key = (self.present_version if mates_known else -1, self.monitors.version, self._tasks_version)
        cache = self._times_cache
        if cache is not None and cache[0] == key:
            return cache[1]
        me = self.robot_id
        known = [me, *mates_known]
        mates = self._teammates
        prior = self.params.initial_task_time
        own_prior = self._own_prior
        learned = self.monitors._cached  # PerformanceMonitors.task_time(robot, task, prior), inlined
        out: dict[str, dict[str, float]] = {}
        shared = self._shared
        for task in self._tasks:
            per: dict[str, float] = {}
            for k in known:
                if k == me:
                    per[k] = learned.get((k, task), own_prior.get(task, prior))
                    continue
                if task not in shared:
                    continue
                mate = mates.get(k)
                if mate is None or mate.tasks is None or task in mate.tasks:
                    per[k] = learned.get((k, task), prior)
            out[task] = per
        all_times = [v for per in out.values() for v in per.values()]
        others_min = {}
        for task, per in out.items():
            others = [v for k, v in per.items() if k != me]
            others_min[task] = min(others) if others else None
        result = (out, max(all_times), min(all_times), others_min)
        self._times_cache = (key, result)
        return result

    def _can_do(self, robot: str, task: str) -> bool:
        if robot == self.robot_id:
            return True
        if task not in self._shared:
            return False
        mate = self._teammates.get(robot)
        return mate is None or mate.tasks is None or task in mate.tasks

    def _task_time_table(self) -> dict[str, float]:
        """'robot:task' -> task_time for this robot and every robot with a recorded trial (a
        copy of the table kept while no trial is recorded: task_time reads only the monitors
        and the fixed priors)."""
        kept = self._table_cache
        if kept is None or kept[0] != self.monitors.version:
            robots = {self.robot_id} | self.monitors.robots()
            table = {f"{k}:{task}": self.task_time(k, task) for k in sorted(robots) for task in sorted(self._tasks)}
            kept = self._table_cache = (self.monitors.version, table)
        return dict(kept[1])
