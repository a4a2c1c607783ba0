"""The fault engine's pure core: validation, the schedule, and what each fault becomes.

A fault is a map {kind, target, at, duration, params, ident}. The schedule holds
the scenario's faults and run-time requests ordered by (at, arrival); ``due(tick)``
pops the ones whose ``at`` has come. ``plan(fault, tick)`` turns one into the
messages that apply it (docs/architecture.md "Faults"):

- process faults -> one ProcessControl for the supervisor (join -> action "start")
- link faults    -> one ImpairmentControl(tick) for every process
- capability     -> nothing here in lockstep (the world applies it from the BarrierAck);
                    a WorldControl in realtime
and, when ``duration > 0``, schedules the undoing fault at ``at + duration``.

Identity: scheduled fault i of the scenario has ident i+1, its undo ident + UNDO_BASE,
run-time requests REQUEST_BASE + n. Idents are stable across a monitor restart, so a
restarted monitor skips what its predecessor already applied (it reads them back from
the trace).
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, field
from typing import Any, Iterable

from swarm_bus import FAULT_KINDS, ImpairmentControl, ProcessControl, WorldControl
from swarm_bus import MAX_DEGRADE

UNDO_BASE = 1_000_000
REQUEST_BASE = 2_000_000

PROCESS_KINDS = ("kill", "stop", "pause", "resume", "restart", "replace", "join")
SERVICE_KINDS = ("world-kill", "monitor-kill")
LINK_KINDS = ("loss", "latency", "partition", "heal")
CAPABILITY_KINDS = ("degrade", "restore")  # restore only ever comes from a degrade's duration
ALL_KINDS = tuple(FAULT_KINDS) + ("restore",)
ROBOT_TARGET_KINDS = PROCESS_KINDS + CAPABILITY_KINDS

UNDO = {"pause": "resume", "kill": "restart", "stop": "restart", "loss": "heal", "latency": "heal",
        "partition": "heal", "degrade": "restore"}

# bounded like the wire's DegradeParams (swarm_bus.MAX_DEGRADE): a degrade is a fault, not a new world
DEGRADE_PARAMS = {
    "max_speed": (0.0, MAX_DEGRADE), "push_strength": (0.0, MAX_DEGRADE), "sensing_range": (0.0, MAX_DEGRADE),
    "sensor_noise_range": (0.0, MAX_DEGRADE), "sensor_miss_probability": (0.0, 1.0),
}
BURST_PARAMS = ("p_enter", "p_exit", "loss_bad", "loss_good")


class FaultError(ValueError):
    """A bad fault entry; names the field and what is allowed."""

    def __init__(self, where: str, message: str):
        super().__init__(f"{where}: {message}")
        self.where = where


def _num(where: str, v: Any, lo: float = 0.0, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise FaultError(where, f"expected a finite number, got {v!r}")
    if not lo <= v <= hi:
        raise FaultError(where, f"{v} is outside the allowed range [{lo}, {hi}]")
    return float(v)


def _robots(where: str, spec: Any, robot_ids: list[str], allow_all: bool = True) -> list[str]:
    """A comma list (or list) of robot ids; '' means all robots."""
    if isinstance(spec, str):
        items = [s.strip() for s in spec.split(",") if s.strip()]
    elif isinstance(spec, (list, tuple)):
        items = list(spec)
    else:
        raise FaultError(where, f"expected robot ids (a comma list), got {spec!r}")
    if not items:
        if not allow_all:
            raise FaultError(where, "needs at least one robot id")
        return []
    out = []
    for it in items:
        rid = it[len("robot/"):] if isinstance(it, str) and it.startswith("robot/") else it
        if rid not in robot_ids:
            raise FaultError(where, f"unknown robot {it!r}; robots are: {', '.join(robot_ids)}")
        out.append(rid)
    return out


def validate_fault(raw: Any, robot_ids: list[str], where: str = "fault", bodies: Iterable[str] | None = None) -> dict:
    """Check one fault entry and return it normalised ({kind, target, at, duration, params, ident})."""
    if hasattr(raw, "KIND") and hasattr(raw, "to_fields"):
        raw = raw.to_fields()
    if not isinstance(raw, dict):
        raise FaultError(where, f"expected a table, got {type(raw).__name__}")
    allowed_keys = {"kind", "target", "at", "duration", "params", "ident"}
    extra = set(raw) - allowed_keys
    if extra:
        raise FaultError(f"{where}.{sorted(extra)[0]}", f"unknown key; allowed keys are: {', '.join(sorted(allowed_keys))}")
    kind = raw.get("kind")
    if kind not in ALL_KINDS:
        raise FaultError(f"{where}.kind", f"{kind!r} is not a fault kind; allowed: {', '.join(FAULT_KINDS)}")
    target = raw.get("target", "")
    if not isinstance(target, str):
        raise FaultError(f"{where}.target", f"expected a string, got {target!r}")
    at = _num(f"{where}.at", raw.get("at", 0.0))
    duration = _num(f"{where}.duration", raw.get("duration", 0.0))
    params = raw.get("params", {}) or {}
    if not isinstance(params, dict):
        raise FaultError(f"{where}.params", f"expected a table, got {type(params).__name__}")
    params = dict(params)
    ident = raw.get("ident", 0)
    if isinstance(ident, bool) or not isinstance(ident, int) or ident < 0:
        raise FaultError(f"{where}.ident", f"expected a non-negative integer, got {ident!r}")

    def only(*names: str) -> None:
        for k in params:
            if k not in names:
                allowed = ", ".join(names) if names else "none"
                raise FaultError(f"{where}.params.{k}", f"unknown parameter for {kind}; allowed: {allowed}")

    if kind in ROBOT_TARGET_KINDS:
        target = _robots(f"{where}.target", target, robot_ids, allow_all=False)
        if len(target) != 1:
            raise FaultError(f"{where}.target", f"{kind} takes exactly one robot id, got {len(target)}")
        target = target[0]
    if kind in ("kill", "stop", "pause", "resume", "restart", "join"):
        only()
    elif kind == "replace":
        only("body", "controller", "policy")
        if not ("body" in params or "controller" in params):
            raise FaultError(f"{where}.params", "replace needs a body and/or a controller")
        for k in params:
            if not isinstance(params[k], str) or not params[k]:
                raise FaultError(f"{where}.params.{k}", f"expected a non-empty string, got {params[k]!r}")
        if bodies is not None and "body" in params and params["body"] not in set(bodies):
            raise FaultError(f"{where}.params.body", f"unknown body {params['body']!r}; allowed: {', '.join(sorted(bodies))}")
        from swarm_bus import controller_names  # the registry: plugin controllers included
        from swarm_bus._plugins import is_path  # a "package.module:factory" (the validator imports it)

        if "controller" in params and params["controller"] not in controller_names() and not is_path(params["controller"]):
            raise FaultError(f"{where}.params.controller",
                             f"{params['controller']!r}; allowed: {', '.join(controller_names())}")
    elif kind in SERVICE_KINDS:
        service = kind.split("-")[0]
        if target not in ("", service):
            raise FaultError(f"{where}.target", f"{kind} targets {service!r} (or ''), got {target!r}")
        target = service
        only("restart_after")
        if "restart_after" in params:
            params["restart_after"] = _num(f"{where}.params.restart_after", params["restart_after"])
    elif kind in ("loss", "latency"):
        _robots(f"{where}.target", target, robot_ids)
        if kind == "loss":
            only("probability", "burst", "dst")
            if "probability" not in params and "burst" not in params:
                raise FaultError(f"{where}.params", "loss needs probability (0..1) and/or burst")
            if "probability" in params:
                params["probability"] = _num(f"{where}.params.probability", params["probability"], 0.0, 1.0)
            if "burst" in params:
                b = params["burst"]
                if not isinstance(b, dict) or set(b) != set(BURST_PARAMS):
                    raise FaultError(f"{where}.params.burst", f"expected a table with exactly {', '.join(BURST_PARAMS)}")
                params["burst"] = {k: _num(f"{where}.params.burst.{k}", b[k], 0.0, 1.0) for k in BURST_PARAMS}
        else:
            only("latency", "jitter", "dst")
            if "latency" not in params:
                raise FaultError(f"{where}.params.latency", "is required (ticks in lockstep, seconds in realtime)")
            params["latency"] = _num(f"{where}.params.latency", params["latency"])
            params["jitter"] = _num(f"{where}.params.jitter", params.get("jitter", 0.0))
        if "dst" in params:
            params["dst"] = _robots(f"{where}.params.dst", params["dst"], robot_ids)
    elif kind == "partition":
        only("groups", "oneway")
        groups = params.get("groups")
        if not isinstance(groups, list) or not groups:
            raise FaultError(f"{where}.params.groups", "expected a list of groups of robot ids, e.g. [[\"r0\",\"r1\"],[\"r2\"]]")
        seen: set[str] = set()
        norm = []
        for gi, g in enumerate(groups):
            ids = _robots(f"{where}.params.groups[{gi}]", g, robot_ids, allow_all=False)
            dup = seen.intersection(ids)
            if dup:
                raise FaultError(f"{where}.params.groups[{gi}]", f"robot {sorted(dup)[0]!r} is in two groups")
            seen.update(ids)
            norm.append(ids)
        if len(norm) == 1:
            # one group: it is cut off from every other robot
            rest = [r for r in robot_ids if r not in seen]
            if not rest:
                raise FaultError(f"{where}.params.groups", "a single group holding every robot partitions nothing")
            norm.append(rest)
        params["groups"] = norm
        oneway = params.get("oneway", False)
        if not isinstance(oneway, bool):
            raise FaultError(f"{where}.params.oneway", f"expected true or false, got {oneway!r}")
        params["oneway"] = oneway
    elif kind == "heal":
        only()
    elif kind == "degrade":
        only(*DEGRADE_PARAMS, "stuck")
        if not params:
            raise FaultError(f"{where}.params", f"degrade needs at least one of: {', '.join(list(DEGRADE_PARAMS) + ['stuck'])}")
        for k, v in params.items():
            if k == "stuck":
                if not isinstance(v, bool):
                    raise FaultError(f"{where}.params.stuck", f"expected true or false, got {v!r}")
            else:
                params[k] = _num(f"{where}.params.{k}", v, *DEGRADE_PARAMS[k])
    if duration > 0 and kind not in UNDO:
        raise FaultError(f"{where}.duration", f"{kind} has nothing to undo; duration is allowed only for: {', '.join(UNDO)}")
    return {"kind": kind, "target": target, "at": at, "duration": duration, "params": params, "ident": ident}


def process_name(kind: str, target: str) -> str:
    return target if kind in SERVICE_KINDS else f"robot/{target}"


@dataclass
class FaultPlan:
    """How to apply one fault at one tick."""

    fault: dict  # the entry for BarrierAck.applied and the record (with "tick")
    process: ProcessControl | None = None
    impairment: ImpairmentControl | None = None
    world: WorldControl | None = None  # realtime path of capability faults
    self_kill: bool = False  # monitor-kill: acknowledge first, do not wait for the report
    undo: dict | None = None  # the undoing fault scheduled by this one


class FaultSchedule:
    """The pending faults of a run, and the link rules that faults have put in force."""

    def __init__(self, robot_ids: list[str], mode: str = "lockstep", faults: Iterable[Any] = (),
                 bodies: Iterable[str] | None = None, skip_idents: Iterable[int] = ()):
        self.robot_ids = list(robot_ids)
        self.mode = mode
        self.bodies = list(bodies) if bodies is not None else None
        self._heap: list = []
        self._order = itertools.count()
        self._requests = itertools.count(1)
        self._skip = set(skip_idents)
        self.rules_by_base: dict[str, list[str]] = {}  # "fault3" -> rule ids it added
        for i, raw in enumerate(faults):
            f = validate_fault(raw, self.robot_ids, f"faults[{i}]", self.bodies)
            f["ident"] = i + 1
            self._push(f)

    def _push(self, f: dict) -> None:
        if f["ident"] in self._skip:
            return
        heapq.heappush(self._heap, (f["at"], next(self._order), f))

    def add(self, raw: Any, now_tick: int = 0) -> dict:
        """A run-time request. ``at`` earlier than now means now (the next barrier)."""
        f = validate_fault(raw, self.robot_ids, "fault request", self.bodies)
        f["at"] = max(f["at"], float(now_tick))
        f["ident"] = REQUEST_BASE + next(self._requests)
        while f["ident"] in self._skip:
            f["ident"] = REQUEST_BASE + next(self._requests)
        self._push(f)
        return f

    def note_applied(self, fault: dict) -> None:
        """Replay of a fault applied by an earlier monitor: keep its rules known, skip it."""
        self._skip.add(fault.get("ident", -1))
        self._remember_rules(fault)
        self._heap = [e for e in self._heap if e[2]["ident"] not in self._skip]
        heapq.heapify(self._heap)

    def skip_request_idents_to(self, ident: int) -> None:
        while True:
            n = next(self._requests)
            if REQUEST_BASE + n >= ident:
                return

    def due(self, tick: float) -> list[dict]:
        out = []
        while self._heap and self._heap[0][0] <= tick:
            out.append(heapq.heappop(self._heap)[2])
        return out

    def pending(self) -> list[dict]:
        return [e[2] for e in sorted(self._heap)]

    @property
    def next_at(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    # --- planning -------------------------------------------------------
    def plan(self, f: dict, tick: int) -> FaultPlan:
        entry = dict(f, tick=tick)
        kind, target, params = f["kind"], f["target"], f["params"]
        out = FaultPlan(entry)
        if kind == "join":  # the supervisor starts a declared robot that has not run yet
            out.process = ProcessControl(action="start", target=process_name(kind, target), params={})
        elif kind in PROCESS_KINDS:
            out.process = ProcessControl(action=kind, target=process_name(kind, target), params=dict(params))
        elif kind in SERVICE_KINDS:
            out.process = ProcessControl(action="kill", target=target, params=dict(params))
            out.self_kill = kind == "monitor-kill"
        elif kind in LINK_KINDS:
            out.impairment = self._impairment(entry, tick)
        elif kind in CAPABILITY_KINDS:
            if self.mode == "realtime":
                out.world = WorldControl(op=kind, robot=target, params=dict(params), tick=tick)
        if f["duration"] > 0 and kind in UNDO:
            undo = {"kind": UNDO[kind], "target": target, "at": float(tick) + f["duration"], "duration": 0.0,
                    "params": dict(params) if kind == "degrade" else {}, "ident": f["ident"] + UNDO_BASE,
                    "undoes": f["ident"]}
            if UNDO[kind] == "heal":
                undo["target"] = rule_base(f)
            out.undo = undo
            self._push(undo)
        self._remember_rules(entry)
        return out

    def _remember_rules(self, entry: dict) -> None:
        if entry["kind"] in ("loss", "latency", "partition"):
            self.rules_by_base[rule_base(entry)] = [r["id"] for r in link_rules(entry, self.robot_ids)]
        elif entry["kind"] == "heal":
            if entry["target"]:
                self.rules_by_base.pop(entry["target"], None)
            else:
                self.rules_by_base.clear()

    def _impairment(self, entry: dict, tick: int) -> ImpairmentControl:
        if entry["kind"] != "heal":
            return ImpairmentControl(op="add", rules=link_rules(entry, self.robot_ids), tick=tick)
        base = entry["target"]
        if base:
            ids = self.rules_by_base.get(base, [base])
        else:
            ids = [r for rs in self.rules_by_base.values() for r in rs]
            if not ids:
                return ImpairmentControl(op="clear", rules=[], tick=tick)
        return ImpairmentControl(op="remove", rules=[{"id": i} for i in ids], tick=tick)


def rule_base(f: dict) -> str:
    return f"fault{f['ident']}"


def _procs(ids: list[str]) -> list[str] | str:
    return [f"robot/{r}" for r in ids] if ids else "*"


def link_rules(f: dict, robot_ids: list[str]) -> list[dict]:
    """Impairment rules (docs/architecture.md "Impairment rules") for a loss/latency/partition fault.

    loss/latency impair what the target robots *send* (their radio), as heard by every
    process, or only by params.dst; '' targets every sender."""
    base = rule_base(f)
    p = f["params"]
    kind = f["kind"]
    if kind in ("loss", "latency"):
        senders = [s.strip() for s in f["target"].split(",") if s.strip()]
        senders = [s[len("robot/"):] if s.startswith("robot/") else s for s in senders]
        rule: dict[str, Any] = {"id": base, "src": _procs(senders), "dst": _procs(p.get("dst", []))}
        if kind == "loss":
            if "probability" in p:
                rule["loss"] = p["probability"]
            if "burst" in p:
                rule["burst"] = dict(p["burst"])
        else:
            rule["latency"] = p["latency"]
            rule["jitter"] = p.get("jitter", 0.0)
        return [rule]
    groups = p["groups"]
    rules = []
    for gi, g in enumerate(groups):
        if p.get("oneway") and gi > 0:
            break
        others = [r for gj, h in enumerate(groups) if gj != gi for r in h]
        rules.append({"id": f"{base}-{gi}", "src": _procs(others), "dst": _procs(g), "block": True})
    return rules
