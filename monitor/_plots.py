"""PNG plots of a run (matplotlib, Agg), per mission.

CMOMMT: trajectories, observed fraction, motivation levels. Box pushing: box progress,
misalignment and the pushes of each robot (box.png), motivation levels; no CMOMMT plot.

Every time axis is in ticks (run-clock seconds on a second axis above), and every fault
is drawn the same way in each (monitor/_plot_kit.py): its kind's colour (FAULT_COLOURS), a bar or a mark in a
"faults" strip above the data, in lanes so that overlapping faults never blend and no two
labels overlap. Ticks the monitor did not record (a monitor gap) are hatched and no line
crosses them. The motivation plot follows the seed paper's Figures 21 and 23: one panel
per robot, one line per behaviour set, the activation threshold dashed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from ._plot_kit import DPI, FAULT_FONT, TimeStack, _broken, dead_windows, fault_colour, fault_label
from .report import RunObserver


def _score_text(observer: RunObserver) -> str:
    """', A = 6.51 of 10 targets (65.1 %)': the paper's score, for a title."""
    c = observer.cmommt
    if not c.ticks or observer.world_kind != "cmommt":
        return ""
    n = observer.n_targets
    return f"\nA = {c.A:.2f} of {n} targets ({100 * c.observed_fraction:.1f} %) over {c.ticks} ticks"


# a fault on a robot marked where its body was then: x where it went wrong, ^ where it came back
_TRAJECTORY_MARKS = {"kill": "X", "stop": "X", "pause": "X", "replace": "X", "degrade": "X",
                     "restart": "^", "resume": "^", "restore": "^"}


def place_labels(fig, ax, labels: list[tuple[float, float, str, str]]) -> list:
    """Annotates (x, y, text, colour) points so that no label box meets another: each tries
    offsets in widening rows above and below its point, a leader line when it is moved."""
    from matplotlib.transforms import Bbox

    fig.canvas.draw()  # the axes' final place (equal aspect), for pixel positions
    renderer = fig.canvas.get_renderer()
    placed: list = [ax.get_legend().get_window_extent(renderer)] if ax.get_legend() else []
    inside = ax.get_window_extent(renderer)
    out = []
    pts = DPI / 72.0
    for x, y, text, colour in labels:
        px, py = ax.transData.transform((x, y))
        probe = ax.annotate(text, (x, y), fontsize=FAULT_FONT)
        bb = probe.get_window_extent(renderer)
        probe.remove()
        w, h = bb.width + 4, bb.height + 2
        choice = None
        for row in range(40):
            for dx, dy in ((8, 6 + 11 * row), (8, -6 - h / pts - 11 * row), (-8 - w / pts, 6 + 11 * row),
                           (-8 - w / pts, -6 - h / pts - 11 * row)):
                box = Bbox.from_bounds(px + dx * pts, py + dy * pts, w, h)
                if inside.contains(box.x0, box.y0) and inside.contains(box.x1, box.y1) \
                        and not any(box.overlaps(o) for o in placed):
                    choice = (dx, dy, box)
                    break
            if choice:
                break
        dx, dy, box = choice or (8, 6, Bbox.from_bounds(px, py, w, h))
        placed.append(box)
        far = abs(dy) > 20 or dx < 0
        out.append(ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", fontsize=FAULT_FONT,
                               color="black", gid="fault-label", va="bottom", ha="left",
                               bbox=dict(boxstyle="square,pad=0.1", fc="white", ec=colour, lw=0.8, alpha=0.9),
                               arrowprops=dict(arrowstyle="-", color=colour, lw=0.7) if far else None))
    return out


def trajectories_figure(observer: RunObserver):
    import matplotlib.pyplot as plt

    faults = observer.faults
    fig, ax = plt.subplots(figsize=(7, 7), dpi=DPI)
    radius = (getattr(observer.scenario, "world", {}) or {}).get("arena_radius")
    if radius:
        ax.add_patch(plt.Circle((0, 0), radius, fill=False, color="grey", lw=0.8))
    for j, ser in enumerate(observer.target_paths):
        if ser.rows:
            ax.plot([r[1] for r in ser.rows], [r[2] for r in ser.rows], color="tab:red", lw=0.5, alpha=0.4,
                    label="targets" if j == 0 else None)
    cmap = plt.get_cmap("tab10")
    labels = []
    kinds = set()
    for i, (rid, ser) in enumerate(sorted(observer.trajectories.items())):
        if not ser.rows:
            continue
        ax.plot([r[1] for r in ser.rows], [r[2] for r in ser.rows], color=cmap(i % 10), lw=0.9, label=rid)
        ax.plot(ser.rows[0][1], ser.rows[0][2], "o", color=cmap(i % 10), ms=4)
        by_tick = {r[0]: r for r in ser.rows}
        for f in faults:
            if f.get("target") == rid and f.get("kind") in _TRAJECTORY_MARKS:
                near = by_tick[min(by_tick, key=lambda t: abs(t - int(f.get("tick", 0))))]
                c = fault_colour(f["kind"])
                ax.plot(near[1], near[2], _TRAJECTORY_MARKS[f["kind"]], color=c, mec="black", mew=0.8, ms=9,
                        gid=f"fault:{f['kind']}")
                labels.append((near[1], near[2], f"{fault_label(f)} @ tick {f.get('tick')}", c))
                kinds.add(f["kind"])
    ax.set_aspect("equal")
    ax.set_xlabel("x (arena units)")
    ax.set_ylabel("y (arena units)")
    ax.set_title(f"{observer.name}: trajectories (o = start, X = fault, ^ = back: restart, resume, restore)"
                 f"{_score_text(observer)}", fontsize=9)
    from matplotlib.lines import Line2D

    h, _ = ax.get_legend_handles_labels()
    h += [Line2D([], [], marker=_TRAJECTORY_MARKS[k], color=fault_colour(k), mec="black", ls="none", label=f"fault: {k}")
          for k in sorted(kinds)]
    ax.legend(handles=h, fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    place_labels(fig, ax, labels)
    return fig


def observed_fraction_figure(observer: RunObserver):
    s = observer.cmommt.series()
    stack = TimeStack(observer, [2.6], f"{observer.name}: observed fraction{_score_text(observer)}")
    ax = stack.axes[0]
    if s["tick"]:
        running, total = [], 0.0
        for k, v in enumerate(s["fraction"]):
            total += v
            running.append(total / (k + 1))
        ax.plot(*_broken(s["tick"], s["fraction"]), lw=0.8, color="tab:blue", label="observed fraction")
        ax.plot(*_broken(s["tick"], running), lw=1.5, color="black", label="running mean (A/n)")
    stack.mark_faults(ax)
    stack.mark_gaps(ax, label=True)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("fraction of targets\nobserved (0..1)")
    stack.legend(ax)
    return stack


def box_figure(observer: RunObserver):
    """Box progress, misalignment and each robot's pushes (one row a robot, a bar a push
    coloured by its end), the robots' dead spells grey."""
    from matplotlib.patches import Patch

    box = observer.box
    bs = box.series()
    result = box.result()
    robots = sorted(set(result["pushes_per_robot"]) | {p["robot"] for p in result["pushes"]}
                    | {r for r in observer.trajectories if r in observer.robot_ids})
    goal = f", goal {box.goal:g}" if box.goal is not None else ""
    reached = f" reached at tick {box.goal_tick}" if box.goal_tick is not None else " not reached" if goal else ""
    stack = TimeStack(observer, [1.6, 1.3, 0.3 * max(len(robots), 1) + 0.4],
                      f"{observer.name}: box progress {box.progress:g}{goal}{reached}; "
                      f"max misalignment {box.max_misalignment:g}")
    prog, mis, pushes = stack.axes
    prog.plot(*_broken(bs["tick"], bs["progress"]), color="black", lw=1.2, label="progress")
    if box.goal is not None and bs["progress"] and box.goal <= 1.5 * max(bs["progress"]):
        prog.axhline(box.goal, color="black", ls="--", lw=0.8, label="goal")
    prog.set_ylabel("box progress\n(arena units)", fontsize=8)
    mis.plot(*_broken(bs["tick"], bs["misalignment"]), color="tab:purple", lw=1.0, label="misalignment")
    if box.misalignment_limit is not None:
        mis.axhline(box.misalignment_limit, color="tab:purple", ls="--", lw=0.8, label="misalignment limit")
    mis.set_ylabel("misalignment\n(arena units)", fontsize=8)
    for ax in (prog, mis):
        top = max([v for v in ax.get_lines()[0].get_ydata() if v == v] + [1.0])
        if ax is mis and box.misalignment_limit is not None:
            top = max(top, box.misalignment_limit)
        if ax is prog and len(ax.get_lines()) > 1:
            top = max(top, box.goal)
        ax.set_ylim(0, 1.1 * top)
    ends = {"left": "#1b7837", "right": "#762a83"}
    for i, rid in enumerate(robots):
        spans = {"left": [], "right": []}
        for p in result["pushes"]:
            if p["robot"] == rid:
                start = p["tick_start"] if p["tick_start"] is not None else p["tick_end"] - 1
                spans.setdefault(p["end"], []).append((start, max(p["tick_end"] - start, 1)))
        for end, bars in spans.items():
            pushes.broken_barh(bars, (i - 0.35, 0.7), color=ends.get(end, "grey"), lw=0)
        for a, b in dead_windows(observer.trajectories.get(rid).rows if rid in observer.trajectories else []):
            pushes.broken_barh([(a, b - a)], (i - 0.45, 0.9), color="grey", alpha=0.3, lw=0)
    counts = result["pushes_per_robot"]
    pushes.set_yticks(range(len(robots)))
    pushes.set_yticklabels([f"{r} (L {counts.get(r, {}).get('left', 0)}, R {counts.get(r, {}).get('right', 0)})"
                            for r in robots], fontsize=7)
    pushes.set_ylim(len(robots) - 0.5, -0.5)
    pushes.set_ylabel("pushes\nper robot", fontsize=8)
    for ax in stack.axes:
        stack.mark_faults(ax)
        stack.mark_gaps(ax, label=ax is prog)
    stack.legend(prog)
    mis.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    pushes.legend(handles=[Patch(color=ends["left"], label="push: left end"), Patch(color=ends["right"], label="push: right end"),
                           Patch(color="grey", alpha=0.3, label="robot not running")],
                  fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    return stack


def draw_plots(observer: RunObserver) -> dict[str, Any]:
    """{file name: figure or TimeStack} of the plots this run's mission has."""
    import matplotlib

    matplotlib.use("Agg")
    out: dict[str, Any] = {}
    if observer.world_kind == "cmommt":
        out["trajectories.png"] = trajectories_figure(observer)
        out["observed_fraction.png"] = observed_fraction_figure(observer)
    mot = motivation_figure(observer, per_robot=len(observer.robots) > PER_ROBOT_PANELS_FROM)
    if mot is not None:
        out["motivation.png"] = mot
    if observer.box is not None and observer.box.series()["tick"]:
        out["box.png"] = box_figure(observer)
    return out


def write_plots(out_dir: str | Path, observer: RunObserver) -> list[str]:
    import matplotlib.pyplot as plt

    plots = Path(out_dir) / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    written: list[str] = []
    for name, fig in draw_plots(observer).items():
        if isinstance(fig, TimeStack):
            written.append(fig.save(plots / name))
        else:
            fig.savefig(plots / name, dpi=DPI, bbox_inches="tight")
            plt.close(fig)
            written.append(str(plots / name))
    return written


PER_ROBOT_PANELS_FROM = 3  # beyond this many robots, one motivation panel per robot rather than per set


def motivation_figure(observer: RunObserver, title: str = "", only: list[str] | None = None,
                      per_robot: bool = False) -> TimeStack | None:
    """The motivation levels of the seed's Figures 21 and 23 (see plot_motivation), or None."""
    robots = [(rid, r) for rid, r in sorted(observer.robots.items()) if r.motivation.rows
              and (only is None or rid in only)]
    if not robots:
        return None
    sets_of = {rid: sorted({b for row in r.motivation.rows for b in row[2]}) for rid, r in robots}
    all_sets = sorted({b for sets in sets_of.values() for b in sets})
    if per_robot:
        panels = [(rid, r, sets_of[rid]) for rid, r in robots]
    else:
        panels = [(rid, r, [b]) for rid, r in robots for b in sets_of[rid]]
    t_max = max([observer.last_tick] + [row[0] for _, r in robots for row in r.motivation.rows])
    stack = TimeStack(observer, [0.95] * len(panels),
                      title or ("motivation per robot" + ("" if per_robot else " and behaviour set")
                                + " (dashed: threshold; grey: dead; lines: that robot's faults)"
                                + ("" if any(v for _, r in robots for row in r.motivation.rows for v in row[2].values())
                                   else "\nevery level is 0 in this run")), t_max=t_max)
    labelled: set = set()
    top_all = 0.0
    # a-cmommt keeps no ALLIANCE motivation (its levels stay 0): each robot's observed targets beside them
    seen_axes: list | None = [] if observer.world_kind == "cmommt" and per_robot else None
    for k, (ax, (rid, r, sets)) in enumerate(zip(stack.axes, panels)):
        top = r.threshold
        for b in sets:
            pts = [(row[0], row[2][b]) for row in r.motivation.rows if b in row[2]]
            spacing = sorted(q2[0] - q1[0] for q1, q2 in zip(pts, pts[1:]))
            silence = 3 * spacing[len(spacing) // 2] if spacing else float("inf")
            dead = dead_windows(observer.trajectories[rid].rows) if rid in observer.trajectories else []
            xs, ys = [], []
            for i, (x, y) in enumerate(pts):
                if i and (x - pts[i - 1][0] > silence or any(pts[i - 1][0] < b2 and x >= a for a, b2 in dead)):
                    xs.append(float("nan"))
                    ys.append(float("nan"))
                xs.append(x)
                ys.append(y)
            top = max([top] + [y for y in ys if y == y and not math.isinf(y)])
            colour = f"C{all_sets.index(b) % 10}" if per_robot else f"C{k % 10}"
            ax.plot(xs, ys, lw=1, color=colour, label=None if b in labelled or not per_robot else b)
            labelled.add(b)
        for a, b2 in (dead_windows(observer.trajectories[rid].rows) if rid in observer.trajectories else []):
            ax.axvspan(a, b2, color="grey", alpha=0.25, lw=0)
        if seen_axes is not None and rid in observer.observing:
            rows = observer.observing[rid].rows
            from matplotlib.ticker import MaxNLocator

            twin = ax.twinx()
            twin.fill_between(*_broken([r[0] for r in rows], [r[1] for r in rows]), step="post", color="tab:cyan",
                              alpha=0.3, lw=0, label="targets it observes (right axis)")
            most = max([r[1] for o in observer.observing.values() for r in o.rows] + [1])
            twin.set_ylim(0, most * 1.15)  # one scale for every robot
            twin.yaxis.set_major_locator(MaxNLocator(integer=True, nbins=3))
            twin.set_ylabel("targets", fontsize=6)
            twin.tick_params(labelsize=6)
            seen_axes.append(twin)
        ax.axhline(r.threshold, color="black", ls="--", lw=0.8)
        stack.mark_faults(ax, only_target=rid)
        stack.mark_gaps(ax, label=k == 0)
        ax.set_ylabel(rid if per_robot else f"{rid}\n{sets[0]}", rotation=0, ha="right", va="center", fontsize=7)
        ax.tick_params(labelsize=7)
        top_all = max(top_all, top)
        ax.set_ylim(-0.04 * top, 1.08 * top)  # the whole of every peak: an active set's level rises past theta
    if per_robot:
        for ax in stack.axes:
            ax.set_ylim(-0.04 * top_all, 1.08 * top_all)  # one scale: ten robots comparable at a glance
        stack.fig.supylabel("motivation level (activation at the dashed threshold)", fontsize=8)
    from matplotlib.patches import Patch

    first = stack.axes[0]
    extra = [Patch(color="grey", alpha=0.25, label="robot dead")]
    if seen_axes:
        extra.append(Patch(color="tab:cyan", alpha=0.3, label="targets it observes\n(right axis)"))
    stack.legend(first, handles=extra, x=1.08 if seen_axes else 1.01)
    if per_robot:
        first.get_legend().set_title("behaviour set", prop={"size": 7})
    return stack


def plot_motivation(observer: RunObserver, path: str | Path, title: str = "", only: list[str] | None = None,
                    dpi: int = 90, per_robot: bool = False) -> str:
    """The motivation levels of the seed's Figures 21 and 23: one panel per robot and behaviour set,
    the threshold dashed, the robot's faults marked, no line drawn across a silence or a death,
    each panel tall enough for its highest peak (an active set's level keeps rising past theta).
    ``only``: these robots (default all). ``per_robot``: one panel per robot instead, a line per
    behaviour set (the same colour in every panel, a legend beside the panels) and one y scale
    shared by all, so that ten robots stay readable and comparable. Returns the path written
    ("" when nothing to plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stack = motivation_figure(observer, title=title, only=only, per_robot=per_robot)
    if stack is None:
        return ""
    stack.fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(stack.fig)
    return str(path)


def write_report_and_plots(out_dir: str | Path, observer: RunObserver, report: dict[str, Any], plots: bool = True) -> dict:
    """report.json (atomically: a crash mid-write never leaves half a report) and the plots."""
    import os

    from swarm_bus.disk import is_disk_full
    from swarm_bus.runtime import write_json_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    full = None
    if plots:
        try:
            report["plots"] = [os.path.relpath(p, out) for p in write_plots(out, observer)]
        except Exception as e:  # a plot failure must not cost the report
            report["plots_error"] = f"{type(e).__name__}: {e}"
            full = e if is_disk_full(e) else None
    write_json_atomic(out / "report.json", report, default=str)
    if full is not None:
        raise full  # a full disk is the run's problem (disk_full), not only the plots'
    return report
