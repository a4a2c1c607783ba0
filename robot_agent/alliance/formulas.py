"""The seed's formulas of ALLIANCE / L-ALLIANCE (section 3.1.3), one function each, on plain
numbers: the AllianceCore (robot_agent/alliance/_core.py) composes them at every step, and
its docstring says how each reads the seed where the seed is silent.

t and dt are seconds; rates are motivation per second; factors are 0 or 1."""

from __future__ import annotations

import math

EPS = 1e-9  # float slack of the comparisons with theta and between task times


def task_time(trials) -> float:
    """task_time_i(k, j): the mean of the last mu trials + their (population) standard deviation."""
    n = len(trials)
    mean = sum(trials) / n
    return mean + math.sqrt(sum((x - mean) ** 2 for x in trials) / n)


def sensory_feedback(feedback: dict[str, bool], j: str) -> int:
    """1 when the mission's feedback says behaviour set j is applicable."""
    return 1 if feedback.get(j, False) else 0


def activity_suppression(j: str, active: str | None) -> int:
    """0 while another behaviour set of this robot is active."""
    return 0 if active is not None and active != j else 1


def learning_impatience(performed: bool) -> int:
    """Active phase: 0 while a present teammate performs the task ("Performing")."""
    return 0 if performed else 1


def impatience_reset(restarted: bool) -> int:
    """0 when a teammate (re)started the task since the last step ("Episodes")."""
    return 0 if restarted else 1


def boredom(previous: float, rate: float, dt: float, any_active: bool) -> float:
    """boredom_i(t) = prod_j activity_suppression_ij * (boredom_i(t-1) + rate * dt)."""
    return 0.0 if any_active else previous + rate * dt


def task_category(own: float, others_min: float | None, performed: bool, no_knowledge: bool) -> int:
    """1 when this robot's task_time is the least of the robots able to do it (ties count),
    no present teammate performs it and some trial is known; else 2."""
    best = others_min is None or own <= others_min + EPS
    return 1 if best and not performed and not no_knowledge else 2


def learned_robot_influence(category: int, bored: bool, performed: bool, teammate_able: bool) -> int:
    """0 for a category-2 task nobody performs while not bored and a present teammate can do it."""
    return 0 if category == 2 and not bored and not performed and teammate_able else 1


def scale_factor(min_delay: float, max_delay: float, high: float, low: float) -> float:
    """(max_delay - min_delay) / (high - low); 0 when every known task time is equal."""
    return (max_delay - min_delay) / (high - low) if high - low > EPS else 0.0


def delta_fast(theta: float, category: int, own: float, low: float, scale: float, min_delay: float, max_delay: float) -> float:
    """theta / (min_delay + (own - low) * scale) in category 2, theta / (max_delay - ...) in 1."""
    if category == 2:
        delay = min_delay + (own - low) * scale
    else:
        delay = max_delay - (own - low) * scale
    return theta / max(delay, EPS)


def phi(strategy: str, teammate_time: float, own: float) -> float:
    """phi_ij(k): how long k's attempt slows this robot: task_time(k, j) (III), own (II, I)."""
    return teammate_time if strategy == "III" else own


def delta_slow(theta: float, phi_k: float) -> float:
    """theta / phi_ij(k)."""
    return theta / max(phi_k, EPS)


def impatience(fast: float, slow: list[float]) -> float:
    """min_k delta_slow(k) over the teammates whose attempt is younger than phi(k), else delta_fast."""
    return min(slow) if slow else fast


def psi(strategy: str, own: float, teammate_times: list[float]) -> float:
    """psi_ij: time before yielding: min over present teammates' task_time (II), own (III, I)."""
    return min(teammate_times) if strategy == "II" and teammate_times else own


def give_up_time(lambda_factor: float, task_time: float) -> float:
    """lambda_ij = lambda_factor * task_time; never (inf) when lambda_factor is 0."""
    return lambda_factor * task_time if lambda_factor > 0 else math.inf


def acquiescence(active_for: float, psi_ij: float, lambda_ij: float, performed: bool) -> int:
    """0 when active for more than psi while a teammate performs the task, or for more than lambda."""
    return 0 if (active_for > psi_ij and performed) or active_for > lambda_ij else 1


def random_increment(theta: float, uniform: float, dt: float, period: float) -> float:
    """Active phase: theta * U(0,1) per increment period, as a rate over dt."""
    return theta * uniform * dt / period


def motivation(previous: float, increment: float, *factors: int) -> float:
    """m_ij(t) = [m_ij(t-1) + increment] * the product of the 0/1 factors."""
    return previous + increment if all(factors) else 0.0


def action_selection(candidates: list[tuple[str, int, float]]) -> str:
    """Of (set, category, own task_time) in declared order: category 1 before 2, the longest
    own task_time first in 1, the shortest in 2, then the declared order."""
    ranked = min(range(len(candidates)), key=lambda n: (candidates[n][1], -candidates[n][2] if candidates[n][1] == 1 else candidates[n][2], n))
    return candidates[ranked][0]
