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
report.json fields as ``python -m monitor``.
"""

from __future__ import annotations

from typing import Any, Iterable

from swarm_bus import MAX_PAYLOAD, Activity, Truth

from ._faults import LINK_KINDS, ROBOT_TARGET_KINDS
from ._seqgaps import SeqGaps
from ._suspicions import SuspicionTracker
from .scoring import BoxScorer, CmommtScorer

DETECTABLE_KINDS = ("kill", "stop", "pause", "replace")  # faults that silence a robot's broadcasts
# processes, and event names or incarnations per process, the observer keeps counts for: what a
# message names costs bounded memory (beyond: not kept, or counted as "other")
PROCESSES_KEPT, NAMES_KEPT = 4096, 256
MISNAMED_KEPT = 64  # distinct (kind, name claimed) counted per principal; beyond, "kind:other"
_SERIES_CAP = 20_000  # points kept per trajectory series; beyond it every other point is dropped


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


# --- the run's verdict ----------------------------------------------------------
FAILED_KEPT = 1000  # failed faults listed in report.json (the trace keeps every one)
# A fault whose target was not in the state it acts on (a kill of a robot already gone, a join of
# one running) found nothing to do, as deploy/sim.py has it too: planned by the schedule, not a
# failure of the run. The supervisor says so (ProcessReport.moot; the fault record's "moot").
# Any other failure (no supervisor or node, no answer, a start that failed) is one.
REFUSAL_THRESHOLD = 10  # refused data messages (a buggy driver's few glitches) tolerated before the run fails
CONTROL_KINDS = ("clock", "barrier_ack", "impairment", "world_control", "process_control")
INTRUSION_REASONS = ("conflicting duplicate of a tick",)  # refused data that can only be a second sender


def _problem(code: str, message: str) -> dict:
    return {"code": code, "message": message}


CRASHES_NAMED = 5  # crashes a problem names one by one (report.json `crashes` has each)


def crash_text(c: dict) -> str:
    """One crash of report.json's `crashes`, for a problem or note."""
    code = c.get("exit_code")
    how = f"was killed by signal {-code}" if isinstance(code, int) and code < 0 else f"exited with code {code}"
    log = str(c.get("process", "")).replace("/", "-") + ".log"
    return (f"{c.get('process')} (incarnation {c.get('incarnation')}) {how} at tick {c.get('tick')}: "
            f"{c.get('error') or 'no error in its log'} (logs/{log})")


def assess_crashes(report: dict, crashes: str = "problem") -> tuple[list[dict], list[dict]]:
    """(problems, notes) about report["crashes"] (the launcher's: exits of processes that no
    fault, restart or stop explains). A problem each, or with `crashes` = "note" (the scenario's
    monitor.crashes: crashes are part of its experiment) one note."""
    rows = [c for c in report.get("crashes") or [] if isinstance(c, dict)]
    if not rows:
        return [], []
    if crashes == "note":
        return [], [_problem("process_crashed", f"{len(rows)} process(es) exited unplanned, counted as part of the "
                             "experiment (monitor.crashes = \"note\"): " + "; ".join(crash_text(c) for c in rows[:CRASHES_NAMED])
                             + (f"; and {len(rows) - CRASHES_NAMED} more" if len(rows) > CRASHES_NAMED else ""))]
    problems = [_problem("process_crashed", crash_text(c) + "; no fault, restart or stop explains it "
                         "(monitor.crashes = \"note\" counts crashes as part of the experiment)")
                for c in rows[:CRASHES_NAMED]]
    if len(rows) > CRASHES_NAMED:
        problems.append(_problem("process_crashed", f"and {len(rows) - CRASHES_NAMED} more crashes (report.json "
                                 "`crashes` has each)"))
    return problems, []


def assess(report: dict, threshold: int = REFUSAL_THRESHOLD) -> tuple[list[dict], list[dict]]:
    """(problems, notes) of a report: what makes a run fail, and what it did that was planned.

    Problems: the run ended before its planned ticks or without an end recorded; it scored
    fewer ticks than the world ran (unless a scheduled monitor-kill explains every gap); it
    never heard some robot's activity broadcast (unless a monitor-kill or router fault explains it); a
    control message (clock, barrier ack, impairment, world control, process control) was
    refused, or a message was seen forged under a process's name; more than `threshold`
    other messages were refused. The launcher adds what only it knows (deploy/_up.py)."""
    problems: list[dict] = []
    notes: list[dict] = []
    planned, scored, end_tick = report.get("ticks_planned"), report.get("ticks") or 0, report.get("end_tick")
    if end_tick is None:
        problems.append(_problem("no_end", "the trace records no end of the run (the world's Clock(end) never arrived)"))
    elif planned and end_tick < planned:
        problems.append(_problem("ended_early", f"the run ended after {end_tick} of {planned} planned ticks"))
    ran = end_tick
    if isinstance(ran, int) and scored < ran:
        gaps = [g for g in report.get("gaps", []) if isinstance(g, dict)]
        kills = sorted(int(f.get("tick", 0)) for f in report.get("faults", []) if f.get("kind") == "monitor-kill")
        explained = bool(gaps) and len(kills) >= len(gaps) and all(
            k <= int(g.get("after_tick", -1)) + 1 for k, g in zip(kills, gaps))
        text = f"{ran - scored} of {ran} ticks the world ran were not scored (no truth recorded for them)"
        ranges = report.get("unrecorded_ranges")
        routers = sorted(int(f.get("tick", 0)) for f in report.get("faults", []) if f.get("kind") == "router")
        # a realtime run keeps ticking while the router is down: each router fault explains the
        # first run of unscored ticks at or after its tick (a lockstep barrier holds instead)
        by_router = bool(routers) and isinstance(ranges, list) and bool(ranges) and all(
            any(k <= r[0] and not any(k <= q[0] < r[0] for q in ranges) for k in routers) for r in ranges)
        if explained:
            notes.append(_problem("ticks_unscored_by_fault", text + ", each gap after a scheduled monitor-kill"))
        elif by_router:
            notes.append(_problem("ticks_unscored_by_fault", text + ", each run of them the outage of a scheduled "
                                  "router fault (ticks " + ", ".join(f"{a}-{b}" for a, b in ranges) + ")"))
        else:
            problems.append(_problem("ticks_unscored", text))
    failed = [f for f in report.get("faults_failed") or [] if isinstance(f, dict)]
    moot = [f for f in failed if f.get("moot") is True]
    broken = [f for f in failed if f not in moot]

    def said(fs: list[dict]) -> str:
        return "; ".join(f"{f.get('kind')} {f.get('target')} at tick {f.get('tick')}: {f.get('detail')}" for f in fs[:5]) + (
            f"; and {len(fs) - 5} more (trace.rec has each)" if len(fs) > 5 else "")

    if broken:
        problems.append(_problem("fault_failed", f"{len(broken)} fault(s) could not be carried out, so the run is not "
                                 f"the one scheduled: {said(broken)}"))
    if moot:
        notes.append(_problem("fault_moot", f"{len(moot)} fault(s) found their target not in the state they act on "
                              f"and changed nothing: {said(moot)}"))
    missed = {str(r): n for r, n in (report.get("activity_missed") or {}).items() if isinstance(n, int) and n > 0}
    if missed:
        lost = sum(missed.values())
        text = (f"the monitor never heard {lost} activity broadcast(s) (seq numbers skipped: "
                + ", ".join(f"{r} {n}" for r, n in sorted(missed.items())) + "), so the trace and the "
                "liveness figures lack them")
        # a monitor restart or a router outage loses broadcasts by design: the fault explains them
        explaining = sorted({f.get("kind") for f in report.get("faults", []) if f.get("kind") in ("monitor-kill", "router")})
        if explaining:
            notes.append(_problem("activity_missed_by_fault", text + ", during scheduled " + " and ".join(explaining) + " faults"))
        else:
            problems.append(_problem("activity_missed", text))
    controls, intrusions, data, forged, misnamed = [], [], 0, [], []
    jumped = 0
    jumps = len([f for f in report.get("faults", []) if f.get("kind") == "router"]) if report.get("mode") == "realtime" else 0
    # a robot stopped (pause) past its lease comes back with a stale tick reference: its first
    # clock (or sensors) after the resume is refused as ahead of its window, the next confirms the
    # jump - one per kind and pause, and only that robot's own
    pauses: dict[str, int] = {}
    for f in report.get("faults", []):
        if f.get("kind") == "pause":
            pauses["robot/" + str(f.get("target"))] = pauses.get("robot/" + str(f.get("target")), 0) + 1
    for proc, r in sorted((report.get("refusals") or {}).items()):
        for tag, n in (r.get("refused") or {}).items():
            kind, _, reason = tag.partition(":")
            if reason == "tick ahead of the window" and n <= jumps + pauses.get(proc, 0):
                # after a realtime router outage the world's clock is ahead of every receiver's
                # window: its first clock, sensors or truth is refused, the next confirms the jump
                # (one per kind, process and outage)
                jumped += n
            elif kind in CONTROL_KINDS:
                controls.append(f"{proc} refused {n} {kind} ({reason})")
            elif reason in INTRUSION_REASONS:
                intrusions.append(f"{proc} refused {n} {kind} ({reason})")
            else:
                data += n
        for kind, n in (r.get("forged") or {}).items():
            if n:
                forged.append(f"{proc} saw {n} {kind} message(s) under its name that it never sent")
        others = {t: n for t, n in (r.get("sent_as_others") or {}).items() if isinstance(n, int) and n > 0}
        if others:
            named = ", ".join(f"{t.partition(':')[2] or '(empty)'} {n}" for t, n in sorted(others.items())[:5])
            misnamed.append(f"{proc} put {sum(others.values())} message(s) on its own key naming another process "
                            f"as their sender ({named}{', ...' if len(others) > 5 else ''})")
    if jumped:
        notes.append(_problem("ticks_jumped_by_fault", f"{jumped} messages refused as ahead of the receivers' tick "
                              f"window right after {jumps} scheduled router outage(s) and {sum(pauses.values())} "
                              f"pause(s) of the receiving robot (the jump is then confirmed)"))
    if controls or intrusions:
        problems.append(_problem("forged_control_refused", "; ".join(controls + intrusions)))
    if forged:
        problems.append(_problem("forged_messages_seen", "; ".join(forged) + " (only the transport's access control "
                                 "keeps such messages off the bus: docs/security.md)"))
    if misnamed:
        problems.append(_problem("sent_as_others", "; ".join(misnamed) + ": refused and credited to no one else "
                                 "(whoever holds that process's credential sent them: docs/security.md)"))
    if data > threshold:
        problems.append(_problem("intrusion_refused", f"{data} messages refused by receiver checks "
                                 f"(more than {threshold}: a second sender or a broken driver)"))
    elif data:
        notes.append(_problem("messages_refused", f"{data} messages refused by receiver checks (at most {threshold} tolerated)"))
    notes += assess_oversize(report)
    return problems, notes


def assess_oversize(report: dict) -> list[dict]:
    """The note `oversize_dropped` when receivers dropped payloads over MAX_PAYLOAD unread."""
    by_process = (report.get("messages") or {}).get("by_process") if isinstance(report.get("messages"), dict) else None
    big = {str(p): t["oversize"] for p, t in (by_process or {}).items()
           if isinstance(t, dict) and isinstance(t.get("oversize"), int) and t["oversize"] > 0}
    if not big:
        return []
    return [_problem("oversize_dropped", f"{sum(big.values())} payload(s) over the {MAX_PAYLOAD}-byte cap dropped "
                     "unread by their receivers (" + ", ".join(f"{p} {n}" for p, n in sorted(big.items())[:8])
                     + "): no process of the swarm sends one, so a sender outside the protocol")]


def assess_denials(report: dict) -> list[dict]:
    """The problem `intrusion_denied` when the hub or router refused a login (report["denied"],
    which only the launcher knows: it lists it among its own problems, so that `swarm report`
    keeps it). Refused at the door, like intrusion_refused at the receivers: someone tried to
    join the run's bus with a credential that is not theirs (docs/security.md, "Denials")."""
    raw = report.get("denied")
    denied = {str(k): n for k, n in raw.items() if isinstance(n, int) and not isinstance(n, bool) and n > 0} \
        if isinstance(raw, dict) else {}
    if not denied:
        return []
    reasons = report.get("denied_reasons") if isinstance(report.get("denied_reasons"), dict) else {}
    return [_problem("intrusion_denied", f"the {report.get('denied_at', 'hub')} refused {sum(denied.values())} "
                     "login(s): " + ", ".join(f"{k} {n}" for k, n in sorted(denied.items())[:10])
                     + (f" ({', '.join(f'{r} {n}' for r, n in sorted(reasons.items())[:10])})" if reasons else "")
                     + "; nobody got in, but someone tried")]


# Faults that lose or delay commands on the bus or stop the world: misses are then the
# experiment's. (A fault aimed at a robot, ROBOT_TARGET_KINDS, makes that robot's misses its own.)
MISS_EXCUSING_KINDS = (*LINK_KINDS, "router", "world-kill")


def assess_deadlines(report: dict, max_missed_share: float, links_impaired: bool = False) -> tuple[list[dict], list[dict]]:
    """(problems, notes) about realtime deadline misses, from the world's account that the
    launcher puts in report["world"]: a realtime robot-tick without that tick's command ran on
    the robot's older command. More than `max_missed_share` of the robot-ticks means the
    machine (or the robots) did not keep up with the run's rate, so the score is not the
    swarm's at that rate: a problem. Misses of robots that a process fault took down are
    that fault's; with link faults, router faults or static impairments a miss cannot be told
    from the experiment's own losses, so they are a note then. Lockstep misses are left to
    exact replay (`swarm sim`)."""
    w = report.get("world")
    if not isinstance(w, dict) or w.get("mode") != "realtime":
        return [], []
    per_robot = w.get("deadline_misses_per_robot")
    robot_ticks = w.get("robot_ticks")
    if not isinstance(per_robot, dict) or not isinstance(robot_ticks, int) or robot_ticks <= 0:
        return [], []
    faults = [f for f in report.get("faults", []) if isinstance(f, dict)]
    down = {str(f.get("target")) for f in faults if f.get("kind") in ROBOT_TARGET_KINDS}
    counted = {str(r): n for r, n in per_robot.items() if isinstance(n, int) and n > 0 and str(r) not in down}
    misses = sum(counted.values())
    if not misses:
        return [], []
    share = misses / robot_ticks
    worst = ", ".join(f"{r} {n}" for r, n in sorted(counted.items(), key=lambda kv: (-kv[1], kv[0]))[:5])
    text = (f"{misses} of {robot_ticks} robot-ticks ({100 * share:.1f} %) ran without that tick's command "
            f"(deadline missed; most: {worst})")
    excused = sorted({str(f.get("kind")) for f in faults if f.get("kind") in MISS_EXCUSING_KINDS})
    if links_impaired:
        excused.append("bus impairments")
    if share <= max_missed_share:
        return [], [_problem("deadline_misses", text + f", within monitor.max_missed_share = {max_missed_share}")]
    if excused:
        return [], [_problem("deadline_misses_by_fault", text + ", more than monitor.max_missed_share = "
                             f"{max_missed_share}, with {' and '.join(excused)} in the run to explain them")]
    return [_problem("deadlines_missed", text + f": more than monitor.max_missed_share = {max_missed_share}, so the "
                     "robots did not keep up with the run's rate (too many robots for this machine, or a slow "
                     "controller); the score is not the swarm's at that rate")], []


def assess_lockstep_misses(report: dict, rule: str = "problem") -> tuple[list[dict], list[dict]]:
    """(problems, notes) about lockstep deadline misses (the world's account in report["world"]).
    A lockstep robot-tick that waited out world.lockstep_deadline ran without its command: the
    world held or stopped the body where the deterministic run (`swarm sim`, the same scenario
    and seed) used that command, so the run is no longer that run. A problem, naming the ticks,
    unless the scenario accepts wall-clock deadlines (monitor.lockstep_misses = "note")."""
    w = report.get("world")
    if not isinstance(w, dict) or w.get("mode") != "lockstep":
        return [], []
    per_robot = w.get("deadline_misses_per_robot")
    if not isinstance(per_robot, dict):
        return [], []
    counted = {str(r): n for r, n in per_robot.items() if isinstance(n, int) and not isinstance(n, bool) and n > 0}
    misses = sum(counted.values())
    if not misses:
        return [], []
    ticks = [t for t in w.get("deadline_miss_ticks") or [] if isinstance(t, int)][:10]
    worst = ", ".join(f"{r} {n}" for r, n in sorted(counted.items(), key=lambda kv: (-kv[1], kv[0]))[:5])
    where = f"ticks {', '.join(map(str, ticks))}{', ...' if misses > len(ticks) else ''}; " if ticks else ""
    text = (f"{misses} lockstep robot-tick(s) waited out world.lockstep_deadline and ran without that tick's "
            f"command ({where}most: {worst})")
    if rule == "note":
        return [], [_problem("lockstep_misses", text + ", accepted by monitor.lockstep_misses = \"note\"")]
    return [_problem("lockstep_diverged", text + ": the run is no longer the deterministic run `swarm sim` computes "
                     "for this scenario and seed (a robot too slow "
                     "for the deadline)")], []


# what a deliberate stop (`swarm down`, Ctrl-C) explains: a run stopped before its end
STOP_EXPLAINS = ("ended_early", "no_end")


def as_stopped(report: dict, stopped_by: str) -> dict:
    """A run stopped on purpose: the problems the stop explains become notes, and with no
    other problem its outcome is "stopped" (not "failed"); "ok" if it had reached its end."""
    problems = [p for p in report.get("problems", []) if isinstance(p, dict)]
    notes = [n for n in report.get("notes", []) if isinstance(n, dict)]
    explained = [p for p in problems if p.get("code") in STOP_EXPLAINS]
    problems = [p for p in problems if p.get("code") not in STOP_EXPLAINS]
    if not any(n.get("code") == "stopped" for n in notes):
        end = report.get("end_tick")
        at = f" at tick {end}" if isinstance(end, int) else ""
        notes.insert(0, _problem("stopped", f"the run was stopped{at} by {stopped_by}"))
    report["problems"] = problems
    report["notes"] = notes + explained
    report["outcome"] = "failed" if problems else ("stopped" if explained else "ok")
    return report


def with_verdict(report: dict, extra_problems: Iterable[dict] = (), threshold: int = REFUSAL_THRESHOLD,
                 max_missed_share: float | None = None, links_impaired: bool = False,
                 crashes: str = "problem", lockstep_misses: str = "problem", stopped_by: str = "") -> dict:
    """The report with `outcome` ("ok", "failed", or "stopped" when `stopped_by` names who
    stopped it on purpose), `problems` and `notes` set. With
    `max_missed_share` (the launcher's, which has the world's account), realtime deadline
    misses are judged too (assess_deadlines); report["crashes"] (the launcher's) by
    `crashes`, the scenario's monitor.crashes (assess_crashes)."""
    problems, notes = assess(report, threshold)
    crash_problems, crash_notes = assess_crashes(report, crashes)
    problems += crash_problems
    notes += crash_notes
    if max_missed_share is not None:
        more_problems, more_notes = assess_deadlines(report, max_missed_share, links_impaired)
        problems += more_problems
        notes += more_notes
        more_problems, more_notes = assess_lockstep_misses(report, lockstep_misses)
        problems += more_problems
        notes += more_notes
    problems = list(extra_problems) + problems
    report["problems"] = problems
    report["notes"] = notes
    report["outcome"] = "failed" if problems else "ok"
    return as_stopped(report, stopped_by) if stopped_by else report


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
