"""Direct policy search over A-CMOMMT's force-field family (the cross-entropy method).

Not one of the seed's learners: a learned *parameterisation* of the seed's
hand-designed controller (robot_agent.learning.force_family). Each
generation draws ``population - 1`` candidates from a Gaussian over the unit
cube (clipped) and a categorical distribution over the weight rules, plus the
distribution's mean itself; every candidate and the literal A-CMOMMT are
scored on the same fresh scenario seeds (common random numbers), drawn from
the fitness seeds, by the real in-process mission (deploy._figures_learning.run_jobs:
deploy.sim.simulate, every robot running a-cmommt with the candidate's
controller_params). The ``elite`` best move the distribution (smoothed by
``smoothing``). The result is the final mean, checked once on held-out
validation seeds against the literal A-CMOMMT.

Fitness and validation seeds must be tuning seeds (1000-1099); evaluation
seeds 1-30 are refused. Every random choice comes from one Generator seeded
by ``seed``, so the result is a pure function of the arguments (the scores
are deterministic per seed, and run_jobs keeps their order with any number
of workers).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from robot_agent.learning import save_policy
from robot_agent.learning import force_family as fam
from robot_agent.learning.force_family import CURVE_COLUMNS

TUNING_SEEDS = range(1000, 1100)
Progress = Callable[[str], None]


@dataclass(frozen=True)
class SearchConfig:
    generations: int = 16
    population: int = 16
    elite: int = 4
    seeds_per_generation: int = 6
    fitness_seeds: tuple[int, int] = (1000, 1079)  # inclusive range the per-generation seeds are drawn from
    validation_seeds: tuple[int, int] = (1080, 1099)  # held out from fitness: the final check
    sigma: float = 0.15  # initial standard deviation in unit-cube coordinates
    min_sigma: float = 0.02
    smoothing: float = 0.7
    min_rule_probability: float = 0.03
    ticks: int = 1000
    workers: int = 2

    def check(self) -> None:
        for name in ("fitness_seeds", "validation_seeds"):
            lo, hi = getattr(self, name)
            if not (lo <= hi and lo in TUNING_SEEDS and hi in TUNING_SEEDS):
                raise ValueError(f"{name} {lo}-{hi}: training may use only tuning seeds 1000-1099 "
                                 f"(evaluation seeds 1-30 are for scoring only)")
        f, v = self.fitness_seeds, self.validation_seeds
        if not (f[1] < v[0] or v[1] < f[0]):
            raise ValueError(f"fitness seeds {f[0]}-{f[1]} and validation seeds {v[0]}-{v[1]} overlap")
        if self.seeds_per_generation > f[1] - f[0] + 1:
            raise ValueError(f"seeds_per_generation {self.seeds_per_generation} exceeds the "
                             f"{f[1] - f[0] + 1} fitness seeds")
        if not 1 <= self.elite < self.population:
            raise ValueError(f"elite {self.elite}: need 1 <= elite < population ({self.population})")
        if self.generations < 1 or self.seeds_per_generation < 1 or self.ticks < 1 or self.workers < 1:
            raise ValueError("generations, seeds_per_generation, ticks and workers must be 1 or more")
        if not (0 < self.smoothing <= 1 and 0 < self.sigma and 0 <= self.min_sigma):
            raise ValueError("need 0 < smoothing <= 1, sigma > 0, min_sigma >= 0")


def _jobs(points: list[tuple[np.ndarray, str]], seeds: list[int], ticks: int, sensing_range: float) -> list:
    from ._figures_learning import Job

    return [Job.of("a-cmommt", s, fam.controller_params(fam.from_unit(u), rule, sensing_range), ticks=ticks)
            for u, rule in points for s in seeds]


def _score(points, seeds, cfg: SearchConfig, sensing_range: float) -> np.ndarray:
    """(len(points), len(seeds)) observed fractions."""
    from ._figures_learning import run_jobs

    scores = run_jobs(_jobs(points, seeds, cfg.ticks, sensing_range), cfg.workers)
    return np.array(scores, dtype=float).reshape(len(points), len(seeds))


def _plain(d: dict) -> dict:
    """paired_difference's result with numpy numbers made JSON's."""
    return {k: ([float(x) for x in v] if isinstance(v, list) else (int(v) if k in ("wins", "seeds") else float(v)))
            for k, v in d.items()}


def search(cfg: SearchConfig, seed: int, sensing_range: float = 1000.0,
           progress: Progress | None = None) -> dict:
    """Run the cross-entropy method; the result's ``controller_params`` are the final mean's."""
    cfg.check()
    if seed in range(1, 31):
        raise ValueError(f"--seed {seed} is an evaluation seed (1-30); use a tuning seed 1000-1099")
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    dim = len(fam.FAMILY)
    mean, sigma = fam.LITERAL_UNIT.copy(), np.full(dim, cfg.sigma)
    rules = list(fam.RULES)
    probs = np.full(len(rules), 1.0 / len(rules))
    literal = (fam.LITERAL_UNIT, fam.LITERAL_RULE)
    pool = np.arange(cfg.fitness_seeds[0], cfg.fitness_seeds[1] + 1)
    curve, seeds_used = [], []
    for g in range(cfg.generations):
        seeds = sorted(int(s) for s in rng.choice(pool, cfg.seeds_per_generation, replace=False))
        seeds_used.append(seeds)
        points = [(mean.copy(), rules[int(np.argmax(probs))])]
        for _ in range(cfg.population - 1):
            u = np.clip(mean + sigma * rng.standard_normal(dim), 0.0, 1.0)
            points.append((u, rules[int(rng.choice(len(rules), p=probs))]))
        scores = _score(points + [literal], seeds, cfg, sensing_range)
        fitness = scores[:-1].mean(axis=1)
        order = np.argsort(-fitness, kind="stable")[: cfg.elite]
        elite_u = np.array([points[i][0] for i in order])
        a = cfg.smoothing
        mean = (1 - a) * mean + a * elite_u.mean(axis=0)
        sigma = np.maximum((1 - a) * sigma + a * elite_u.std(axis=0), cfg.min_sigma)
        freq = np.array([sum(points[i][1] == r for i in order) for r in rules], dtype=float) / cfg.elite
        probs = (1 - a) * probs + a * freq
        probs = np.maximum(probs, cfg.min_rule_probability)
        probs /= probs.sum()
        row = (g, float(fitness[0]), float(fitness[order[0]]), float(fitness[order].mean()),
               float(scores[-1].mean()), float(sigma.mean()))
        curve.append(row)
        if progress:
            progress(f"forces: generation {g + 1}/{cfg.generations} seeds {seeds[0]}..{seeds[-1]}: "
                     f"mean candidate {row[1]:.3f}, best {row[2]:.3f}, elite {row[3]:.3f}, literal {row[4]:.3f}, "
                     f"rule {rules[int(np.argmax(probs))]} ({probs.max():.2f}), sigma {row[5]:.3f} "
                     f"({time.perf_counter() - t0:.0f} s)")
    rule = rules[int(np.argmax(probs))]
    values = fam.from_unit(mean)
    vseeds = list(range(cfg.validation_seeds[0], cfg.validation_seeds[1] + 1))
    if progress:
        progress(f"forces: validation of the final mean against the literal A-CMOMMT on seeds "
                 f"{vseeds[0]}-{vseeds[-1]}")
    val = _score([(mean, rule), literal], vseeds, cfg, sensing_range)
    from ._stats import paired_difference

    return {"values": values, "rule": rule, "unit_mean": mean, "sigma": sigma, "rule_probabilities": probs,
            "controller_params": fam.controller_params(values, rule, sensing_range),
            "curve": np.array(curve), "fitness_seeds_used": seeds_used, "validation_seeds": vseeds,
            "validation": {"learned": float(val[0].mean()), "literal": float(val[1].mean()),
                           "learned_minus_literal": _plain(paired_difference(list(map(float, val[0])), list(map(float, val[1]))))},
            "seconds": round(time.perf_counter() - t0, 1)}


def train_forces(out: str | Path, cfg: SearchConfig, seed: int, scenario: str = "deploy/scenarios/cmommt-paper.toml",
                 sensing_range: float = 1000.0, progress: Progress | None = None) -> dict:
    """Search, then write the policy file (kind ``forces``); returns its header's params plus seconds."""
    r = search(cfg, seed, sensing_range, progress)
    params = {"method": "cross-entropy", "config": asdict(cfg), "family": list(fam.NAMES),
              "family_values": dict(zip(fam.NAMES, map(float, r["values"]))), "weight_rule": r["rule"],
              "rule_probabilities": dict(zip(fam.RULES, map(float, r["rule_probabilities"]))),
              "controller_params": r["controller_params"], "sensing_range": float(sensing_range),
              "fitness_seeds_used": r["fitness_seeds_used"], "validation_seeds": r["validation_seeds"],
              "validation": r["validation"], "curve_columns": list(CURVE_COLUMNS), "train_seconds": r["seconds"]}
    save_policy(out, "forces", params, seed=seed, scenario=scenario, curve=r["curve"], unit_mean=r["unit_mean"],
                sigma=r["sigma"])
    return dict(params, kind="forces", seed=seed, seconds=r["seconds"])
