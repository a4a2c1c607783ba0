"""Helpers shared by the world service's integration tests."""

from __future__ import annotations

from pathlib import Path

import swarm_bus

HERE = Path(__file__).parent


def scenario_file(tmp_path: Path, name: str = "scenario.json", **overrides) -> Path:
    """tests/world/minimal.toml with dotted overrides, written as the JSON a child process reads."""
    sc = swarm_bus.load_scenario(HERE / "minimal.toml").with_overrides(**overrides)
    path = tmp_path / name
    swarm_bus.dump_scenario(sc, path)
    return path
