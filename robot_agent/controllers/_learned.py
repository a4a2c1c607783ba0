"""``learned-forces``: A-CMOMMT's force-field controller run with parameters a policy search learned.

The policy file (kind ``forces``, robot_agent/learning/_policy.py; written by
``swarm train forces``) holds the FORCE_PARAMS overrides that the search chose
within A-CMOMMT's family (robot_agent/learning/force_family.py). The controller
is ForceController itself (cooperative, as a-cmommt), so with the literal
A-CMOMMT's values it is a-cmommt; any difference comes from the learned values.
The arena wall stays the scenario's (the mission fills in arena_radius).
"""

from __future__ import annotations

from ._cmommt import _WALL_PARAMS, ForceController, Param

LEARNED_FORCES_PARAMS = {
    "policy": Param("", "policy file of kind forces (default: the shipped "
                        "robot_agent/learning/policies/forces-cem.npz)"),
    **_WALL_PARAMS,
}


def make_learned_forces(params: dict) -> ForceController:
    from robot_agent.learning._policy import load_policy, resolve_policy_path

    params = dict(params)
    file = resolve_policy_path("forces", params.pop("policy", None) or None)
    header, _ = load_policy(file, "forces")
    return ForceController("learned-forces", {**header["controller_params"], **params}, cooperative=True)
