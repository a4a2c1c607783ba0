"""Training: the lazy memory's exploration run (2.3) and VQQL's two phases (2.4).

Every random choice comes from one numpy Generator seeded by ``seed``, so a
training run is a pure function of its arguments.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ._actions import COMPASS_HEADINGS, LAZY_ROTATIONS, LAZY_SPEEDS, lazy_action, lazy_index
from ._features import situation, vq_features, wrap_angle
from ._gla import design_codebook, nearest_code
from ._lazy import LazyMemory, PessimisticPolicy
from ._policy import save_policy
from ._qlearning import QTable
from ._sim import make_training_world

Progress = Callable[[str], None]


def _stderr_progress(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


# --- lazy Q --------------------------------------------------------------------
def explore_run(ticks: int, rng: np.random.Generator, targets: tuple[int, int] = (15, 25),
                change_probability: float = 0.05, world: dict | None = None,
                discount: float | None = None, speed_indices: tuple[int, ...] | None = None,
                pair_ticks: int = 1) -> LazyMemory:
    """One exploration run (the paper's sampling): one robot among 15-25 fixed
    targets placed uniformly in the arena, random actions: each tick, with
    probability 0.05, a new random rotation (applied that tick) and forward
    speed; otherwise it keeps going straight at the same speed. `speed_indices`: the
    speeds it may draw (default all of LAZY_SPEEDS); `pair_ticks`: ticks one pair covers (the
    rotation in the first, the speed held for all)."""
    n_targets = int(rng.integers(targets[0], targets[1] + 1))
    w = make_training_world(1, 1, n_targets, rng, **dict(world or {}, target_speed=0.0))
    allowed = tuple(range(len(LAZY_SPEEDS))) if speed_indices is None else tuple(speed_indices)
    speed_index = allowed[int(rng.integers(len(allowed)))]
    situations, actions, observed = [], [], []

    def sense():
        tr, rr = w.rings()
        situations.append(situation(tr[0, 0], rr[0, 0], w.robot_heading[0, 0], w.sensing_range))
        observed.append(int(w.target_offsets()[1][0, 0].sum()))

    sense()
    for _ in range(ticks):
        rotation_index = 0
        if rng.random() < change_probability:
            rotation_index = int(rng.integers(len(LAZY_ROTATIONS)))
            speed_index = allowed[int(rng.integers(len(allowed)))]
        a = int(lazy_index(rotation_index, speed_index))
        rot, spd = lazy_action(a)
        for t in range(pair_ticks):
            w.step(np.array([[spd * w.max_speed]]), np.array([[rot if t == 0 else 0.0]]))
        actions.append(a)
        sense()
    return LazyMemory.from_run(np.array(situations), np.array(actions), np.array(observed), discount)


def explore_lazy_memory(memory_size: int = 900, seed: int = 0, targets: tuple[int, int] = (15, 25),
                        change_probability: float = 0.05, runs: int = 1, run_ticks: int | None = None,
                        event_share: float | None = None, discount: float | None = None,
                        world: dict | None = None) -> LazyMemory:
    """A lazy memory of ``memory_size`` situation-action pairs.

    ``runs=1, event_share=None`` is the paper read literally: the first
    ``memory_size`` steps of one exploration run. A single run among fixed
    targets changes the number of targets in view only a handful of times
    (about 7 gains and 7 losses in 900 ticks), so almost every lower bound is 0
    and the pessimistic choice has nothing to rank. With ``runs > 1`` the pairs
    of several runs (``run_ticks`` each, default ``memory_size``) are pooled and
    the memory is drawn from the pool: with ``event_share`` s, up to s x
    memory_size gains and as many losses (all of them if fewer), the rest drawn
    from the pairs where the count did not change; without it, uniformly.
    With ``discount``, each pair also carries the discounted return of U
    along its run (computed before the draw).
    """
    if memory_size < 1:
        raise ValueError(f"memory_size: expected a positive integer, got {memory_size}")
    if runs < 1:
        raise ValueError(f"runs: expected a positive integer, got {runs}")
    if event_share is not None and not 0.0 <= event_share <= 0.5:
        raise ValueError(f"event_share: expected a fraction in [0, 0.5] or None, got {event_share}")
    rng = np.random.default_rng(seed)
    ticks = int(run_ticks or memory_size)
    pool = LazyMemory.concatenate([explore_run(ticks, rng, targets, change_probability, world, discount)
                                   for _ in range(runs)])
    if runs == 1 and event_share is None:
        return pool.take(np.arange(min(memory_size, pool.size)))
    size = min(memory_size, pool.size)
    if event_share is None:
        return pool.take(np.sort(rng.choice(pool.size, size, replace=False)))
    u = pool.utilities
    picked = []
    for sign in (1.0, -1.0):
        events = np.flatnonzero(u == sign)
        quota = min(len(events), int(round(event_share * size)))
        picked.append(rng.choice(events, quota, replace=False))
    rest = np.flatnonzero(u == 0.0)
    picked.append(rng.choice(rest, min(len(rest), size - sum(len(p) for p in picked)), replace=False))
    return pool.take(np.sort(np.concatenate(picked)))


LAZYQ_NEIGHBOURS = 8  # the matcher's n; the seed gives none: fixed at 8 before measuring, not tuned


def train_lazyq(out: str | Path, memory_size: int = 900, seed: int = 0, neighbours: int = LAZYQ_NEIGHBOURS,
                runs: int = 1, run_ticks: int | None = None, event_share: float | None = None,
                utility: str = "reinforcement", discount: float = 0.97,
                bound_neighbours: int | None = None, tie_break: str = "nearest",
                targets: tuple[int, int] = (15, 25), change_probability: float = 0.05,
                progress: Progress | None = _stderr_progress) -> dict:
    """Explore, and write the memory (with the matcher's n, the utility and the tie rule) to ``out``.

    The defaults are the seed's: the first ``memory_size`` steps of one exploration
    run of a single robot among 15-25 fixed targets, random actions changing with
    probability 0.05, U = +1/-1/0, the Pessimistic choice over the n = 8 nearest
    situations, ties to the nearest source situation. Named options beyond the seed:
    ``runs`` > 1 pools several runs (``run_ticks`` each), ``event_share`` oversamples
    gains and losses, ``utility="return"`` the discounted utility, ``tie_break="mean"``."""
    t0 = time.perf_counter()
    memory = explore_lazy_memory(memory_size, seed, targets=tuple(targets), change_probability=change_probability,
                                 runs=runs, run_ticks=run_ticks, event_share=event_share, discount=discount)
    PessimisticPolicy(memory.take(np.arange(min(2, memory.size))), 1, utility, None, tie_break)  # validate names
    params = {"neighbours": neighbours, "bound_neighbours": bound_neighbours, "memory_size": memory.size,
              "runs": runs, "run_ticks": run_ticks, "event_share": event_share, "utility": utility,
              "discount": discount, "tie_break": tie_break, "targets": list(targets),
              "change_probability": change_probability}
    info = dict(params, kind="lazyq", seed=seed, **memory.counts(), seconds=round(time.perf_counter() - t0, 2))
    if progress:
        progress(f"lazyq: {memory.size} pairs from {runs} run(s) ({info['gains']} gains, {info['losses']} losses) "
                 f"in {info['seconds']} s")
    save_policy(out, "lazyq", params, seed=seed,
                scenario=training_scenario(1, f"{targets[0]}-{targets[1]}", None, fixed_targets=True),
                situations=memory.situations.astype(np.float32),
                actions=memory.actions.astype(np.int16), followers=memory.followers.astype(np.float32),
                utilities=memory.utilities.astype(np.int8), returns=memory.returns.astype(np.float32))
    return info


# --- VQQL ----------------------------------------------------------------------
UPDATES = ("smdp", "one-step")


@dataclass
class VqqlConfig:
    attributes: int = 2  # 2: experiment 1; 6: experiment 2
    levels: int = 16
    trials: int = 1000
    trial_ticks: int = 100
    robots: int = 1  # learning robots per world (experiment 2: 10, one shared Q table)
    targets: int = 10
    batch: int = 32  # worlds run side by side: trials in parallel on one table
    alpha: float = 0.05
    gamma: float = 0.6
    epsilon: float = 0.1
    samples: int = 30000  # vectors collected under random behaviour for the GLA
    theta: float = 1e-3
    robot_penalty: bool = False  # eq. 4: minus 1 at the trial's end when another robot is in view
    lost_penalty: float = -1.0  # reinforcement when a robot loses all its targets
    max_macro_ticks: int = 100
    # "smdp": discount gamma**tau by the macro-action's duration tau (seed 2.4.1, "the time
    # that it has taken"); "one-step": gamma once per macro-action (eq. 1 as printed).
    update: str = "smdp"
    # tau is counted in run-clock seconds (docs/parameters.md: agent timing is in the run's clock):
    # cmommt-paper's 0.1 s ticks, so 10 ticks = 1 time unit of gamma.
    ticks_per_time_unit: float = 10.0
    # Named option, off by default (the seed is silent on where a trial starts): in a
    # one-robot world, put the robot within sight of a target at each trial's start.
    start_in_view: bool = False
    world: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.update not in UPDATES:
            raise ValueError(f"update: expected one of {', '.join(UPDATES)}, got {self.update!r}")
        if not self.ticks_per_time_unit > 0:
            raise ValueError(f"ticks_per_time_unit: expected a positive number, got {self.ticks_per_time_unit}")
        if self.attributes not in (2, 6):
            raise ValueError(f"attributes: expected 2 or 6, got {self.attributes!r}")
        for name in ("levels", "trials", "trial_ticks", "robots", "targets", "batch", "samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected a positive integer, got {v!r}")

    def macro_duration(self, ticks: int) -> float:
        """The tau of a macro-action that lasted ``ticks`` ticks (1 for the one-step update)."""
        return ticks / self.ticks_per_time_unit if self.update == "smdp" else 1.0

    @classmethod
    def experiment(cls, number: int, **overrides) -> "VqqlConfig":
        if number == 1:
            base = dict(attributes=2, levels=16, robots=1, robot_penalty=False, batch=32, trials=1000)
        elif number == 2:
            base = dict(attributes=6, levels=2048, robots=10, robot_penalty=True, batch=8, trials=1000,
                        samples=60000)
        else:
            raise ValueError(f"experiment: expected 1 or 2, got {number!r}")
        base.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**base)


def _features(w, attributes: int) -> tuple[np.ndarray, np.ndarray]:
    toff, tvis = w.target_offsets()
    roff, rvis = w.robot_offsets()
    x = vq_features(toff, tvis, roff, rvis, w.sensing_range, attributes)
    return x.reshape(-1, x.shape[-1]), tvis.any(axis=-1).reshape(-1)


def _compass_command(w, action: np.ndarray, moving: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    heading = w.robot_heading.reshape(-1)
    turn = np.clip(wrap_angle(COMPASS_HEADINGS[action] - heading), -w.max_turn_rate, w.max_turn_rate)
    speed = np.where(moving, w.max_speed, 0.0)
    shape = w.robot_heading.shape
    return speed.reshape(shape), np.where(moving, turn, 0.0).reshape(shape)


def collect_vq_samples(cfg: VqqlConfig, rng: np.random.Generator) -> np.ndarray:
    """Phase 1 input: feature vectors seen under random compass behaviour."""
    w = make_training_world(cfg.batch, cfg.robots, cfg.targets, rng, **cfg.world)
    per_tick = cfg.batch * cfg.robots
    ticks = max(1, -(-cfg.samples // per_tick))
    action = rng.integers(len(COMPASS_HEADINGS), size=per_tick)
    out = []
    for t in range(ticks):
        if t % 200 == 0:
            w.reset()
        x, _ = _features(w, cfg.attributes)
        out.append(x)
        change = rng.random(per_tick) < 0.05
        action = np.where(change, rng.integers(len(COMPASS_HEADINGS), size=per_tick), action)
        w.step(*_compass_command(w, action, np.ones(per_tick, bool)))
    return np.concatenate(out)[: cfg.samples]


def _place_in_view(w, rng: np.random.Generator) -> None:
    """Option start_in_view (one robot): start each trial with a target in view, so no
    trial is spent motionless waiting for one (the robot stays still while blind)."""
    for b in range(w.batch):
        for r in range(w.n_robots):
            j = rng.integers(w.n_targets)
            rad = w.sensing_range * np.sqrt(rng.random()) * 0.9
            a = rng.uniform(-np.pi, np.pi)
            p = w.target_pos[b, j] + rad * np.array([np.cos(a), np.sin(a)])
            n = np.hypot(*p)
            w.place_robot(b, r, p if n <= w.arena_radius else p * (w.arena_radius / n))


def learn_q(cfg: VqqlConfig, codebook: np.ndarray, rng: np.random.Generator,
            progress: Progress | None = None,
            after_round: Callable[[int, QTable], None] | None = None) -> QTable:
    """Phase 2: online Q-learning over the quantised states with delayed reward.

    A macro-action (a compass heading) lasts until the quantised state changes
    (or max_macro_ticks); its update discounts by gamma**tau (cfg.update "smdp").
    ``after_round(trials_done, q)`` is called after every round of cfg.batch trials
    (learning curves snapshot the table there)."""
    q = QTable(len(codebook), len(COMPASS_HEADINGS), cfg.alpha, cfg.gamma)
    w = make_training_world(cfg.batch, cfg.robots, cfg.targets, rng, **cfg.world)
    n = cfg.batch * cfg.robots
    rounds = max(1, -(-cfg.trials // cfg.batch))
    last = time.perf_counter()
    for rnd in range(rounds):
        w.reset()
        if cfg.start_in_view and cfg.robots == 1:
            _place_in_view(w, rng)
        state = np.full(n, -1)
        action = np.zeros(n, dtype=np.int64)
        active = np.zeros(n, bool)
        ticks = np.zeros(n, dtype=np.int64)
        for t in range(cfg.trial_ticks):
            x, sees = _features(w, cfg.attributes)
            s_now, _ = nearest_code(codebook, x)
            lost = active & ~sees
            for i in np.flatnonzero(lost):
                q.update(int(state[i]), int(action[i]), cfg.lost_penalty, None)
            active &= ~lost
            moved = active & ((s_now != state) | (ticks >= cfg.max_macro_ticks))
            for i in np.flatnonzero(moved):
                q.update(int(state[i]), int(action[i]), 0.0, int(s_now[i]), cfg.macro_duration(int(ticks[i])))
            start = (~active & sees) | moved
            for i in np.flatnonzero(start):
                action[i] = q.epsilon_greedy(int(s_now[i]), cfg.epsilon, rng)
            state = np.where(start, s_now, state)
            ticks = np.where(start, 0, ticks)
            active |= start
            ticks += 1
            w.step(*_compass_command(w, action, active))
        # Delayed reward at the trial's end: targets the robot observes (minus 1 if it sees a robot).
        _, tvis = w.target_offsets()
        reward = tvis.sum(axis=-1).reshape(-1).astype(float)
        if cfg.robot_penalty:
            _, rvis = w.robot_offsets()
            reward -= rvis.any(axis=-1).reshape(-1)
        for i in np.flatnonzero(active):
            q.update(int(state[i]), int(action[i]), float(reward[i]), None)
        if after_round is not None:
            after_round((rnd + 1) * cfg.batch, q)
        if progress and (time.perf_counter() - last > 2.0 or rnd == rounds - 1):
            last = time.perf_counter()
            progress(f"vqql: trials {min((rnd + 1) * cfg.batch, cfg.trials * 1)}/{rounds * cfg.batch} "
                     f"mean end reward {reward.mean():.2f} visited cells {(q.visits.sum(1) > 0).sum()}/{len(codebook)}")
    return q


def vqql_params(cfg: VqqlConfig) -> dict:
    """Every training parameter, as the policy header records it."""
    return {"attributes": cfg.attributes, "levels": cfg.levels, "trials": cfg.trials, "trial_ticks": cfg.trial_ticks,
            "alpha": cfg.alpha, "gamma": cfg.gamma, "epsilon": cfg.epsilon, "robots": cfg.robots,
            "targets": cfg.targets, "batch": cfg.batch, "samples": cfg.samples, "theta": cfg.theta,
            "robot_penalty": cfg.robot_penalty, "lost_penalty": cfg.lost_penalty, "blind": "stay",
            "max_macro_ticks": cfg.max_macro_ticks, "update": cfg.update,
            "ticks_per_time_unit": cfg.ticks_per_time_unit, "start_in_view": cfg.start_in_view,
            "world": dict(cfg.world)}


def training_scenario(robots: int, targets, world: dict | None = None, fixed_targets: bool = False) -> str:
    """A one-line description of the training world, for the policy header."""
    w = {"arena_radius": 5000.0, "sensing_range": 1000.0, "max_speed": 40.0, "target_speed": 20.0, **(world or {})}
    motion = "fixed targets" if fixed_targets else f"targets at {w['target_speed']:g} per tick, random headings"
    return (f"training world (world_service.BatchedCmommt): {robots} robot(s), {targets} targets, {motion}, "
            f"arena radius {w['arena_radius']:g}, sensing range {w['sensing_range']:g}, "
            f"robot speed {w['max_speed']:g} per tick")


def train_vqql(out: str | Path, cfg: VqqlConfig, seed: int = 0, progress: Progress | None = _stderr_progress,
               after_round: Callable[[int, QTable], None] | None = None) -> dict:
    """Both VQQL phases (GLA codebook, then Q-learning) from one seed; writes the policy to ``out``."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    samples = collect_vq_samples(cfg, rng)
    gla = design_codebook(samples, cfg.levels, theta=cfg.theta)
    if progress:
        progress(f"vqql: GLA {len(samples)} vectors -> {len(gla.codebook)} levels, distortion "
                 f"{gla.distortion:.1f} ({gla.iterations} iterations, {time.perf_counter() - t0:.1f} s)")
    q = learn_q(cfg, gla.codebook, rng, progress, after_round)
    params = dict(vqql_params(cfg), distortion=gla.distortion,
                  unvisited_states=int((q.visits.sum(axis=1) == 0).sum()))
    save_policy(out, "vqql", params, seed=seed, scenario=training_scenario(cfg.robots, cfg.targets, cfg.world),
                codebook=gla.codebook, q_values=q.values, visits=q.visits.astype(np.int32))
    info = dict(params, kind="vqql", seed=seed, seconds=round(time.perf_counter() - t0, 2))
    return info
