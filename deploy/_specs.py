"""Every process of a run as a ProcessSpec (the table in docs/architecture.md): pure, shared by
the launcher (`swarm up`, deploy/_up.py) and each host's `swarm node` (deploy/_node.py)."""

from __future__ import annotations

import sys
from pathlib import Path

from swarm_bus import Scenario, keys

from ._child import ProcessSpec

PY = sys.executable
PROGRAMS = {"monitor": [PY, "-m", "monitor"], "world": [PY, "-m", "world_service"], "robot": [PY, "-m", "robot_agent"]}


def process_specs(scenario: Scenario, scenario_file: Path, out: Path, swarm_id: str, session_args: list[str],
                  programs: dict | None = None, identity=None, first_incarnations: dict | None = None) -> dict:
    """The command line of every process of the run (the table in docs/architecture.md).
    `programs` replaces the program part per role (tests run stand-ins); `identity(name)`
    gives a process's own credential flags (docs/security.md), kept across its restarts."""
    prog = dict(PROGRAMS, **(programs or {}))
    common = ["--scenario", str(scenario_file), "--swarm-id", swarm_id]

    def own(name: str) -> list[str]:
        return [*session_args, *(identity(name) if identity else [])]

    monitor = ProcessSpec("monitor", [*prog["monitor"], *common, "--out", str(out), *own("monitor")])
    world = ProcessSpec("world", [*prog["world"], *common, "--out", str(out), *own("world")])
    first = first_incarnations or {}
    robots = [ProcessSpec(keys.process_name("robot", r.id), [*prog["robot"], "--id", r.id, *common,
                                                            *own(keys.process_name("robot", r.id))],
                          incarnation_flag=True, exits_at_end=True,
                          first_incarnation=first.get(keys.process_name("robot", r.id), 0)) for r in scenario.robots]
    return {"monitor": monitor, "world": world, "robots": robots}
