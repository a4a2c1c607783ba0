"""Properties of a recorded run, read from its trace alone (pure: no zenoh).

The questions a chaos test asks, each a small function of the trace's records
(monitor._record: ``truth``, ``activity``, ``fault``), independent of the monitor's
own report so that a test can hold the two against each other:

- ``detections``: per applied kill/stop, the first teammate broadcast (tick >= the
  fault's) whose robots_present no longer lists the robot where that teammate's
  previous broadcast did (several at that tick: the first in robot order, not in
  arrival order); ``None`` when none came before the robot was back.
- ``bodies_driven_after_death``: a body that moved between two ticks at which the
  world held it dead (in a box world, where the world draws each robot at its end of
  the box, one that still pushed), or that was alive while its robot was down (after
  a kill or stop, before its restart, replace or join).
- ``observed_fraction(start, end)``: the mean, over truth ticks in [start, end), of
  the fraction of targets observed by at least one robot (the score's own measure).
- ``takeovers``: per applied kill/stop of a robot that had a task (its latest
  non-idle one), the first broadcast of another robot naming it, as its task or a
  completion finished after the fault.

Times are the run clock: ticks, and seconds = ticks x tick_seconds.
The ``assert_*`` helpers raise AssertionError saying which fault failed and why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

SILENCING = ("kill", "stop")  # faults after which a robot's body must not move
BACK = ("restart", "replace", "join")  # ... until one of these


@dataclass(frozen=True)
class Detection:
    robot: str
    fault_kind: str
    fault_tick: int
    detected_tick: int | None  # None: never noticed (or back before anyone noticed)
    detected_by: str
    latency_s: float | None


@dataclass(frozen=True)
class Takeover:
    robot: str
    task: str
    fault_tick: int
    taken_tick: int | None
    taken_by: str
    latency_s: float | None


@dataclass(frozen=True)
class DrivenBody:
    robot: str
    tick: int
    why: str


def _fault(rec: dict) -> dict | None:
    f = rec.get("fault") if rec.get("rec") == "fault" else None
    if not isinstance(f, dict) or f.get("result", "ok") != "ok":
        return None
    return f


class Trace:
    """A run's records in tick order, with the properties above. ``Trace.read(run_dir)``
    for a run folder (or a trace.rec), ``Trace(records, tick_seconds)`` for records."""

    def __init__(self, records: Iterable[dict], tick_seconds: float):
        self.tick_seconds = float(tick_seconds)
        self.truths: list[dict] = []
        self.activities: list[dict] = []
        self.faults: list[dict] = []
        for rec in records:
            kind = rec.get("rec")
            m = rec.get("m")
            if kind == "truth" and isinstance(m, dict):
                self.truths.append(m)
            elif kind == "activity" and isinstance(m, dict):
                self.activities.append(m)
            elif (f := _fault(rec)) is not None:
                self.faults.append(f)
        self.truths.sort(key=lambda t: t["tick"])
        self.activities.sort(key=lambda a: a["tick"])  # stable: arrival order within a tick
        self.faults.sort(key=lambda f: int(f.get("tick", 0)))

    @classmethod
    def read(cls, path: str | Path, tick_seconds: float | None = None) -> "Trace":
        from ._record import scan

        path = Path(path)
        run_dir = path if path.is_dir() else path.parent
        trace = path / "trace.rec" if path.is_dir() else path
        if tick_seconds is None:
            import json

            tick_seconds = float(json.loads((run_dir / "scenario.json").read_text()).get("tick_seconds", 0.1))
        return cls(scan(trace).records, tick_seconds)

    def seconds(self, ticks: int) -> float:
        return round(ticks * self.tick_seconds, 6)

    # --- faults ------------------------------------------------------------
    def silencing_faults(self) -> list[tuple[dict, int | None]]:
        """(applied kill/stop, the tick its robot was back or None) in tick order."""
        out = []
        for i, f in enumerate(self.faults):
            if f.get("kind") not in SILENCING or not f.get("target"):
                continue
            t = int(f["tick"])
            back = next((int(g["tick"]) for g in self.faults[i + 1:]
                         if g.get("kind") in BACK and g.get("target") == f["target"] and int(g["tick"]) >= t), None)
            out.append((f, back))
        return out

    # --- detection ---------------------------------------------------------
    def detections(self) -> list[Detection]:
        out = []
        for f, back in self.silencing_faults():
            rid, t = f["target"], int(f["tick"])
            listed: dict[str, bool] = {}  # teammate -> its latest broadcast listed rid
            hit = None
            for a in self.activities:
                mate = a.get("robot")
                if mate == rid:
                    continue
                if a["tick"] >= t and (back is None or a["tick"] < back):
                    if listed.get(mate) and rid not in a.get("robots_present", []):
                        hit = a
                        break
                if back is not None and a["tick"] >= back:
                    break
                listed[mate] = rid in a.get("robots_present", [])
            if hit is not None:  # several noticing at that tick: the first in robot order, as the monitor says
                same = [a for a in self.activities if a["tick"] == hit["tick"] and a.get("robot") != rid
                        and rid not in a.get("robots_present", []) and self._listed_before(a, rid)]
                hit = min(same or [hit], key=lambda a: self._order(a.get("robot", "")))
            out.append(Detection(rid, f["kind"], t, hit["tick"] if hit else None, hit["robot"] if hit else "",
                                 self.seconds(hit["tick"] - t) if hit else None))
        return out

    def _order(self, rid: str) -> tuple:
        ids = self.truths[0].get("robot_ids", []) if self.truths else []
        return (ids.index(rid), rid) if rid in ids else (len(ids), rid)

    def _listed_before(self, act: dict, rid: str) -> bool:
        """The sender's previous broadcast (before `act`) listed `rid`."""
        prev = None
        for a in self.activities:
            if a is act:
                break
            if a.get("robot") == act.get("robot"):
                prev = a
        return prev is not None and rid in prev.get("robots_present", [])

    def assert_every_kill_detected(self, within_s: float) -> list[Detection]:
        """Every kill/stop noticed by a teammate within `within_s` run-clock seconds (a robot
        back before anyone could notice is exempt only if it was back sooner than that)."""
        found = self.detections()
        if not found:
            raise AssertionError("no kill or stop was applied in this run: nothing to detect")
        for d, (f, back) in zip(found, self.silencing_faults()):
            if d.detected_tick is None:
                if back is not None and self.seconds(back - d.fault_tick) < within_s:
                    continue
                raise AssertionError(f"{d.fault_kind} of {d.robot} at tick {d.fault_tick}: no teammate noticed "
                                     f"(back at tick {back})" if back is not None else
                                     f"{d.fault_kind} of {d.robot} at tick {d.fault_tick}: no teammate ever noticed")
            if d.latency_s > within_s + 1e-9:
                raise AssertionError(f"{d.fault_kind} of {d.robot} at tick {d.fault_tick}: first noticed by "
                                     f"{d.detected_by} at tick {d.detected_tick}, {d.latency_s:g} s later "
                                     f"(bound {within_s:g} s)")
        return found

    # --- dead bodies -------------------------------------------------------
    def bodies_driven_after_death(self, tolerance: float = 1e-6) -> list[DrivenBody]:
        out: list[DrivenBody] = []
        down: dict[str, list[tuple[int, int | None]]] = {}
        for f, back in self.silencing_faults():
            down.setdefault(f["target"], []).append((int(f["tick"]), back))
        last: dict[str, tuple[bool, list]] = {}
        for tr in self.truths:
            tick = tr["tick"]
            for i, rid in enumerate(tr.get("robot_ids", [])):
                alive = bool(tr["alive"][i]) if i < len(tr.get("alive", [])) else False
                pose = tr["poses"][i] if i < len(tr.get("poses", [])) else None
                if alive and any(t <= tick and (b is None or tick < b) for t, b in down.get(rid, [])):
                    out.append(DrivenBody(rid, tick, "alive while its robot was down"))
                prev = last.get(rid)
                box = tr.get("box")
                if isinstance(box, dict):
                    # a box world draws each robot at its end of the box (the box carries it):
                    # there a dead body is driven if it still pushes
                    if prev is not None and not prev[0] and not alive and rid in (box.get("pushing") or {}):
                        out.append(DrivenBody(rid, tick, f"dead, yet pushing the {box['pushing'][rid]} end"))
                elif prev is not None and not prev[0] and not alive and pose is not None and prev[1] is not None:
                    moved = math.hypot(pose[0] - prev[1][0], pose[1] - prev[1][1])
                    if moved > tolerance or abs(pose[2] - prev[1][2]) > tolerance:
                        out.append(DrivenBody(rid, tick, f"dead, yet moved {moved:g} (turned "
                                                         f"{abs(pose[2] - prev[1][2]):g} rad) since the tick before"))
                last[rid] = (alive, pose)
        return out

    def assert_no_body_driven_after_death(self) -> None:
        if not self.silencing_faults():
            raise AssertionError("no kill or stop was applied in this run: no dead body to watch")
        bad = self.bodies_driven_after_death()
        if bad:
            first = bad[0]
            raise AssertionError(f"{len(bad)} tick(s) of a body driven after its robot died; first: {first.robot} "
                                 f"at tick {first.tick}: {first.why}")

    # --- observation -------------------------------------------------------
    def observed_fraction(self, start: int = 0, end: int | None = None) -> float:
        """Mean fraction of targets observed by at least one robot over truth ticks [start, end)."""
        values = []
        for tr in self.truths:
            if tr["tick"] < start or (end is not None and tr["tick"] >= end):
                continue
            n = len(tr.get("targets", []))
            if n:
                seen = {j for obs in tr.get("observing", []) for j in obs}
                values.append(len(seen) / n)
        if not values:
            raise ValueError(f"no truth ticks with targets in [{start}, {end})")
        return sum(values) / len(values)

    def observed_before_after(self, tick: int, window: int) -> tuple[float, float]:
        """(observed fraction over the `window` ticks before `tick`, over the `window` from it)."""
        return self.observed_fraction(tick - window, tick), self.observed_fraction(tick, tick + window)

    # --- takeovers ---------------------------------------------------------
    def takeovers(self) -> list[Takeover]:
        out = []
        for f, _back in self.silencing_faults():
            rid, t = f["target"], int(f["tick"])
            task = ""
            for a in self.activities:
                if a["tick"] >= t:
                    break
                if a.get("robot") == rid:
                    done = a.get("completed") or []
                    task = a.get("task") or (done[-1].get("task", "") if done else "") or task
            if not task:
                continue
            when = t * self.tick_seconds
            hit = None
            for a in self.activities:
                if a["tick"] < t or a.get("robot") == rid:
                    continue
                if a.get("task") == task or any(c.get("task") == task and c.get("finished", -1) >= when
                                                for c in a.get("completed") or []):
                    hit = a
                    break
            out.append(Takeover(rid, task, t, hit["tick"] if hit else None, hit["robot"] if hit else "",
                                self.seconds(hit["tick"] - t) if hit else None))
        return out

    def assert_task_taken_over(self, within_s: float) -> list[Takeover]:
        """The task of every killed/stopped robot that had one taken up by a teammate within `within_s`."""
        found = self.takeovers()
        if not found:
            raise AssertionError("no killed or stopped robot had a task: nothing to take over")
        for k in found:
            if k.taken_tick is None:
                raise AssertionError(f"{k.robot}'s task {k.task!r} (down at tick {k.fault_tick}) was never taken over")
            if k.latency_s > within_s + 1e-9:
                raise AssertionError(f"{k.robot}'s task {k.task!r} (down at tick {k.fault_tick}) taken over by "
                                     f"{k.taken_by} at tick {k.taken_tick}, {k.latency_s:g} s later (bound {within_s:g} s)")
        return found


def records_of_sim(run: Any) -> list[dict]:
    """An in-process run (deploy.sim.SimRun) as trace records, so the same properties read it."""
    import msgspec

    from swarm_bus import enc_hook as _enc_hook  # what a message holds that msgspec cannot say alone

    def plain(msg: Any) -> dict:
        return msgspec.to_builtins(msg, enc_hook=_enc_hook)

    recs: list[dict] = []
    for tr in run.truths:
        recs.append({"rec": "truth", "m": plain(tr)})
    for per_tick in run.activities:
        for a in per_tick:
            recs.append({"rec": "activity", "m": plain(a)})
    for f in run.faults:
        recs.append({"rec": "fault", "tick": f.get("tick"), "fault": {"result": "ok", **dict(f)}})
    return recs
