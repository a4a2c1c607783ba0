"""Plot helpers: the dead windows from the truth, the fault windows (closed by their undo, or by a
separately scheduled restart/heal), and the plots written from a small observed run."""

from monitor._plot_kit import dead_windows, fault_windows
from monitor._plots import write_plots
from monitor.report import RunObserver
from swarm_bus import Activity, Truth, parse_scenario


def test_dead_windows_from_truth_rows():
    rows = [(t, 0.0, 0.0, not (3 <= t < 6 or t >= 8)) for t in range(10)]
    assert dead_windows(rows) == [(3, 6), (8, 10)]
    assert dead_windows([(0, 0, 0, True)]) == [] and dead_windows([]) == []


def test_fault_windows_closed_by_undo_or_by_a_later_restart_or_heal():
    faults = [
        {"kind": "kill", "target": "r3", "tick": 300, "ident": 1},
        {"kind": "kill", "target": "r1", "tick": 350, "ident": 2},
        {"kind": "restart", "target": "r3", "tick": 600, "ident": 3},
        {"kind": "partition", "target": "", "tick": 400, "ident": 4},
        {"kind": "heal", "target": "fault4", "tick": 550, "ident": 5},
        {"kind": "pause", "target": "r2", "tick": 10, "ident": 6},
        {"kind": "resume", "target": "r2", "tick": 20, "ident": 1_000_006, "undoes": 6},
    ]
    assert fault_windows(faults, 999) == [(300, 600, "kill r3"), (350, 999, "kill r1"), (400, 550, "partition"),
                                          (10, 20, "pause r2")]


def test_plots_of_a_run_with_a_dead_window(tmp_path, monkeypatch):
    import math

    import matplotlib.axes

    lines = []
    real_plot = matplotlib.axes.Axes.plot

    def plot(self, *args, **kw):
        if len(args) >= 2 and isinstance(args[0], list) and len(args[0]) > 5:
            lines.append((self, list(args[0]), list(args[1])))
        return real_plot(self, *args, **kw)

    monkeypatch.setattr(matplotlib.axes.Axes, "plot", plot)
    scn = parse_scenario({"name": "p", "ticks": 40, "robots": [{"name": "r", "count": 2}]})
    obs = RunObserver(scn)
    obs.on_fault({"kind": "kill", "target": "r1", "tick": 10, "ident": 1})
    obs.on_fault({"kind": "restart", "target": "r1", "tick": 30, "ident": 2})
    for t in range(40):
        dead = 10 <= t < 30
        obs.on_truth(Truth(tick=t, time=t * 0.1, robot_ids=["r0", "r1"], poses=[[t, 0, 0], [0, t, 0]],
                           alive=[True, not dead], targets=[[0, 0]], observing=[[0], []]))
        for rid in ("r0", "r1"):
            if not (rid == "r1" and dead):
                obs.on_activity(Activity(robot=rid, tick=t, time=t * 0.1, task="track", robots_present=[],
                                         motivation={"track": 0.05 * t}))
    written = write_plots(tmp_path, obs)
    assert sorted(p.rsplit("/", 1)[-1] for p in written) == ["motivation.png", "observed_fraction.png", "trajectories.png"]
    # the motivation of r1 (its panel is labelled r1): no segment joins a point before the death to one after
    (xs,) = [xs for ax, xs, ys in lines if ax.get_ylabel().startswith("r1")]
    k = next(i for i, x in enumerate(xs) if isinstance(x, float) and math.isnan(x))
    assert max(x for x in xs[:k]) < 10 and min(x for x in xs[k + 1:]) >= 30  # ticks, as every time axis
