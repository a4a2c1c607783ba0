"""A-CMOMMT's force-field family as a point in [0, 1]^10 plus a weight rule.

Policy search (deploy/_policy_search.py) moves through this family; the literal
A-CMOMMT (robot_agent.controllers._cmommt.FORCE_PARAMS defaults, weight rule
``nearby``) is one point of it (``LITERAL``). Each coordinate maps linearly to
one physical quantity between ``lo`` and ``hi``; the distances are chained
ratios (do1 = ratio x do2, do2 = ratio x do3) so that every point satisfies
0 < do1 < do2 < do3 and 0 < dr1 < dr2, which the force profiles require.

``controller_params(values, rule, sensing_range)`` turns a point into the
FORCE_PARAMS overrides an ``a-cmommt`` (or ``learned-forces``) controller reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robot_agent.controllers._forces import WEIGHT_RULES

# columns of a policy search's training curve (deploy/_policy_search.py writes it, _policy checks it)
CURVE_COLUMNS = ("generation", "mean_candidate", "best", "elite_mean", "literal", "sigma_mean")


@dataclass(frozen=True)
class Dimension:
    name: str
    lo: float
    hi: float
    literal: float  # the literal A-CMOMMT's value
    help: str


FAMILY = (
    Dimension("attract_range", 0.5, 2.0, 1.0, "do3 / sensing range: where a target's pull ends"),
    Dimension("attract_peak", 0.1, 0.95, 0.75, "do2 / do3: where the pull is strongest"),
    Dimension("attract_back_off", 0.05, 0.95, 0.4 / 0.75, "do1 / do2: nearer than do1 the robot backs off"),
    Dimension("repel_range", 0.1, 2.0, 1.0, "dr2 / sensing range: where a teammate's push ends"),
    Dimension("repel_full", 0.02, 0.98, 0.4, "dr1 / dr2: nearer than dr1 the push is full"),
    Dimension("shared_weight", 0.0, 1.0, 0.5, "w_lk of a target a teammate observes (the rule says which)"),
    Dimension("covered_search", 0.0, 2.0, 0.0, "search pull added when every target in view is covered"),
    Dimension("search_gain", 0.05, 3.0, 1.0, "pull along the wander heading when no target is in view"),
    Dimension("search_turn_probability", 0.0, 0.3, 0.05, "wander: chance per tick of a new heading"),
    Dimension("robot_size", 5.0, 200.0, 40.0, "goal = position + robot_size x resultant (speed scale)"),
)
NAMES = tuple(d.name for d in FAMILY)
LO = np.array([d.lo for d in FAMILY])
HI = np.array([d.hi for d in FAMILY])
LITERAL_VALUES = np.array([d.literal for d in FAMILY])
LITERAL_RULE = "nearby"
RULES = WEIGHT_RULES


def to_unit(values: np.ndarray) -> np.ndarray:
    return (np.asarray(values, dtype=float) - LO) / (HI - LO)


def from_unit(u: np.ndarray) -> np.ndarray:
    return LO + np.clip(np.asarray(u, dtype=float), 0.0, 1.0) * (HI - LO)


LITERAL_UNIT = to_unit(LITERAL_VALUES)


def controller_params(values: np.ndarray, rule: str, sensing_range: float) -> dict:
    """The FORCE_PARAMS overrides of one point (values in physical units, see FAMILY)."""
    if rule not in RULES:
        raise ValueError(f"weight rule {rule!r}; allowed: {', '.join(RULES)}")
    v = dict(zip(NAMES, (float(x) for x in values)))
    do3 = v["attract_range"] * sensing_range
    do2 = v["attract_peak"] * do3
    dr2 = v["repel_range"] * sensing_range
    return {"do1": v["attract_back_off"] * do2, "do2": do2, "do3": do3,
            "dr1": v["repel_full"] * dr2, "dr2": dr2, "weight_rule": rule,
            "shared_weight": v["shared_weight"], "covered_search": v["covered_search"],
            "search_gain": v["search_gain"], "search_turn_probability": v["search_turn_probability"],
            "robot_size": v["robot_size"]}
