"""The JSON Schema of scenario files, every installed plugin's parameters included (what
taplo / Even Better TOML validate with; `swarm schema`): the schema's Structs (_schema) and the
plugins' (_plugins) joined, so that neither of those two modules needs the other's half."""

from __future__ import annotations

import msgspec

from . import _plugins
from ._schema import Group, ScenarioFile


def _plugin_schemas(problems: list | None) -> dict[str, dict[str, type]]:
    """kind -> name -> params Struct of every plugin that loads (a broken one is left out,
    as the validator refuses it, and its error goes to `problems`)."""
    out: dict[str, dict[str, type]] = {"controller": {}, "mission": {}}
    for kind, listed in (("controller", _plugins.controller_names()), ("mission", _plugins.mission_names())):
        for n in listed:
            try:
                out[kind][n] = _plugins.controller_params_schema(n) if kind == "controller" else _plugins.load(kind, n).params
            except (KeyError, ImportError, AttributeError, TypeError, ValueError) as e:
                if problems is not None:
                    problems.append(str(e))
    return out


def scenario_json_schema(problems: list | None = None) -> dict:
    """A JSON Schema of scenario files, every installed plugin's parameters included.
    Draft-07 (``definitions``, if/then): the draft editors' TOML tooling reads most widely.
    A "package.module:factory" plugin's parameters cannot be known here: any table passes."""
    plugins = _plugin_schemas(problems)
    tops, defs = msgspec.json.schema_components([ScenarioFile], ref_template="#/definitions/{name}")
    top = tops[0]
    own = {k: set(_plugins.names(k, _plugins.OWN_DISTRIBUTION)) for k in plugins}
    refs: dict[str, dict[str, dict]] = {"controller": {}, "mission": {}}
    for kind, table in plugins.items():
        done: dict[type, dict] = {}
        for n, t in table.items():
            if t not in done:
                # ours keep their Struct names; anyone else's are prefixed, so that two plugins'
                # "Params" never collide
                prefix = "" if n in own[kind] else f"{kind}.{n}."
                (ref,), more = msgspec.json.schema_components([t], ref_template=f"#/definitions/{prefix}{{name}}")
                defs.update({prefix + k: v for k, v in more.items()})
                done[t] = ref
            refs[kind][n] = done[t]
    group = defs["Group"]
    any_table = {"type": "object"}
    for kind in ("controller", "mission"):
        names = list(refs[kind])
        group["properties"][kind] = {**{k: v for k, v in group["properties"][kind].items() if k != "type"},
                                     "anyOf": [{"enum": names}, {"type": "string", "pattern": _plugins.PATH_PATTERN}]}
        if kind == "mission":
            group["properties"][kind]["anyOf"][0]["enum"] = ["", *names]
    cases = [{"if": {"properties": {"controller": {"const": n}}, "required": ["controller"]},
              "then": {"properties": {"controller_params": ref}}} for n, ref in refs["controller"].items()]
    default = refs["controller"].get(Group().controller)
    if default is not None:
        cases.append({"if": {"not": {"required": ["controller"]}}, "then": {"properties": {"controller_params": default}}})
    cases += [{"if": {"properties": {"mission": {"const": n}}, "required": ["mission"]},
               "then": {"properties": {"mission_params": ref}}} for n, ref in refs["mission"].items()]
    group["allOf"] = cases
    group["properties"]["controller_params"] = {**group["properties"]["controller_params"], **any_table}
    defs["ScenarioFile"]["properties"]["controllers"] = {
        "type": "object", "description": "parameters per controller name",
        "properties": refs["controller"], "additionalProperties": False,
        "patternProperties": {_plugins.PATH_PATTERN: any_table}}
    return {"$schema": "http://json-schema.org/draft-07/schema#", "title": "alliance-swarm scenario",
            **top, "definitions": defs}
