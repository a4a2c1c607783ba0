"""The run's verdict: the rules that judge a report (report.json's `outcome`, `problems` and
`notes`), pure functions of the report dict. monitor.report builds the report and re-exports
these (its public names)."""

from __future__ import annotations

from typing import Iterable

from swarm_bus import MAX_PAYLOAD

from ._faults import LINK_KINDS, ROBOT_TARGET_KINDS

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
    other messages were refused. The launcher adds what only it knows (deploy/_run_end.py)."""
    problems: list[dict] = []
    notes: list[dict] = []
    for rule in (assess_end, assess_unscored, assess_failed_faults, assess_activity_missed):
        more_problems, more_notes = rule(report)
        problems += more_problems
        notes += more_notes
    more_problems, more_notes = assess_refusals(report, threshold)
    return problems + more_problems, notes + more_notes + assess_oversize(report)


def assess_end(report: dict) -> tuple[list[dict], list[dict]]:
    """The problem `no_end` (no Clock(end) recorded) or `ended_early` (before the planned ticks)."""
    planned, end_tick = report.get("ticks_planned"), report.get("end_tick")
    if end_tick is None:
        return [_problem("no_end", "the trace records no end of the run (the world's Clock(end) never arrived)")], []
    if planned and end_tick < planned:
        return [_problem("ended_early", f"the run ended after {end_tick} of {planned} planned ticks")], []
    return [], []


def assess_unscored(report: dict) -> tuple[list[dict], list[dict]]:
    """Ticks the world ran with no truth recorded: a problem, unless a scheduled monitor-kill
    explains every gap or a router fault every run of them (a note then)."""
    scored, ran = report.get("ticks") or 0, report.get("end_tick")
    if not (isinstance(ran, int) and scored < ran):
        return [], []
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
        return [], [_problem("ticks_unscored_by_fault", text + ", each gap after a scheduled monitor-kill")]
    if by_router:
        return [], [_problem("ticks_unscored_by_fault", text + ", each run of them the outage of a scheduled "
                             "router fault (ticks " + ", ".join(f"{a}-{b}" for a, b in ranges) + ")")]
    return [_problem("ticks_unscored", text)], []


def assess_failed_faults(report: dict) -> tuple[list[dict], list[dict]]:
    """The problem `fault_failed` (a fault not carried out) and the note `fault_moot` (its
    target was not in the state it acts on)."""
    failed = [f for f in report.get("faults_failed") or [] if isinstance(f, dict)]
    moot = [f for f in failed if f.get("moot") is True]
    broken = [f for f in failed if f not in moot]

    def said(fs: list[dict]) -> str:
        return "; ".join(f"{f.get('kind')} {f.get('target')} at tick {f.get('tick')}: {f.get('detail')}" for f in fs[:5]) + (
            f"; and {len(fs) - 5} more (trace.rec has each)" if len(fs) > 5 else "")

    problems, notes = [], []
    if broken:
        problems.append(_problem("fault_failed", f"{len(broken)} fault(s) could not be carried out, so the run is not "
                                 f"the one scheduled: {said(broken)}"))
    if moot:
        notes.append(_problem("fault_moot", f"{len(moot)} fault(s) found their target not in the state they act on "
                              f"and changed nothing: {said(moot)}"))
    return problems, notes


def assess_activity_missed(report: dict) -> tuple[list[dict], list[dict]]:
    """Activity broadcasts the monitor never heard: a problem, unless a scheduled monitor-kill
    or router fault explains them (a note then)."""
    missed = {str(r): n for r, n in (report.get("activity_missed") or {}).items() if isinstance(n, int) and n > 0}
    if not missed:
        return [], []
    lost = sum(missed.values())
    text = (f"the monitor never heard {lost} activity broadcast(s) (seq numbers skipped: "
            + ", ".join(f"{r} {n}" for r, n in sorted(missed.items())) + "), so the trace and the "
            "liveness figures lack them")
    # a monitor restart or a router outage loses broadcasts by design: the fault explains them
    explaining = sorted({f.get("kind") for f in report.get("faults", []) if f.get("kind") in ("monitor-kill", "router")})
    if explaining:
        return [], [_problem("activity_missed_by_fault", text + ", during scheduled " + " and ".join(explaining) + " faults")]
    return [_problem("activity_missed", text)], []


def assess_refusals(report: dict, threshold: int = REFUSAL_THRESHOLD) -> tuple[list[dict], list[dict]]:
    """What the receivers refused or saw forged (report["refusals"]): refused controls and
    intrusions, forged and misnamed messages are problems, so are more than `threshold` other
    refusals; the refusals a router outage or a pause explains, and a few others, are notes."""
    problems: list[dict] = []
    notes: list[dict] = []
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
