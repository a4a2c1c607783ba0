"""The drawing kit every plot of a run shares (monitor/_plots.py draws the figures): each
fault kind's colour, the windows a fault and its undo span, the lanes and labels of the
"faults" strip, the ticks the monitor did not record, and TimeStack, the time-aligned
panels with all of these drawn the same way in every figure."""

from __future__ import annotations

from pathlib import Path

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
