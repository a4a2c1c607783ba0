"""How CMOMMT's behaviour sets are selected under each reading of ALLIANCE (docs/parameters.md,
"CMOMMT's behaviour sets under ALLIANCE").

For cmommt-paper on seeds 1-3 (deploy.sim.simulate), the share of activity broadcasts sent with a
target in view that name `track`, sent with none that name `search`, and naming no set at all,
with A per seed (the controller reads no ALLIANCE state, so A is the same in every row). The
"shared" rows rebuild the sets with per_robot = False: the team's one `track` task.

    python bench/cmommt_alliance.py
"""

from __future__ import annotations

import json
from unittest import mock

READINGS = [  # (name, per-robot tasks, alliance overrides)
    ("shared, adaptive, lambda 3 (the code before)", False, {"alliance.lambda_factor": 3.0}),
    ("shared, plain ALLIANCE (phase none, fixed_delta_slow 0)", False, {"alliance.phase": "none",
                                                                       "alliance.lambda_factor": 3.0}),
    ("shared, plain ALLIANCE, lambda 0, fixed_psi 1e6", False, {"alliance.phase": "none", "alliance.fixed_psi": 1e6}),
    ("shared, adaptive, boredom_threshold 0, lambda 3", False, {"alliance.boredom_threshold": 0.0,
                                                                "alliance.lambda_factor": 3.0}),
    ("per-robot, adaptive, lambda 0 (ours)", True, {}),
    ("per-robot, plain ALLIANCE, lambda 0", True, {"alliance.phase": "none"}),
]


def measure(per_robot: bool, overrides: dict, seeds=(1, 2, 3)) -> dict:
    import swarm_bus
    from deploy.sim import simulate
    from robot_agent import _cmommt_mission
    from robot_agent.alliance import BehaviourSet

    def sets():
        return [BehaviourSet(name=n, task=n, per_robot=per_robot) for n in (_cmommt_mission.TRACK, _cmommt_mission.SEARCH)]

    sc = swarm_bus.load_scenario("cmommt-paper")
    if overrides:
        sc = sc.with_overrides(**overrides)
    n = seen = seen_track = blind_search = idle = 0
    scores = []
    with mock.patch.object(_cmommt_mission, "cmommt_behaviour_sets", sets):
        for seed in seeds:
            run = simulate(sc, seed=seed, keep_truths=False)
            scores.append(run.score.get("A"))
            for a in (a for acts in run.activities for a in acts):
                n += 1
                seen += bool(a.observed_targets)
                seen_track += bool(a.observed_targets) and a.behaviour == "track"
                blind_search += not a.observed_targets and a.behaviour == "search"
                idle += a.behaviour == ""
    return {"A": scores, "track_when_seen": round(seen_track / max(seen, 1), 3),
            "search_when_blind": round(blind_search / max(n - seen, 1), 3), "idle": round(idle / n, 3),
            "broadcasts": n}


def main() -> None:
    for name, per_robot, overrides in READINGS:
        print(json.dumps({"reading": name, **measure(per_robot, overrides)}), flush=True)


if __name__ == "__main__":
    main()
