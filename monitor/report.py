"""The run's observer and its report: pure (no zenoh), usable live or on a finished run.

``RunObserver`` is fed what the monitor sees (truth, activity, applied faults,
liveliness, events, monitor gaps) and keeps the score, the per-robot broadcast
statistics, the series the plots need, and the per-fault detection and takeover
latencies:

- detection: the first teammate whose broadcast (tick >= fault tick) no longer
  lists the faulted robot in robots_present, where its previous broadcast did.
- takeover: the faulted robot's task is its most recent non-idle task before the
  fault (a box pusher names "" between pushes, so the current broadcast alone would
  often say nothing); the takeover is the first broadcast by another robot, at or
  after the fault tick, naming that task as its current task or as a completion
  finished after the fault. CMOMMT robots all do the same tasks, so there a
  takeover means nothing and none is reported (the report's takeovers_note says so).

``build_report(scenario, truths, activities, faults_applied, ...)`` is the same
thing in one call, for in-process runs (``swarm sim``), so they write the same
report.json fields as ``python -m monitor``. The verdict (``with_verdict``, ``assess`` and
its rules: outcome, problems, notes) is judged in monitor/_verdict.py.
"""

from __future__ import annotations

from typing import Any, Iterable

from swarm_bus import Activity, Truth

from ._seqgaps import SeqGaps
from ._suspicions import SuspicionTracker
# the verdict's rules (monitor/_verdict.py), public here: deploy and the monitor import them from monitor.report
from ._verdict import as_stopped, assess, assess_crashes, assess_deadlines, assess_denials, assess_lockstep_misses, with_verdict  # noqa: F401
from .scoring import BoxScorer, CmommtScorer

DETECTABLE_KINDS = ("kill", "stop", "pause", "replace")  # faults that silence a robot's broadcasts
# processes, and event names or incarnations per process, the observer keeps counts for: what a
# message names costs bounded memory (beyond: not kept, or counted as "other")
PROCESSES_KEPT, NAMES_KEPT = 4096, 256
MISNAMED_KEPT = 64  # distinct (kind, name claimed) counted per principal; beyond, "kind:other"
_SERIES_CAP = 20_000  # points kept per trajectory series; beyond it every other point is dropped
FAILED_KEPT = 1000  # failed faults listed in report.json (the trace keeps every one)


def _counts(value: Any) -> dict[str, int]:
    """A {name: count} map from a message's fields, whatever shape they came in (capped)."""
    if not isinstance(value, dict):
        return {}
    out = {}
    for k, v in list(value.items())[:256]:
        if isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool) and v >= 0:
            out[k[:128]] = v
    return out


class _Series:
    """Append-only series that halves itself past a cap (plots need shape, not every tick)."""

    def __init__(self) -> None:
        self.stride = 1
        self._n = 0
        self.rows: list[tuple] = []

    def add(self, row: tuple) -> None:
        if self._n % self.stride == 0:
            self.rows.append(row)
            if len(self.rows) > _SERIES_CAP:
                self.rows = self.rows[::2]
                self.stride *= 2
        self._n += 1


class _RobotObs:
    def __init__(self) -> None:
        self.count = 0
        self.first_wall: float | None = None
        self.last_wall: float | None = None
        self.max_gap_wall = 0.0
        self.last_tick: int | None = None
        self.max_gap_ticks = 0
        self.present: list[str] | None = None
        self.task = ""
        self.last_task = ""  # the most recent non-idle task, from task or completed
        self.behaviour = ""
        self.body = ""
        self.incarnations: set[int] = set()
        self.tasks: dict[str, int] = {}
        self.motivation = _Series()  # (tick, time, {behaviour: level})
        self.threshold = 1.0
        self.sensor_timeouts = 0


class RunObserver:
    def __init__(self, scenario: Any | None = None, *, seed: int | None = None, mode: str | None = None) -> None:
        self.scenario = scenario
        self.name = getattr(scenario, "name", "unnamed")
        self.seed = seed if seed is not None else getattr(scenario, "seed", 0)
        self.mode = mode or getattr(scenario, "mode", "lockstep")
        self.tick_seconds = getattr(scenario, "tick_seconds", None)
        world = getattr(scenario, "world", {}) or {}
        self.world_kind = world.get("kind", "cmommt")
        self.robot_ids: list[str] = list(getattr(scenario, "robot_ids", []) or [])
        self._robot_set = set(self.robot_ids)
        # process -> its latest "messages_refused" report (refused/forged counts by kind:reason)
        self.refusals: dict[str, dict] = {}
        # process -> {"kind:name claimed": n}: messages on its own key naming another process
        self.misnamed: dict[str, dict[str, int]] = {}
        self.cmommt = CmommtScorer(self.tick_seconds, ticks_planned=getattr(scenario, "ticks", None))
        self.box = BoxScorer(world.get("box_goal"), world.get("box_misalignment_limit")) if self.world_kind == "boxpush" else None
        self.last_tick = -1
        self.n_targets = 0
        self.trajectories: dict[str, _Series] = {}  # robot -> (tick, x, y, alive)
        self.observing: dict[str, _Series] = {}  # robot -> (tick, targets it observes): CMOMMT's plot
        self.target_paths: list[_Series] = []
        self.robots: dict[str, _RobotObs] = {}
        self.faults: list[dict] = []
        self.detections: list[dict] = []
        self.suspicions = SuspicionTracker(self.tick_seconds)
        self.takeovers: list[dict] = []
        self._watches: list[dict] = []
        # every CMOMMT robot tracks and searches: "another robot on the faulted one's task" is always true
        self.takeovers_meaningful = self.world_kind != "cmommt"
        self.liveliness: list[dict] = []
        self.gaps: list[dict] = []
        self.events: dict[str, int] = {}
        self.process_reports: list[dict] = []
        self.faults_failed: list[dict] = []  # scheduled or requested faults the run could not carry out
        self.activity_seqs = SeqGaps()  # broadcasts the monitor never heard (envelope seq gaps)
        # process -> incarnation -> its bus_stats (swarm_bus.counters): the newest of each incarnation
        self.process_stats: dict[str, dict[int, dict]] = {}
        self.truths_seen = 0
        self.alive_now = 0
        self.world_tick = -1  # the latest tick the world's clock announced (truths may be missing: a gap)
        self._truth_runs: list[list[int]] = []  # [first, last] runs of the truth ticks recorded
        self.end_tick: int | None = None  # Clock(end).tick: the world's own count of ticks run

    # --- feeding ----------------------------------------------------------
    def on_truth(self, truth: Truth, wall: float | None = None) -> None:
        self.truths_seen += 1
        runs, t = self._truth_runs, truth.tick
        if runs and runs[-1][1] + 1 == t:
            runs[-1][1] = t
        elif not runs or not runs[-1][0] <= t <= runs[-1][1]:
            runs.append([t, t])
        self.cmommt.update(truth)
        if self.box is not None:
            self.box.update(truth)
        known = self._robot_set
        for rid in truth.robot_ids:  # a set: a Truth listing 20,000 ids cost seconds with a list
            if rid not in known:
                known.add(rid)
                self.robot_ids.append(rid)
        if truth.tick >= self.last_tick:
            self.last_tick = truth.tick
            self.alive_now = sum(1 for a in truth.alive if a)
        self.n_targets = max(self.n_targets, len(truth.targets))
        for i, rid in enumerate(truth.robot_ids):
            if i < len(truth.poses):
                x, y = truth.poses[i][0], truth.poses[i][1]
                alive = bool(truth.alive[i]) if i < len(truth.alive) else False
                self.trajectories.setdefault(rid, _Series()).add((truth.tick, x, y, alive))
                if i < len(truth.observing):
                    self.observing.setdefault(rid, _Series()).add((truth.tick, len(truth.observing[i])))
        while len(self.target_paths) < len(truth.targets):
            self.target_paths.append(_Series())
        for j, pos in enumerate(truth.targets):
            self.target_paths[j].add((truth.tick, pos[0], pos[1]))
        for gap in self.gaps:
            if gap.get("resumed_tick") is None and wall is not None and wall >= gap.get("resumed_wall", 0) and truth.tick > gap.get("after_tick", -1):
                gap["resumed_tick"] = truth.tick

    def on_clock(self, tick: int, phase: str, wall: float | None = None) -> None:
        """The world's clock: how a restarted monitor learns where the run is, even when it
        missed every truth until the end."""
        self.world_tick = max(self.world_tick, tick)
        if phase == "end":
            self.end_tick = tick
        for gap in self.gaps:
            if gap.get("resumed_tick") is None and wall is not None and wall >= gap.get("resumed_wall", 0) \
                    and tick > gap.get("after_tick", -1):
                gap["resumed_tick"] = tick
                if phase == "end":
                    gap["until_end"] = True  # the run ended while no monitor was there

    def on_activity(self, act: Activity, wall: float | None = None) -> None:
        r = self.robots.setdefault(act.robot, _RobotObs())
        self.activity_seqs.on_seq(act.robot, act.seq)
        prev_present = r.present
        prev_task = r.task
        r.count += 1
        if wall is not None:
            if r.last_wall is not None:
                r.max_gap_wall = max(r.max_gap_wall, wall - r.last_wall)
            r.first_wall = wall if r.first_wall is None else r.first_wall
            r.last_wall = wall
        if r.last_tick is not None:
            r.max_gap_ticks = max(r.max_gap_ticks, act.tick - r.last_tick)
        r.last_tick = act.tick if r.last_tick is None else max(r.last_tick, act.tick)
        r.present = list(act.robots_present)
        r.task, r.behaviour, r.body = act.task, act.behaviour, act.body
        if act.task:
            r.last_task = act.task
        elif act.completed:
            r.last_task = act.completed[-1].task
        r.incarnations.add(act.incarnation)
        if act.task:
            r.tasks[act.task] = r.tasks.get(act.task, 0) + 1
        r.threshold = act.threshold
        r.sensor_timeouts += int(act.sensor_timeout)
        self.suspicions.on_activity(act.robot, act.incarnation, act.tick, act.robots_present)
        if act.motivation:
            r.motivation.add((act.tick, act.time, dict(act.motivation)))
        for w in self._watches:
            if act.robot == w["robot"] or act.tick < w["fault_tick"]:
                continue
            if w.get("closed_tick") is not None and act.tick >= w["closed_tick"]:
                continue
            d = w["detected"]
            if d is not None and d["detected_tick"] == act.tick and self._order(act.robot) < self._order(d["detected_by"]) \
                    and prev_present is not None and w["robot"] in prev_present and w["robot"] not in act.robots_present:
                # several teammates noticed at the same tick: the first in robot order, not in arrival order
                d["detected_by"] = act.robot
            if w["detected"] is None and prev_present is not None and w["robot"] in prev_present and w["robot"] not in act.robots_present:
                w["detected"] = {"robot": w["robot"], "fault_kind": w["kind"], "fault_tick": w["fault_tick"],
                                 "detected_tick": act.tick, "detected_by": act.robot,
                                 "latency_ticks": act.tick - w["fault_tick"],
                                 "latency_seconds": self._seconds(act.tick - w["fault_tick"])}
                self.detections.append(w["detected"])
            if w["task"] and w["taken"] is None and self._names_task(act, w):
                w["taken"] = {"robot": w["robot"], "fault_kind": w["kind"], "task": w["task"], "fault_tick": w["fault_tick"],
                              "taken_tick": act.tick, "taken_by": act.robot, "latency_ticks": act.tick - w["fault_tick"],
                              "latency_seconds": self._seconds(act.tick - w["fault_tick"])}
                self.takeovers.append(w["taken"])

    def _order(self, rid: str) -> tuple:
        return (self.robot_ids.index(rid), "") if rid in self.robot_ids else (len(self.robot_ids), rid)

    def _seconds(self, ticks: int) -> float | None:
        # rounded: 92 ticks of 0.1 s is 9.2, not 9.200000000000001
        return round(ticks * self.tick_seconds, 6) if self.tick_seconds else None

    def _names_task(self, act: Activity, w: dict) -> bool:
        if act.task == w["task"]:
            return True
        # a push begun and finished between two broadcasts shows only as a completion
        fault_time = w["fault_tick"] * self.tick_seconds if self.tick_seconds else None
        return any(c.task == w["task"] and (fault_time is None or c.finished >= fault_time) for c in act.completed)

    def on_fault(self, entry: dict) -> None:
        """An applied fault: {kind, target, tick, wall_time, ...}."""
        self.faults.append(dict(entry))
        self.suspicions.on_fault(entry)
        kind, target, tick = entry.get("kind"), entry.get("target", ""), int(entry.get("tick", 0))
        if kind in DETECTABLE_KINDS and target:
            r = self.robots.get(target)
            self._watches.append({"robot": target, "kind": kind, "fault_tick": tick, "task": (r.last_task if r else "") if self.takeovers_meaningful else "",
                                  "detected": None, "taken": None, "closed_tick": None})
        elif kind in ("restart", "resume"):
            # back before anyone noticed: the pending watch for that robot ends unanswered
            for w in self._watches:
                if w["robot"] == target and w["fault_tick"] <= tick and w.get("closed_tick") is None:
                    w["closed_tick"] = tick

    def on_liveliness(self, process: str, alive: bool, wall: float | None = None) -> None:
        self.liveliness.append({"process": process, "alive": alive, "wall_time": wall, "tick": self.last_tick})

    def on_event(self, source: str, name: str, fields: dict | None = None) -> None:
        counted = name if name in self.events or len(self.events) < NAMES_KEPT else "other"
        self.events[counted] = self.events.get(counted, 0) + 1
        if name == "fault_failed" and source == "monitor" and isinstance(fields, dict) and isinstance(fields.get("fault"), dict):
            f = fields["fault"]
            if len(self.faults_failed) < FAILED_KEPT:
                kept = {k: f.get(k) for k in ("tick", "kind", "target", "detail")}
                if f.get("moot") is True:
                    kept["moot"] = True
                self.faults_failed.append(kept)
        if name == "bus_stats" and isinstance(fields, dict):
            inc = fields.get("incarnation", 0)
            inc = inc if isinstance(inc, int) and not isinstance(inc, bool) else 0
            incs = self._kept(self.process_stats, str(source))
            if incs is not None and (inc in incs or len(incs) < NAMES_KEPT):
                incs[inc] = dict(fields)
        elif name == "messages_refused" and isinstance(fields, dict):
            self._merge_refusals(str(source), fields)
        elif name == "run_ended" and isinstance(fields, dict) and ("refused" in fields or "forged" in fields):
            self._merge_refusals(str(source), fields)

    def _merge_refusals(self, source: str, fields: dict) -> None:
        """A process's refusal counts only grow (each report is its running total): a later
        report, an empty one included, never lowers what an earlier one said."""
        kept = self._kept(self.refusals, source, lambda: {"refused": {}, "forged": {}})
        if kept is None:
            return
        for part in ("refused", "forged"):
            have = kept[part]
            for tag, n in _counts(fields.get(part)).items():
                if n > have.get(tag, 0) and (tag in have or len(have) < NAMES_KEPT):
                    have[tag] = n

    def on_misnamed(self, principal: str, kind: str, claimed: str) -> None:
        """A message on `principal`'s own key naming another process as its sender: refused,
        and counted against the key's owner (the only one the ACL lets put there)."""
        mine = self._kept(self.misnamed, principal)
        if mine is None:
            return
        tag = f"{kind}:{claimed[:128]}"
        if tag not in mine and len(mine) >= MISNAMED_KEPT:
            tag = f"{kind}:other"
        mine[tag] = mine.get(tag, 0) + 1

    @staticmethod
    def _kept(table: dict, process: str, new=dict):
        """table[process], made if there is room (PROCESSES_KEPT: without an ACL a key may name
        any process); None when there is none."""
        entry = table.get(process)
        if entry is None and len(table) < PROCESSES_KEPT:
            entry = table[process] = new()
        return entry

    def on_process_report(self, report: dict) -> None:
        self.process_reports.append(dict(report, tick=self.last_tick))  # the tick says when a node's process exited

    def on_gap(self, gap: dict) -> None:
        g = dict(gap)
        g.setdefault("resumed_tick", None)
        self.gaps.append(g)

    def unrecorded_ranges(self) -> list[list[int]]:
        """[first, last] runs of the ticks the world ran (up to its end) with no truth recorded."""
        end = self.end_tick if self.end_tick is not None else (max((r[1] for r in self._truth_runs), default=-1) + 1)
        out, nxt = [], 0
        for first, last in sorted(self._truth_runs):
            if first > nxt:
                out.append([nxt, min(first, end) - 1])
            nxt = max(nxt, last + 1)
        if nxt < end:
            out.append([nxt, end - 1])
        return [r for r in out if r[0] <= r[1]]

    def _refusals_out(self) -> dict:
        out = {p: {k: dict(v) for k, v in r.items()} for p, r in self.refusals.items()}
        for p, tags in self.misnamed.items():
            out.setdefault(p, {"refused": {}, "forged": {}})["sent_as_others"] = dict(tags)
        return dict(sorted(out.items()))

    # --- reading ----------------------------------------------------------
    def unanswered(self) -> list[dict]:
        return [{"robot": w["robot"], "fault_kind": w["kind"], "fault_tick": w["fault_tick"],
                 "back_tick": w.get("closed_tick")}
                for w in self._watches if w["detected"] is None]

    def status_line(self) -> str:
        total = getattr(self.scenario, "ticks", None)
        of = f"/{total}" if total else ""
        if self.box is not None:  # no targets on a box run: its progress is the score
            goal = f"/{self.box.goal:g}" if self.box.goal else ""
            score = f"box {self.box.progress:.1f}{goal}  misalignment {self.box.max_misalignment:.1f}"
        else:
            score = f"observed {self.cmommt.observed_fraction:.1%}"
        return (f"tick {max(self.last_tick, 0)}{of}  {score}  "
                f"robots alive {self.alive_now}/{len(self.robot_ids)}  faults {len(self.faults)}")

    def messages(self, own: dict | None = None) -> dict:
        """Every process's message counters (its bus_stats events, summed over incarnations;
        the monitor's own bus as `own`); the launcher adds those of killed processes from
        their logs (messages_with_logs)."""
        from swarm_bus.counters import counters

        per = {p: dict(incs) for p, incs in self.process_stats.items()}
        if own:
            per["monitor"] = {0: dict(counters(own), final=True)}
        return messages_summary(per)

    def report(self, *, messages: dict | None = None, extra: dict | None = None) -> dict:
        c = self.cmommt.result()
        out: dict[str, Any] = {
            "scenario": self.name,
            "seed": self.seed,
            "mode": self.mode,
            "ticks": c["ticks"],
            "ticks_planned": getattr(self.scenario, "ticks", None),
            "tick_seconds": self.tick_seconds,
            "robots": list(self.robot_ids),
            "targets": self.n_targets or c["targets"],
            "cmommt": c,
            "faults": [dict(f, wall_time=f.get("wall_time")) for f in self.faults],
            "faults_failed": list(self.faults_failed),
            # in tick order, and within a tick in robot order: not in the order the broadcasts happened
            # to arrive (two faults noticed at one tick by different teammates; deploy/sim.py's order)
            "detections": sorted(self.detections, key=lambda d: (d["detected_tick"], self._order(d["detected_by"]))),
            "undetected": self.unanswered(),
            "takeovers": list(self.takeovers),
            # teammates presumed dead, per observer and teammate, true and false (monitor/_suspicions.py)
            "suspicions": self.suspicions.summary(),
            # robot -> its activity broadcasts the monitor never heard (seq numbers skipped)
            "activity_missed": self.activity_seqs.missed(),
            # faults whose robot had a task that no teammate named afterwards (e.g. Experiment 2's GREEN going home)
            "not_taken_over": [{"robot": w["robot"], "fault_kind": w["kind"], "fault_tick": w["fault_tick"], "task": w["task"]}
                               for w in self._watches if w["task"] and w["taken"] is None],
            "broadcasts": {
                rid: {"count": r.count, "rate_hz": ((r.count - 1) / (r.last_wall - r.first_wall))
                      if r.count > 1 and r.last_wall and r.first_wall is not None and r.last_wall > r.first_wall else None,
                      "max_gap_wall": r.max_gap_wall, "max_gap_ticks": r.max_gap_ticks, "last_tick": r.last_tick,
                      "robots_present": r.present, "task": r.task, "behaviour": r.behaviour, "body": r.body,
                      "tasks": dict(r.tasks), "incarnations": sorted(r.incarnations), "sensor_timeouts": r.sensor_timeouts}
                for rid, r in sorted(self.robots.items())
            },
            "liveliness": list(self.liveliness),
            "messages": messages if messages is not None else self.messages(),
            "gaps": list(self.gaps),
            "end_tick": self.end_tick,
            # ticks the world ran that no truth was recorded for (a monitor gap, or lost truths)
            "unrecorded_ticks": max(0, (self.end_tick if self.end_tick is not None else c["ticks"]) - c["ticks"]),
            "unrecorded_ranges": self.unrecorded_ranges(),
            "events": dict(self.events),
            "process_reports": list(self.process_reports),
            # per process: messages its receiver checks refused, and messages seen forged under its name
            "refusals": self._refusals_out(),
        }
        if not self.takeovers_meaningful:
            out["takeovers_note"] = ("none reported: in CMOMMT every robot does the same tasks (track, search), "
                                     "so no task is taken over")
        if self.box is not None:
            out["box"] = self.box.result()
        if extra:
            out.update(extra)
        return out


def build_report(scenario: Any, truths: Iterable[Truth], activities: Iterable[Activity] = (),
                 faults_applied: Iterable[dict] = (), *, seed: int | None = None, mode: str | None = None,
                 messages: dict | None = None, gaps: Iterable[dict] = (), extra: dict | None = None,
                 observer_out: list | None = None) -> dict:
    """report.json for a finished in-process run. Faults are {kind, target, tick, ...} as applied."""
    obs = RunObserver(scenario, seed=seed, mode=mode)
    for g in gaps:
        obs.on_gap(g)
    faults = sorted((dict(f) for f in faults_applied), key=lambda f: f.get("tick", 0))
    acts = sorted(activities, key=lambda a: a.tick)
    fi = 0
    # faults take effect at the barrier of their tick: before any broadcast of that tick
    for a in acts:
        while fi < len(faults) and faults[fi].get("tick", 0) <= a.tick:
            obs.on_fault(faults[fi])
            fi += 1
        obs.on_activity(a)
    for f in faults[fi:]:
        obs.on_fault(f)
    for t in truths:
        obs.on_truth(t)
    if observer_out is not None:
        observer_out.append(obs)
    return obs.report(messages=messages, extra=extra)


def messages_summary(per: dict[str, dict[int, dict]], sources: dict[str, str] | None = None) -> dict:
    """report.json's `messages`: the totals, and `by_process` (each process's counts summed
    over its incarnations, with `incarnations` reported and where they came from). `invalid`
    repeats `malformed` under its older name."""
    from swarm_bus.counters import COUNT_FIELDS, total

    by_process: dict[str, dict] = {}
    totals = {k: 0 for k in COUNT_FIELDS}
    for proc in sorted(per):
        t = total(per[proc])
        t["invalid"] = t["malformed"]
        t["incarnations_reported"] = sorted(int(i) for i in per[proc])
        t["source"] = (sources or {}).get(proc, "bus_stats")
        by_process[proc] = t
        for k in COUNT_FIELDS:
            totals[k] += t[k]
    totals["invalid"] = totals["malformed"]
    return dict(totals, by_process=by_process)
