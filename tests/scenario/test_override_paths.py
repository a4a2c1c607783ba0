"""One override path syntax (swarm_bus.parse_path): `--set`, with_overrides and a sweep grid's
[overrides] read robots[0].count (the documented spelling) and robots.0.count alike, and a
bad path is refused naming it and saying what a path may be."""

from __future__ import annotations

import pytest

import swarm_bus
from swarm_bus import ScenarioError, apply_sets, canonical_path, parse_path, parse_set, set_path


@pytest.mark.parametrize("path, steps", [
    ("world.targets", ["world", "targets"]),
    ("robots[0].count", ["robots", 0, "count"]),
    ("robots.0.count", ["robots", 0, "count"]),
    ("robots[1].start[0][2]", ["robots", 1, "start", 0, 2]),
    ("robots.1.start.0.2", ["robots", 1, "start", 0, 2]),
    ("bodies.r2.max_speed", ["bodies", "r2", "max_speed"]),
    ("ticks", ["ticks"]),
])
def test_both_spellings_are_one_path(path, steps):
    assert parse_path(path) == steps
    assert parse_path(canonical_path(path)) == steps


def test_the_documented_spelling_is_the_brackets():
    assert canonical_path("robots.0.count") == "robots[0].count"
    assert canonical_path("robots[0].count") == "robots[0].count"


@pytest.mark.parametrize("sets", [["robots[0].count=3"], ["robots.0.count=3"]])
def test_set_takes_either_spelling(sets):
    sc = swarm_bus.load_scenario("cmommt-paper")
    assert apply_sets(sc, sets).robot_ids == ["r0", "r1", "r2"]
    assert sc.with_overrides(**{sets[0].split("=")[0]: 3}).robot_ids == ["r0", "r1", "r2"]


@pytest.mark.parametrize("path, why", [
    ("", "an empty path"),
    ("robots[x].count", "'[x].count' is not a list index [N]"),
    ("robots[-1].count", "'[-1].count' is not a list index [N]"),
    ("world..targets", "an empty name"),
    ("world.", "an empty name"),
    (".world", "an empty name"),
    ("[0].count", "'[0].count' is not a list index [N] after a field name"),
    ("0.count", "a path starts with a table's field name"),
    ("robots[0]count", "'count' follows 'robots[0]'"),
    ("robots[0", "'[0' is not a list index"),
])
def test_a_bad_path_is_refused_naming_it_and_what_a_path_is(path, why):
    with pytest.raises(ScenarioError) as err:
        parse_path(path)
    assert err.value.field == (path or "(top)")
    assert err.value.message.startswith(why), err.value.message
    assert err.value.message.endswith("expected a field path like world.targets or robots[0].count "
                                      "(robots.0.count works too)")
    with pytest.raises(ScenarioError) as err:
        parse_set(f"{path}=3")
    assert err.value.field in (path or "(top)", "--set")


@pytest.mark.parametrize("path, field, message", [
    ("robots[5].count", "robots[5]", "no entry 5 in robots (entries: indices 0 to 0)"),
    ("robots.5.count", "robots[5]", "no entry 5 in robots (entries: indices 0 to 0)"),
    ("world[0]", "world[0]", "world is not a list, so [0] indexes nothing"),
    ("world.targets.x", "world.targets.x", "world.targets is a value, not a table with fields"),
    ("faults[0].at", "faults", "no list 'faults' to index"),
])
def test_a_path_to_nothing_says_what_is_there(path, field, message):
    raw = {"world": {"targets": 3}, "robots": [{"name": "r", "count": 1}]}
    with pytest.raises(ScenarioError) as err:
        set_path(raw, path, 1)
    assert (err.value.field, err.value.message) == (field, message)
    assert raw == {"world": {"targets": 3}, "robots": [{"name": "r", "count": 1}]}, "nothing changed"


def test_missing_tables_are_made():
    raw: dict = {}
    set_path(raw, "world.targets", 4)
    set_path(raw, "bodies.r2.max_speed", 9.0)
    assert raw == {"world": {"targets": 4}, "bodies": {"r2": {"max_speed": 9.0}}}
