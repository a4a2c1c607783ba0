"""The fault engine's pure core: validation, the schedule, and what each fault becomes.

A fault is a map {kind, target, at, duration, params, ident}. The schedule holds
the scenario's faults and run-time requests ordered by (at, arrival); ``due(tick)``
pops the ones whose ``at`` has come. ``plan(fault, tick)`` turns one into the
messages that apply it (docs/architecture.md "Faults"):

- process faults -> one ProcessControl for the supervisor (join -> action "start")
- link faults    -> one ImpairmentControl(tick) for every process
- resume         -> the ProcessControl, and (once any link fault has been applied) an
                    ImpairmentControl(set) of every rule in force: a robot paused past its
                    lease lost its session and the controls sent meanwhile (see resync_control)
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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import msgspec

from swarm_bus import FAULT_KINDS, ImpairmentControl, ImpairmentEngine, ProcessControl, ScenarioError, WorldControl, parse_fault
from swarm_bus import schema as S

UNDO_BASE = 1_000_000
REQUEST_BASE = 2_000_000

# What each kind becomes, from the schema's table (swarm_bus._schema.FAULT_KINDS_SPEC): a kind
# aimed at one robot is a process fault unless it acts on the body; a service kind is a process
# fault on that service's process.
SERVICES = {kind: row.target for kind, row in S.FAULT_KINDS_SPEC.items()
            if row.target not in ("robot", "robots", "none")}
SERVICE_KINDS = tuple(SERVICES)
LINK_KINDS = ("loss", "latency", "partition", "heal")
CAPABILITY_KINDS = ("degrade", "restore")  # restore only ever comes from a degrade's duration
PROCESS_KINDS = tuple(k for k, row in S.FAULT_KINDS_SPEC.items() if row.target == "robot" and k not in CAPABILITY_KINDS)
ALL_KINDS = tuple(FAULT_KINDS) + ("restore",)
ROBOT_TARGET_KINDS = PROCESS_KINDS + CAPABILITY_KINDS

UNDO = {"pause": "resume", "kill": "restart", "stop": "restart", "loss": "heal", "latency": "heal",
        "partition": "heal", "degrade": "restore"}
if set(UNDO) != {k for k, row in S.FAULT_KINDS_SPEC.items() if row.undoable}:
    raise TypeError("monitor/_faults.UNDO and the schema's undoable fault kinds differ")


class FaultError(ValueError):
    """A bad fault entry; names the field and what is allowed."""

    def __init__(self, where: str, message: str):
        super().__init__(f"{where}: {message}")
        self.where = where


def _ids(spec: Any) -> list[str]:
    items = [s.strip() for s in spec.split(",") if s.strip()] if isinstance(spec, str) else list(spec)
    return [s[len("robot/"):] if s.startswith("robot/") else s for s in items]


def validate_fault(raw: Any, robot_ids: list[str], where: str = "fault", bodies: Iterable[str] | None = None) -> dict:
    """Check one fault entry and return it normalised ({kind, target, at, duration, params, ident}).

    The check is the scenario's (swarm_bus.parse_fault: the schema's Structs, then the rules
    between fields), so a run-time request is held to exactly what a [[faults]] entry is; what
    is left here is the engine's normal form (robot ids without 'robot/', a single partition
    group completed by the rest, defaults filled in)."""
    if hasattr(raw, "KIND") and hasattr(raw, "to_fields"):
        raw = raw.to_fields()
    if not isinstance(raw, dict):
        raise FaultError(where, f"expected a table, got {type(raw).__name__}")
    raw = dict(raw)
    raw.setdefault("at", 0.0)  # a request without one: now (FaultSchedule.add)
    ident = raw.pop("ident", 0)
    if isinstance(ident, bool) or not isinstance(ident, int) or ident < 0:
        raise FaultError(f"{where}.ident", f"expected a non-negative integer, got {ident!r}")
    kind = raw.get("kind")
    row = S.FAULT_KINDS_SPEC.get(kind) if isinstance(kind, str) else None
    if row is not None and not row.undoable and raw.get("duration") in (0, 0.0):
        del raw["duration"]  # a Fault message always carries one; 0 = none
    if raw.get("params") is None:
        raw.pop("params", None)
    try:
        f = parse_fault(raw, list(robot_ids), where, None if bodies is None else set(bodies))
    except ScenarioError as e:
        raise FaultError(e.field, e.message) from None
    params = msgspec.to_builtins(f.params)
    target = f.target
    if row.target == "robot":
        target = _ids(target)[0]
    elif kind in SERVICES:
        target = SERVICES[kind]
    if kind == "latency":
        params.setdefault("jitter", 0.0)
    if "dst" in params:
        params["dst"] = _ids(params["dst"])
    if kind == "partition":
        groups = [_ids(g) for g in params["groups"]]
        if len(groups) == 1:  # one group: it is cut off from every other robot
            groups.append([r for r in robot_ids if r not in set(groups[0])])
        params["groups"] = groups
        params.setdefault("oneway", False)
    return {"kind": kind, "target": target, "at": float(f.at), "duration": float(getattr(f, "duration", 0.0)),
            "params": params, "ident": ident}


def process_name(kind: str, target: str) -> str:
    return SERVICES[kind] if kind in SERVICES else f"robot/{target}"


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
                 bodies: Iterable[str] | None = None, skip_idents: Iterable[int] = (),
                 rules: Iterable[Any] = ()):
        """`rules`: the scenario's bus.impairments, in force in every process from its start."""
        self.robot_ids = list(robot_ids)
        # Every rule in force, as the processes' engines hold it (the scenario's, then each link
        # control planned here): what a resumed robot is given again (resync_control).
        self.rules_in_force = ImpairmentEngine("schedule", rules=list(rules))
        self.link_controls = 0  # link controls planned so far: none, and a resume needs no resync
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
        if fault.get("kind") in LINK_KINDS:
            self._track(self._impairment(fault, int(fault.get("tick", 0))))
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
            if kind == "resume":
                out.impairment = self.resync_control(tick)
        elif kind in SERVICE_KINDS:
            out.process = ProcessControl(action="kill", target=target, params=dict(params))
            out.self_kill = kind == "monitor-kill"
        elif kind in LINK_KINDS:
            out.impairment = self._impairment(entry, tick)
            self._track(out.impairment)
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

    def _track(self, control: ImpairmentControl) -> None:
        self.rules_in_force.apply(control.op, control.rules)
        self.link_controls += 1

    def resync_control(self, tick: int) -> ImpairmentControl | None:
        """The control a resume sends after the process is resumed: every rule in force
        (op set). A robot SIGSTOPped past its lease lost its session, and with it every
        ImpairmentControl sent while it was stopped; deploy/sim.py's paused brain had them
        all. To the processes that heard them all, this set changes nothing. None while no
        link fault was ever applied (the rules are still the scenario's)."""
        if not self.link_controls:
            return None
        return ImpairmentControl(op="set", rules=self.rules_in_force.rules, tick=tick)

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


def launcher_topology(out: Path) -> str:
    """The topology `swarm up` wrote to the run folder's run.json, read at each request (a
    resumed run may have another); '' when no launcher wrote one (processes by hand, compose)."""
    import json

    try:
        topology = json.loads((Path(out) / "run.json").read_text()).get("topology")
    except (OSError, ValueError, AttributeError):
        return ""
    return topology if isinstance(topology, str) else ""
