"""Finding a scenario by path or by the name of a shipped one, and applying command-line overrides."""

from __future__ import annotations

import copy
import re
import time
from pathlib import Path

from swarm_bus import Scenario, ScenarioError, load_scenario, parse_scenario

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

# swarm demo: cmommt-paper with one robot killed at tick 300 and restarted at 600.
DEMO_BASE = "cmommt-paper"
DEMO_VICTIM = "r3"
DEMO_FAULTS = [
    {"at": 300, "kind": "kill", "target": DEMO_VICTIM},
    {"at": 600, "kind": "restart", "target": DEMO_VICTIM},
]


def shipped() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def find_scenario(name_or_path: str) -> Path:
    """A file path, or the name of a shipped scenario ('cmommt-paper')."""
    p = Path(name_or_path)
    if p.exists():
        return p
    q = SCENARIO_DIR / f"{name_or_path}.toml"
    if "/" not in name_or_path and q.exists():
        return q
    raise ScenarioError("(file)", f"no scenario file {name_or_path!r}; shipped scenarios: {', '.join(shipped())}")


def parse_scale(items: list[str]) -> list[tuple[str, int]]:
    out = []
    for item in items:
        m = re.fullmatch(r"([A-Za-z0-9_-]+)=(\d+)", item)
        if not m:
            raise ScenarioError("--scale", f"{item!r}: expected GROUP=N, e.g. r=20")
        out.append((m.group(1), int(m.group(2))))
    return out


def resolve(name_or_path: str | Scenario, *, scale: list[str] = (), seed: int | None = None, ticks: int | None = None,
            mode: str | None = None) -> Scenario:
    """Load and apply overrides; everything is validated again after each change."""
    sc = name_or_path if isinstance(name_or_path, Scenario) else load_scenario(find_scenario(name_or_path))
    for group, count in parse_scale(list(scale)):
        sc = sc.scaled(group, count)
    changes = {}
    if seed is not None:
        changes["seed"] = seed
    if ticks is not None:
        changes["ticks"] = ticks
    if mode is not None:
        changes["mode"] = mode
    if changes:
        if ticks is not None:
            # faults after the shortened end would be rejected; a shorter run simply does not reach them
            raw = copy.deepcopy(sc.raw)
            raw["faults"] = [f for f in raw.get("faults", []) if isinstance(f, dict) and f.get("at", 0) <= ticks]
            sc = parse_scenario(raw, sc.source)
        sc = sc.with_overrides(**changes)
    return sc


def demo_scenario() -> Scenario:
    base = load_scenario(find_scenario(DEMO_BASE))
    raw = copy.deepcopy(base.raw)
    raw["name"] = "demo"
    raw["description"] = f"{DEMO_BASE} with {DEMO_VICTIM} killed at tick 300 and restarted at 600"
    raw["faults"] = list(raw.get("faults", [])) + copy.deepcopy(DEMO_FAULTS)
    return parse_scenario(raw, base.source)


def default_out(scenario: Scenario, root: str | Path = "runs") -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{scenario.name}-{stamp}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = Path(f"{base}-{n}")
    return out
