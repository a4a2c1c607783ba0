"""msgspec's validation errors said for people: the one explainer of the wire's decode
(InvalidMessage) and the scenario's checks (ScenarioError).

``explain`` reads the error's path (``$.faults[2].params.probability``), walks the
type it was converting to and the raw value alongside, and says what is wrong in
the terms of the field: the value, and what is allowed there (a range, the choices,
the keys a table takes). Paths are steps (names, list indices, Ellipsis for a map
value msgspec does not name) and are written as ``faults[2].params.probability``.
"""

from __future__ import annotations

import math
import re
from typing import Any

import msgspec
from msgspec import inspect as mi

from ._fields import PATTERN_HELP

_AT = re.compile(r"^(?P<detail>.*?)(?: - at (?P<key>`key` in )?`(?P<path>[^`]*)`)?$", re.S)
_TYPE_NAMES = {"int": "an integer", "float": "a number", "str": "a string", "bool": "a boolean (true or false)",
               "array": "a list", "object": "a table", "null": "nothing"}
_UNKNOWN = object()  # the raw value at a path that cannot be followed (a map value msgspec does not name)


def steps_of(path: str) -> list:
    """'$.faults[2].params' (or 'faults[2].params') -> ['faults', 2, 'params']; [...] is Ellipsis."""
    out: list = []
    path = path[1:] if path.startswith("$") else path
    for name, index in re.findall(r"\.?([^.\[\]]+)|\[(\d+|\.\.\.)\]", path):
        out.append(name if name else (Ellipsis if index == "..." else int(index)))
    return out


def path_text(steps: list) -> str:
    """['faults', 2, 'params'] -> 'faults[2].params' ('(top)' for none)."""
    s = ""
    for st in steps:
        s += f"[{st}]" if isinstance(st, int) else ("[...]" if st is Ellipsis else (f".{st}" if s else st))
    return s or "(top)"


def allowed(values) -> str:
    return ", ".join(repr(v) for v in values)


def _members(info: Any) -> list:
    while isinstance(info, mi.Metadata):  # a description wraps the type
        info = info.type
    if isinstance(info, mi.UnionType):
        return [t for t in info.types if not isinstance(t, mi.NoneType)]
    return [info]


def _pick(info: Any, value: Any) -> Any:
    """The member of a union that `value` was being converted to."""
    members = _members(info)
    if len(members) == 1 or info is None:
        return members[0]
    for m in members:
        if isinstance(m, mi.StructType) and isinstance(value, dict):
            if m.tag_field is None or value.get(m.tag_field) == m.tag:
                return m
        if isinstance(m, mi.ListType) and isinstance(value, list):
            return m
        if isinstance(m, mi.StrType) and isinstance(value, str):
            return m
    return members[0] if members else info


def _walk(info: Any, raw: Any, steps: list) -> tuple[Any, Any]:
    """(type info, raw value) at `steps` of an error path."""
    for st in steps:
        info = _pick(info, raw)
        try:
            raw = raw[st] if raw is not _UNKNOWN and st is not Ellipsis else _UNKNOWN
        except (LookupError, TypeError):
            raw = _UNKNOWN
        if isinstance(info, mi.StructType):
            info = next((f.type for f in info.fields if f.encode_name == st), None)
        elif isinstance(info, (mi.ListType, mi.DictType)):
            info = info.item_type if isinstance(info, mi.ListType) else info.value_type
        else:
            return None, raw
    return info, raw


def _tags(info: Any) -> list:
    return [m.tag for m in _members(info) if isinstance(m, mi.StructType) and m.tag is not None]


def _range(info: Any) -> str:
    lo, hi = getattr(info, "ge", None), getattr(info, "le", None)
    return f"allowed: {'-inf' if lo is None else f'{lo:g}'} to {'inf' if hi is None else f'{hi:g}'}"


def explain(error: msgspec.ValidationError, root: Any, raw: Any) -> tuple[list, str]:
    """(the path of what is wrong, as steps; what is wrong there) for `error`, raised while
    converting (or decoding) `raw` to the type `root`."""
    m = _AT.match(str(error))
    detail, steps = m.group("detail"), steps_of(m.group("path") or "$")
    info, value = _walk(mi.type_info(root), raw, steps)
    said = "a value" if value is _UNKNOWN else repr(value)
    if m.group("key"):
        return steps, f"map key: {detail[:1].lower() + detail[1:]}"
    if detail.startswith("Object contains unknown field `"):
        key = detail.split("`")[1]
        names = sorted(f.encode_name for f in getattr(_pick(info, value), "fields", ()))
        return steps + [key], f"unknown key; allowed keys here are: {', '.join(names) if names else 'none (this kind takes no params)'}"
    if detail.startswith("Object missing required field `"):
        key = detail.split("`")[1]
        structs = [s for s in _members(info) if isinstance(s, mi.StructType)]
        tags = _tags(info)
        if tags and key == structs[0].tag_field:
            return steps + [key], f"is required; allowed values are {allowed(tags)}"
        return steps + [key], "is required"
    if detail.startswith("Invalid value") and steps and isinstance(steps[-1], str):  # a union's tag
        tags = _tags(_walk(mi.type_info(root), raw, steps[:-1])[0])
        if tags:
            return steps, f"{said} is not allowed; allowed values are {allowed(tags)}"
    target = _pick(info, value) if info is not None else None
    if isinstance(target, mi.LiteralType) or detail.startswith("Invalid enum value"):
        return steps, f"{said} is not allowed; allowed values are {allowed(getattr(target, 'values', ()))}"
    got = re.match(r"Expected `([^`]*)`, got `([^`]*)`$", detail)
    if got:
        want = " or ".join(_TYPE_NAMES.get(t.strip(), t.strip()) for t in got.group(1).split("|"))
        return steps, f"expected {want}, got {got.group(2)}" + ("" if value is _UNKNOWN else f" {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        return steps, f"{value} is not a finite number; {_range(target)}"
    bound = re.match(r"Expected `(int|float)` (>=|<=|>|<) (\S+)$", detail)
    if bound:
        side = "below the minimum" if bound.group(2).startswith(">") else "above the maximum"
        return steps, f"{said} is {side} {bound.group(3)} ({_range(target)})"
    length = re.match(r"Expected `(str|array|object)` of length (>=|<=) (\d+)$", detail)
    if length:
        n = int(length.group(3))
        if length.group(1) == "str":
            if length.group(2) == ">=":
                return steps, "must not be empty"
            return steps, f"{said} is {len(value)} characters long; at most {n} are allowed"
        have = len(value) if hasattr(value, "__len__") else "?"
        side = "at least" if length.group(2) == ">=" else "at most"
        what = "start pose [x, y] or [x, y, heading]" if len(steps) >= 2 and steps[-2] == "start" else "list"
        return steps, f"expected a {what} of {side} {n} items, got {have}"
    regex = re.match(r"Expected `str` matching regex '(.*)'$", detail)
    if regex:
        pattern = regex.group(1)
        return steps, f"{said} is not allowed: {PATTERN_HELP.get(pattern, 'must match ' + pattern)}"
    return steps, detail[:1].lower() + detail[1:]


class ScenarioError(ValueError):
    """A bad scenario (or grid, or override): names the field and the allowed values."""

    def __init__(self, field: str, message: str):
        super().__init__(f"scenario field {field!r}: {message}")
        self.field = field
        self.message = message


def checked_convert(raw: Any, cls: Any, prefix: list | None = None) -> Any:
    """msgspec.convert, its error a ScenarioError at `prefix` + the error's path."""
    try:
        return msgspec.convert(raw, cls)
    except msgspec.ValidationError as e:
        steps, message = explain(e, cls, raw)
        raise ScenarioError(path_text((prefix or []) + steps), message) from None
