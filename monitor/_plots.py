"""PNG plots of a run (matplotlib, Agg), per mission.

CMOMMT: trajectories, observed fraction, motivation levels. Box pushing: box progress,
misalignment and the pushes of each robot (box.png), motivation levels; no CMOMMT plot.

Every time axis is in ticks (run-clock seconds on a second axis above), and every fault
is drawn the same way in each: its kind's colour (FAULT_COLOURS), a bar or a mark in a
"faults" strip above the data, in lanes so that overlapping faults never blend and no two
labels overlap. Ticks the monitor did not record (a monitor gap) are hatched and no line
crosses them. The motivation plot follows the seed paper's Figures 21 and 23: one panel
per robot, one line per behaviour set, the activation threshold dashed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .report import RunObserver

# undo kinds close a window opened by these
_WINDOW_OPENERS = {"kill": "restart", "stop": "restart", "pause": "resume", "loss": "heal", "latency": "heal",
                   "partition": "heal", "degrade": "restore"}

# One colour per fault kind, in every plot; the kinds that bring something back share green.
FAULT_COLOURS = {
    "kill": "#d62728", "stop": "#ff7f0e", "pause": "#bcbd22", "replace": "#8c564b", "degrade": "#e377c2",
    "loss": "#9467bd", "latency": "#17becf", "partition": "#1f3f9f", "world-kill": "#000000",
    "monitor-kill": "#6f6f6f", "router": "#b8860b", "join": "#2e8b57",
    "restart": "#2ca02c", "resume": "#2ca02c", "restore": "#2ca02c", "heal": "#2ca02c",
}
OTHER_FAULT_COLOUR = "#444444"
GAP_LABEL = "not recorded (monitor gap)"
DPI = 90
FAULT_FONT = 7  # points: the fault labels of the lanes and the map


def fault_colour(kind: str) -> str:
    return FAULT_COLOURS.get(kind, OTHER_FAULT_COLOUR)


def _windows(faults: list[dict], last_tick: int) -> list[tuple[int, int, dict, int | None]]:
    """(start, end, opening fault, index of the fault that closed it or None) per window."""
    from ._faults import UNDO_BASE

    ends = {f.get("undoes", f.get("ident", 0) - UNDO_BASE): (int(f.get("tick", 0)), k)
            for k, f in enumerate(faults) if f.get("undoes") is not None}
    out = []
    for k, f in enumerate(faults):
        if f.get("undoes") is not None or f.get("kind") not in _WINDOW_OPENERS:
            continue
        start = int(f.get("tick", 0))
        end, closer = ends.get(f.get("ident"), (None, None))
        if end is None:  # closed by a separately scheduled undo: restart r3 after kill r3, heal after partition
            kind = _WINDOW_OPENERS[f["kind"]]
            for j, g in enumerate(faults[k + 1:], k + 1):
                if g.get("kind") == "replace" and kind == "restart" or g.get("kind") == kind:
                    same = (g.get("target", "") in ("", f"fault{f.get('ident')}") if kind == "heal"
                            else g.get("target") == f.get("target"))
                    if same and int(g.get("tick", 0)) >= start:
                        end, closer = int(g.get("tick", 0)), j
                        break
        out.append((start, last_tick if end is None else end, f, closer))
    return out


def fault_windows(faults: list[dict], last_tick: int) -> list[tuple[int, int, str]]:
    """(start, end, label) per fault, closed by its undo (ident + UNDO_BASE) or the run's end."""
    return [(a, b, f"{f['kind']} {f.get('target', '')}".strip()) for a, b, f, _ in _windows(faults, last_tick)]


def dead_windows(rows: list[tuple]) -> list[tuple[int, int]]:
    """[(first dead tick, first tick alive again or last tick + 1)] from (tick, x, y, alive) rows."""
    out: list[tuple[int, int]] = []
    start = None
    for tick, _x, _y, alive in rows:
        if not alive and start is None:
            start = tick
        elif alive and start is not None:
            out.append((start, tick))
            start = None
    if start is not None and rows:
        out.append((start, rows[-1][0] + 1))
    return out


def _short_target(target: str) -> str:
    """'r0,r1,...,r9' -> '10 robots': a label names a few robots, counts many."""
    parts = [p for p in str(target or "").split(",") if p]
    return ",".join(parts) if len(parts) <= 3 else f"{len(parts)} robots"


def fault_label(f: dict) -> str:
    """'kill r3', 'loss 10 robots', 'world-kill (back after 2 s)': what a fault's mark says."""
    params = f.get("params") or {}
    text = f"{f.get('kind', '?')} {_short_target(f.get('target', ''))}".strip()
    if isinstance(params, dict):
        if params.get("body"):
            text += f" -> {params['body']}"
        if isinstance(params.get("restart_after"), (int, float)):
            text += f" (back after {params['restart_after']:g} s)"
    return text


def fault_marks(faults: list[dict], last_tick: int) -> list[dict]:
    """What the faults strip draws: {start, end (None for an instant), kind, label} per
    fault window (opened, then closed by its undo or the run's end) and per instant fault
    (world-kill, monitor-kill, router, join, replace, a restart that closes no window)."""
    windows = _windows(faults, last_tick)
    closers = {c for *_, c in windows if c is not None}
    marks = [{"start": a, "end": b, "kind": f["kind"], "label": fault_label(f)} for a, b, f, _ in windows]
    for k, f in enumerate(faults):
        if f.get("undoes") is not None or f.get("kind") in _WINDOW_OPENERS or k in closers:
            continue
        marks.append({"start": int(f.get("tick", 0)), "end": None, "kind": str(f.get("kind")), "label": fault_label(f)})
    return sorted(marks, key=lambda m: (m["start"], m["label"]))


def _text_width_px(text: str, size: float) -> float:
    from matplotlib.backends.backend_agg import RendererAgg
    from matplotlib.font_manager import FontProperties

    w, _h, _d = RendererAgg(10, 10, DPI).get_text_width_height_descent(text, FontProperties(size=size), ismath=False)
    return w


def assign_lanes(marks: list[dict], px_per_tick: float, t_max: float | None = None) -> int:
    """Sets each mark's "lane" (0 = top) so that no bar and no label meets another in its
    lane (a label takes its measured width; one that would run past t_max is put to the left
    of its mark, "left"); returns the number of lanes."""
    lanes: list[list[tuple[float, float]]] = []
    per_tick = 1 / max(px_per_tick, 1e-9)
    for m in marks:
        width = (_text_width_px("  " + m["label"], FAULT_FONT) + 6) * per_tick
        end = m["end"] if m["end"] is not None else m["start"]
        m["left"] = t_max is not None and m["start"] + width > t_max and m["start"] - width >= 0
        lo, hi = (m["start"] - width, end) if m["left"] else (m["start"], max(end, m["start"] + width))
        hi += 6 * per_tick
        for k, busy in enumerate(lanes):
            if all(hi <= a or lo >= b for a, b in busy):
                busy.append((lo, hi))
                m["lane"] = k
                break
        else:
            lanes.append([(lo, hi)])
            m["lane"] = len(lanes) - 1
    return len(lanes)


def not_recorded(observer: RunObserver) -> list[tuple[float, float]]:
    """Tick ranges with no record: the monitor's gaps and the ticks the world ran unrecorded."""
    spans = [(float(a), float(b) + 1) for a, b in observer.unrecorded_ranges()]
    for g in observer.gaps:
        a = g.get("after_tick", 0)
        b = g.get("resumed_tick")
        b = observer.last_tick if b is None else b
        if isinstance(a, (int, float)) and isinstance(b, (int, float)) and b > a + 1:
            spans.append((float(a) + 1, float(b)))
    return sorted(spans)


def _broken(ticks: list, values: list) -> tuple[list, list]:
    """The series with a NaN wherever ticks are missing: no line across a gap."""
    xs: list = []
    ys: list = []
    for k, (t, v) in enumerate(zip(ticks, values)):
        if k and t - ticks[k - 1] > 1:
            xs.append(float("nan"))
            ys.append(float("nan"))
        xs.append(t)
        ys.append(v)
    return xs, ys


class TimeStack:
    """One figure of panels sharing a tick axis, with the faults strip on top. Sizes are
    in inches and fixed (no tight_layout), so a tick's width in pixels is known before
    drawing and the lanes can be assigned from measured label widths."""

    WIDTH, LEFT, RIGHT, TOP, BOTTOM, SPACE, LANE = 10.0, 1.15, 2.35, 0.95, 0.55, 0.12, 0.2

    def __init__(self, observer: RunObserver, heights: list[float], title: str, t_max: int | None = None):
        import matplotlib.pyplot as plt

        self.observer = observer
        self.t_max = max(t_max if t_max is not None else observer.last_tick, 1)
        axes_w = self.WIDTH - self.LEFT - self.RIGHT
        self.marks = fault_marks(observer.faults, self.t_max)
        lanes = assign_lanes(self.marks, axes_w * DPI / (self.t_max * 1.02), t_max=self.t_max)
        lane_h = self.LANE * max(lanes, 1) + 0.1
        height = self.TOP + lane_h + sum(heights) + self.SPACE * len(heights) + self.BOTTOM
        self.fig = plt.figure(figsize=(self.WIDTH, height), dpi=DPI)
        y = height - self.TOP
        rects = []
        for h in [lane_h] + heights:
            y -= h
            rects.append((self.LEFT / self.WIDTH, y / height, axes_w / self.WIDTH, h / height))
            y -= self.SPACE
        self.lanes_ax = self.fig.add_axes(rects[0])
        self.axes = [self.fig.add_axes(r, sharex=self.lanes_ax) for r in rects[1:]]
        self.fig.suptitle(title, fontsize=9, y=1 - 0.15 / height, va="top")
        self._draw_lanes(max(lanes, 1))
        for ax in self.axes[:-1]:
            ax.tick_params(labelbottom=False)
        self.axes[-1].set_xlabel("tick")
        self.lanes_ax.set_xlim(-0.01 * self.t_max, 1.01 * self.t_max)

    def _draw_lanes(self, lanes: int) -> None:
        ax = self.lanes_ax
        ax.set_ylim(lanes - 0.5, -0.5)
        ax.set_yticks([])
        ax.set_ylabel("faults", rotation=0, ha="right", va="center", fontsize=8)
        ax.tick_params(labelbottom=False)
        for m in self.marks:
            c = fault_colour(m["kind"])
            if m["end"] is not None:
                ax.broken_barh([(m["start"], max(m["end"] - m["start"], 0.5))], (m["lane"] - 0.4, 0.8), color=c,
                               alpha=0.3, lw=0, gid=f"fault:{m['kind']}")
                ax.plot([m["start"]] * 2, [m["lane"] - 0.4, m["lane"] + 0.4], color=c, lw=2, gid=f"fault:{m['kind']}")
            else:
                ax.plot([m["start"]], [m["lane"]], marker="D", ms=5, color=c, ls="none", gid=f"fault:{m['kind']}")
            ax.text(m["start"], m["lane"], (m["label"] + "  ") if m["left"] else ("  " + m["label"]), fontsize=FAULT_FONT,
                    va="center", ha="right" if m["left"] else "left",
                    color="black", gid="fault-label", clip_on=False)
        if not self.marks:
            ax.text(0.5, 0.5, "no faults", transform=ax.transAxes, ha="center", va="center", fontsize=7, color="grey")
        ts = self.observer.tick_seconds
        if ts:
            sec = ax.secondary_xaxis("top", functions=(lambda t: t * ts, lambda s: s / ts))
            sec.set_xlabel("run-clock seconds", fontsize=8)
            sec.tick_params(labelsize=7)

    def mark_faults(self, ax, only_target: str | None = None) -> None:
        """Each fault's start (solid) and end (dotted) across a data panel, in its colour;
        `only_target`: just that robot's faults (a motivation panel)."""
        robot_faults = {fault_label(f) for f in self.observer.faults if f.get("target") == only_target}
        for m in self.marks:
            if only_target is not None and m["label"] not in robot_faults:
                continue
            c = fault_colour(m["kind"])
            ax.axvline(m["start"], color=c, lw=1.1, alpha=0.8, gid=f"fault:{m['kind']}")
            if m["end"] is not None and m["end"] < self.t_max:
                ax.axvline(m["end"], color=c, lw=1.1, ls=":", alpha=0.8, gid=f"fault:{m['kind']}")

    def mark_gaps(self, ax, label: bool = False) -> bool:
        spans = not_recorded(self.observer)
        for k, (a, b) in enumerate(spans):
            ax.axvspan(a, b, facecolor="none", edgecolor="grey", hatch="////", lw=0,
                       label=GAP_LABEL if label and k == 0 else None)
        return bool(spans)

    def legend(self, ax, handles: list | None = None, x: float = 1.01) -> None:
        """The data's own entries, then one entry per fault kind drawn (the colour key)."""
        from matplotlib.patches import Patch

        h, _ = ax.get_legend_handles_labels()
        kinds = sorted({m["kind"] for m in self.marks})
        extra = [Patch(color=fault_colour(k), alpha=0.6, label=f"fault: {k}") for k in kinds]
        from matplotlib.lines import Line2D

        if kinds:
            extra.append(Line2D([], [], color="black", lw=1, label="fault starts (solid),\nends (dotted)"))
        ax.legend(handles=h + list(handles or []) + extra, fontsize=7, loc="upper left", bbox_to_anchor=(x, 1.0),
                  borderaxespad=0)

    def save(self, path: Path) -> str:
        import matplotlib.pyplot as plt

        self.fig.savefig(path, dpi=DPI, bbox_inches="tight")
        plt.close(self.fig)
        return str(path)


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
