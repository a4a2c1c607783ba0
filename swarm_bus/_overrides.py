"""Scenario overrides by field path: one syntax for `--set FIELD=VALUE`, ``with_overrides``
and a sweep grid's ``[overrides]``.

A path is names and list indices: ``world.targets``, ``robots[0].count``. The spelling
documented is ``robots[0].count``; ``robots.0.count`` (a number between dots indexes a
list) is accepted too, since a TOML key cannot hold brackets unquoted.
"""

from __future__ import annotations

import re
import tomllib
from typing import Any

from ._explain import ScenarioError, path_text

PATH_HELP = "a field path like world.targets or robots[0].count (robots.0.count works too)"
_NAME = re.compile(r"[^.\[\]\s=]+")
_INDEX = re.compile(r"\[(\d+)\]")


def parse_path(path: str) -> list[str | int]:
    """'robots[0].count' or 'robots.0.count' -> ['robots', 0, 'count']; ScenarioError naming
    the path and what a path may be otherwise."""
    def refuse(why: str) -> ScenarioError:
        return ScenarioError(path or "(top)", f"{why}; expected {PATH_HELP}")

    steps: list[str | int] = []
    i = 0
    while i < len(path):
        if path[i] == "[":
            m = _INDEX.match(path, i)
            if m is None or not steps:
                raise refuse(f"{path[i:]!r} is not a list index [N] after a field name")
            steps.append(int(m.group(1)))
            i = m.end()
            continue
        if steps:
            if path[i] != ".":
                raise refuse(f"{path[i:]!r} follows {path[:i]!r}; expected '.NAME' or '[N]' there")
            i += 1
        m = _NAME.match(path, i)
        if m is None:
            raise refuse("an empty name" if i == len(path) or path[i] in ".[]" else f"{path[i]!r} cannot be in a name")
        name = m.group(0)
        if name.isdigit() and not steps:
            raise refuse("a path starts with a table's field name")
        steps.append(int(name) if name.isdigit() else name)
        i = m.end()
    if not steps:
        raise refuse("an empty path")
    return steps


def canonical_path(path: str) -> str:
    """The documented spelling of a path: 'robots.0.count' -> 'robots[0].count'."""
    return path_text(parse_path(path))


def set_path(raw: dict, path: str, value: Any) -> None:
    """Set the field at `path` in raw scenario tables (missing tables are made; a list
    entry must exist). ScenarioError names the path and what is there instead."""
    steps = parse_path(path)
    node: Any = raw
    for i, st in enumerate(steps):
        where, last = path_text(steps[: i + 1]), i == len(steps) - 1
        if isinstance(st, int):
            if not isinstance(node, list):
                raise ScenarioError(where, f"{path_text(steps[:i])} is not a list, so [{st}] indexes nothing")
            if st >= len(node):
                have = f"indices 0 to {len(node) - 1}" if node else "none: the list is empty"
                raise ScenarioError(where, f"no entry {st} in {path_text(steps[:i])} (entries: {have})")
        elif not isinstance(node, dict):
            raise ScenarioError(where, f"{path_text(steps[:i])} is a value, not a table with fields")
        elif not last and st not in node:
            if isinstance(steps[i + 1], int):
                raise ScenarioError(where, f"no list {st!r} to index")
            node[st] = {}
        if last:
            node[st] = value
        else:
            node = node[st]


def parse_set(item: str) -> tuple[str, Any]:
    """'world.targets=5' -> ('world.targets', 5). The value is read as TOML (5, 0.5, true,
    "text", [1, 2]); anything that is not a TOML value is taken as a string."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ScenarioError("--set", f"{item!r}: expected FIELD=VALUE, e.g. world.targets=5 or robots[0].count=3")
    parse_path(key)
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()
    return key, value
