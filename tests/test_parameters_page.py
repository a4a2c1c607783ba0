"""docs/parameters.md's table of the fixed CMOMMT set says what cmommt-paper.toml resolves to.

Each row with a scenario field (`world.arena_radius`, `robots[0].count`, ...) is checked
against the scenario as swarm_bus's loader resolves it (file values and schema defaults),
so the page cannot drift from the scenario, and a row the page must carry cannot go."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from swarm_bus import load_scenario

REPO = Path(__file__).resolve().parent.parent
PAGE = REPO / "docs" / "parameters.md"
SCENARIO = REPO / "deploy" / "scenarios" / "cmommt-paper.toml"
SECTION = "## 1. The fixed CMOMMT parameters"
# The seed's comparison: these must each be on the page.
REQUIRED = {"world.arena_radius", "world.sensing_range", "robots[0].count", "world.targets", "ticks",
            "bodies.cmommt.max_speed", "world.target_speed", "world.target_motion",
            "world.heading_change_probability", "robots[0].start"}


def fixed_rows() -> dict[str, str]:
    """scenario field -> the value cell, for the rows of section 1's table."""
    text = PAGE.read_text(encoding="utf-8")
    assert SECTION in text, f"{PAGE} has no section {SECTION!r}"
    section = text.split(SECTION, 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and re.fullmatch(r"`[^`]+`", cells[2]):
            rows[cells[2].strip("`")] = cells[1]
    return rows


def resolve(scenario, field: str):
    value: object = scenario
    for name, index in re.findall(r"([A-Za-z_]+)|\[(\d+)\]", field):
        if index:
            value = value[int(index)]
        elif name == "robots" and value is scenario:
            value = scenario.groups
        elif isinstance(value, dict):
            value = value[name]
        else:
            value = getattr(value, name)
    return value


def same(cell: str, actual) -> bool:
    if isinstance(actual, list):  # start poses: none given = uniform in the disc from the seed
        return not actual and cell.startswith("uniform in the disc")
    if isinstance(actual, str):
        return cell.split()[0] == actual
    return math.isclose(float(cell.split()[0]), float(actual), rel_tol=1e-5, abs_tol=1e-12)


def test_the_page_lists_the_fixed_set():
    missing = REQUIRED - set(fixed_rows())
    assert not missing, f"docs/parameters.md section 1 lacks rows for {sorted(missing)}"


@pytest.mark.parametrize("field", sorted(fixed_rows()) if PAGE.is_file() else ["(no page)"])
def test_each_listed_value_is_what_the_scenario_resolves_to(field):
    scenario = load_scenario(SCENARIO)
    cell = fixed_rows()[field]
    actual = resolve(scenario, field)
    assert same(cell, actual), f"docs/parameters.md says {field} = {cell!r}; {SCENARIO.name} resolves it to {actual!r}"


def test_the_force_distances_on_the_page_are_the_controllers_defaults():
    from robot_agent.controllers._cmommt import SHARED_WEIGHT, ForceController

    scenario = load_scenario(SCENARIO)
    sensing = scenario.world["sensing_range"]
    do1, do2, do3, dr1, dr2 = ForceController("a-cmommt", {}, True).ranges(sensing)
    text = PAGE.read_text(encoding="utf-8")
    for name, value in (("do1", do1), ("do2", do2), ("do3", do3), ("dr1", dr1), ("dr2", dr2)):
        row = next((ln for ln in text.splitlines() if ln.startswith(f"| {name} |")), None)
        assert row is not None, f"docs/parameters.md has no row for {name}"
        assert f"({value:g})" in row, f"docs/parameters.md row {name}: {row!r}; the default is {value:g}"
    row = next(ln for ln in text.splitlines() if ln.startswith("| w_lk's lowered value"))
    assert f"| {SHARED_WEIGHT:g} |" in row, row
