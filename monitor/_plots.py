"""PNG plots of a run (matplotlib, Agg): trajectories, observed fraction, motivation levels.

The motivation plot follows the seed paper's Figures 21 and 23: one panel per robot,
one line per behaviour set, the activation threshold dashed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .report import RunObserver

# undo kinds close a window opened by these
_WINDOW_OPENERS = {"kill": "restart", "stop": "restart", "pause": "resume", "loss": "heal", "latency": "heal",
                   "partition": "heal", "degrade": "restore"}


def fault_windows(faults: list[dict], last_tick: int) -> list[tuple[int, int, str]]:
    """(start, end, label) per fault, closed by its undo (ident + UNDO_BASE) or the run's end."""
    from ._faults import UNDO_BASE

    ends = {f.get("undoes", f.get("ident", 0) - UNDO_BASE): int(f.get("tick", 0)) for f in faults if f.get("undoes") is not None}
    out = []
    for k, f in enumerate(faults):
        if f.get("undoes") is not None or f.get("kind") not in _WINDOW_OPENERS:
            continue
        start = int(f.get("tick", 0))
        end = ends.get(f.get("ident"))
        if end is None:  # closed by a separately scheduled undo: restart r3 after kill r3, heal after partition
            closer = _WINDOW_OPENERS[f["kind"]]
            for g in faults[k + 1:]:
                if g.get("kind") == "replace" and closer == "restart" or g.get("kind") == closer:
                    same = (g.get("target", "") in ("", f"fault{f.get('ident')}") if closer == "heal"
                            else g.get("target") == f.get("target"))
                    if same and int(g.get("tick", 0)) >= start:
                        end = int(g.get("tick", 0))
                        break
        out.append((start, last_tick if end is None else end, f"{f['kind']} {f.get('target', '')}".strip()))
    return out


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


# a fault on a robot marked where its body was then: x where it went wrong, ^ where it came back
_TRAJECTORY_MARKS = {"kill": "x", "stop": "x", "pause": "x", "replace": "x", "degrade": "x",
                     "restart": "^", "resume": "^", "restore": "^"}


def _score_text(observer: RunObserver) -> str:
    """', A = 6.51 of 10 targets (65.1 %)': the paper's score, for a title."""
    c = observer.cmommt
    if not c.ticks or observer.world_kind != "cmommt":
        return ""
    n = observer.n_targets
    return f"\nA = {c.A:.2f} of {n} targets ({100 * c.observed_fraction:.1f} %) over {c.ticks} ticks"


def write_plots(out_dir: str | Path, observer: RunObserver) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plots = Path(out_dir) / "plots"
    plots.mkdir(parents=True, exist_ok=True)
    written: list[str] = []
    faults = observer.faults
    last = max(observer.last_tick, 0)

    # trajectories with fault marks
    fig, ax = plt.subplots(figsize=(7, 7))
    radius = (getattr(observer.scenario, "world", {}) or {}).get("arena_radius")
    if radius:
        ax.add_patch(plt.Circle((0, 0), radius, fill=False, color="grey", lw=0.8))
    for j, ser in enumerate(observer.target_paths):
        if ser.rows:
            ax.plot([r[1] for r in ser.rows], [r[2] for r in ser.rows], color="tab:red", lw=0.5, alpha=0.5,
                    label="targets" if j == 0 else None)
    cmap = plt.get_cmap("tab10")
    for i, (rid, ser) in enumerate(sorted(observer.trajectories.items())):
        if not ser.rows:
            continue
        ax.plot([r[1] for r in ser.rows], [r[2] for r in ser.rows], color=cmap(i % 10), lw=0.9, label=rid)
        ax.plot(ser.rows[0][1], ser.rows[0][2], "o", color=cmap(i % 10), ms=4)
        by_tick = {r[0]: r for r in ser.rows}
        for f in faults:
            if f.get("target") == rid and f.get("kind") in _TRAJECTORY_MARKS:
                near = min(by_tick, key=lambda t: abs(t - int(f.get("tick", 0))))
                ax.plot(by_tick[near][1], by_tick[near][2], _TRAJECTORY_MARKS[f["kind"]], color="black", ms=8, mew=2,
                        fillstyle="none")
                ax.annotate(f"{f['kind']}@{f.get('tick')}", (by_tick[near][1], by_tick[near][2]), fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("x (arena units)")
    ax.set_ylabel("y (arena units)")
    ax.set_title(f"{observer.name}: trajectories (o = start, x = fault, ^ = back: restart, resume, restore)"
                 f"{_score_text(observer)}", fontsize=9)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)  # beside the arena, not on it
    p = plots / "trajectories.png"
    fig.savefig(p, dpi=90, bbox_inches="tight")
    plt.close(fig)
    written.append(str(p))

    # observed fraction over time, fault windows shaded
    s = observer.cmommt.series()
    fig, ax = plt.subplots(figsize=(9, 3.5))
    if s["tick"]:
        ax.plot(s["tick"], s["fraction"], lw=0.8, label="observed fraction")
        running, total = [], 0.0
        for k, v in enumerate(s["fraction"]):
            total += v
            running.append(total / (k + 1))
        ax.plot(s["tick"], running, lw=1.5, color="black", label="running mean (A/n)")
    for k, (a, b, label) in enumerate(fault_windows(faults, last)):
        ax.axvspan(a, max(b, a + 0.5), color=f"C{(k % 8) + 1}", alpha=0.2, label=label)
    for f in faults:
        if f.get("kind") not in _WINDOW_OPENERS and f.get("undoes") is None:
            ax.axvline(int(f.get("tick", 0)), color="grey", ls=":", lw=1)
    for g in observer.gaps:
        ax.axvspan(g.get("after_tick", 0), g.get("resumed_tick") or g.get("after_tick", 0) + 1, color="black", alpha=0.3,
                   label="monitor gap")
    ax.set_ylim(0, 1.05)
    tick_s = getattr(observer.scenario, "tick_seconds", None)
    ax.set_xlabel(f"tick ({tick_s:g} s of run clock each)" if tick_s else "tick")
    ax.set_ylabel("fraction of targets\nobserved (0..1)")
    ax.set_title(f"{observer.name}: observed fraction{_score_text(observer)}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    p = plots / "observed_fraction.png"
    fig.tight_layout()
    fig.savefig(p, dpi=90, bbox_inches="tight")
    plt.close(fig)
    written.append(str(p))

    # motivation levels per robot and behaviour set (paper Figs. 21, 23)
    p = plot_motivation(observer, plots / "motivation.png", per_robot=len(observer.robots) > PER_ROBOT_PANELS_FROM)
    if p:
        written.append(p)

    if observer.box is not None:
        bs = observer.box.series()
        if bs["tick"]:
            fig, ax = plt.subplots(figsize=(9, 3))
            ax.plot(bs["tick"], bs["progress"], label="progress")
            ax.plot(bs["tick"], bs["misalignment"], label="misalignment")
            for k, (a, b, label) in enumerate(fault_windows(faults, last)):
                ax.axvspan(a, max(b, a + 0.5), color=f"C{(k % 8) + 2}", alpha=0.2, label=label)
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
            ax.set_xlabel("tick")
            ax.set_ylabel("distance (arena units)")
            ax.set_title(f"{observer.name}: box progress and misalignment", fontsize=9)
            p = plots / "box.png"
            fig.tight_layout()
            fig.savefig(p, dpi=90, bbox_inches="tight")
            plt.close(fig)
            written.append(str(p))
    return written


PER_ROBOT_PANELS_FROM = 3  # beyond this many robots, one motivation panel per robot rather than per set


def plot_motivation(observer: RunObserver, path: str | Path, title: str = "", only: list[str] | None = None,
                    dpi: int = 90, clip: float = 0.0, per_robot: bool = False) -> str:
    """The motivation levels of the seed's Figures 21 and 23: one panel per robot and behaviour set,
    the threshold dashed, the robot's faults marked, no line drawn across a silence or a death.
    ``only``: these robots (default all). ``clip`` > 0 draws each panel from 0 to clip x threshold
    (the seed's figures show 0..theta; an active set's level keeps rising past it). ``per_robot``:
    one panel per robot instead, a line per behaviour set (the same colour in every panel, a
    legend beside the panels) and one y scale shared by all, so that ten robots stay readable
    and comparable. Returns the path written ("" when nothing to plot)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    faults = observer.faults
    robots = [(rid, r) for rid, r in sorted(observer.robots.items()) if r.motivation.rows
              and (only is None or rid in only)]
    if not robots:
        return ""
    tick_s = float(getattr(observer.scenario, "tick_seconds", 0.0) or 0.0)
    sets_of = {rid: sorted({b for row in r.motivation.rows for b in row[2]}) for rid, r in robots}
    all_sets = sorted({b for sets in sets_of.values() for b in sets})
    if per_robot:
        panels = [(rid, r, sets_of[rid]) for rid, r in robots]
    else:
        panels = [(rid, r, [b]) for rid, r in robots for b in sets_of[rid]]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.1 * len(panels) + 0.8), sharex=True, sharey=per_robot,
                             squeeze=False)
    lines = [(k, ax, rid, r, b) for k, (ax, (rid, r, sets)) in enumerate(zip(axes[:, 0], panels)) for b in sets]
    labelled: set = set()
    for k, ax, rid, r, b in lines:
        pts = [(row[1], row[2][b]) for row in r.motivation.rows if b in row[2]]
        spacing = sorted(q2[0] - q1[0] for q1, q2 in zip(pts, pts[1:]))
        silence = 3 * spacing[len(spacing) // 2] if spacing else float("inf")
        xs, ys = [], []
        dead = [(a * tick_s, b2 * tick_s) for a, b2 in dead_windows(observer.trajectories[rid].rows)] \
            if tick_s and rid in observer.trajectories else []  # from the truth, in run-clock seconds
        for i, (x, y) in enumerate(pts):
            if i and (x - pts[i - 1][0] > silence or any(pts[i - 1][0] < b2 and x >= a for a, b2 in dead)):
                xs.append(float("nan"))
                ys.append(float("nan"))
            xs.append(x)
            ys.append(y)
        if per_robot:
            ax.plot(xs, ys, lw=1, color=f"C{all_sets.index(b) % 10}", label=None if b in labelled else b)
            labelled.add(b)
        else:
            ax.plot(xs, ys, lw=1, color=f"C{k % 10}")
        ax.axhline(r.threshold, color="black", ls="--", lw=0.8)
        if clip > 0:
            ax.set_ylim(0, clip * r.threshold)
        for f in faults:
            if tick_s and f.get("target") == rid:
                ax.axvline(int(f.get("tick", 0)) * tick_s, color="red", ls=":", lw=1.2)
                ax.annotate(f["kind"] + (f" {f['params']['body']}" if (f.get("params") or {}).get("body") else ""),
                            (int(f.get("tick", 0)) * tick_s, r.threshold), fontsize=6, color="red",
                            xytext=(2, 2), textcoords="offset points")
        for a, b2 in dead:
            ax.axvspan(a, b2, color="grey", alpha=0.25, lw=0)
        ax.set_ylabel(rid if per_robot else f"{rid}\n{b}", rotation=0, ha="right", va="center", fontsize=7)
    if per_robot:
        fig.supylabel("motivation level (activation at the dashed threshold)", fontsize=8)
        axes[0, 0].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0,
                          title="behaviour set", title_fontsize=7)
    axes[-1, 0].set_xlabel("run-clock seconds")
    fig.suptitle(title or ("motivation per robot" + ("" if per_robot else " and behaviour set")
                           + " (dashed: threshold; red: faults of that robot; grey: dead)"), fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.97))  # room for the title above the first panel
    fig.savefig(path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return str(path)


def write_report_and_plots(out_dir: str | Path, observer: RunObserver, report: dict[str, Any], plots: bool = True) -> dict:
    """report.json (atomically: a crash mid-write never leaves half a report) and the plots."""
    import json
    import os

    from swarm_bus.disk import is_disk_full, write_atomic

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    full = None
    if plots:
        try:
            report["plots"] = [os.path.relpath(p, out) for p in write_plots(out, observer)]
        except Exception as e:  # a plot failure must not cost the report
            report["plots_error"] = f"{type(e).__name__}: {e}"
            full = e if is_disk_full(e) else None
    write_atomic(out / "report.json", json.dumps(report, indent=2, sort_keys=True, default=str))
    if full is not None:
        raise full  # a full disk is the run's problem (disk_full), not only the plots'
    return report
