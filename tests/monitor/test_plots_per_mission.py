"""Every plot of every shipped scenario, drawn from its run in the in-process simulator (the
same brains and world physics as `swarm up`, the same RunObserver as the monitor): each
mission gets its own plots (a box-pushing run no CMOMMT plot), and in every one the axes are
labelled, the legend names each fault kind drawn, no panel is empty, no line leaves its axes,
no two fault labels overlap, one fault kind has one colour in every plot, and the ticks the
monitor did not record are a gap in the lines, not a straight line across."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import swarm_bus  # noqa: E402
from deploy.sim import simulate  # noqa: E402
from monitor._plots import write_plots  # noqa: E402
from monitor.report import build_report  # noqa: E402
from tests.helpers import REPO  # noqa: E402

# one run of each mission kind the shipped scenarios have, those with the most faults (and the
# box-pushing run of issue 30), rather than all eight: the same plots, in a third of the time
SHIPPED = ["boxpush-failure", "boxpush-heterogeneity", "cmommt-chaos"]
CMOMMT_PLOTS = ["motivation.png", "observed_fraction.png", "trajectories.png"]
BOX_PLOTS = ["box.png", "motivation.png"]


def test_the_runs_drawn_cover_every_kind_the_shipped_scenarios_have():
    kinds = {swarm_bus.load_scenario(p).world.get("kind", "cmommt")
             for p in (REPO / "deploy" / "scenarios").glob("*.toml")}
    assert kinds == {swarm_bus.load_scenario(REPO / "deploy" / "scenarios" / f"{n}.toml").world.get("kind", "cmommt")
                     for n in SHIPPED}


def observer_of(name: str, drop_ticks: range = range(0), extra_faults: list[dict] = ()):
    s = swarm_bus.load_scenario(REPO / "deploy" / "scenarios" / f"{name}.toml")
    run = simulate(s, seed=1)
    truths = [t for t in run.truths if t.tick not in drop_ticks]
    acts = [a for per_tick in run.activities for a in per_tick if a.tick not in drop_ticks]
    out: list = []
    build_report(s, truths, acts, list(run.faults) + list(extra_faults), seed=run.seed, mode=s.mode, observer_out=out)
    return s, out[0]


@pytest.fixture(scope="module")
def observers():
    return {name: observer_of(name) for name in SHIPPED}


@pytest.fixture(scope="module")
def drawn(observers):
    from monitor._plots import draw_plots

    figs = {name: draw_plots(obs) for name, (_, obs) in observers.items()}
    yield figs
    import matplotlib.pyplot as plt

    plt.close("all")


def figure_of(drawn_one):
    return getattr(drawn_one, "fig", drawn_one)


@pytest.mark.parametrize("name", SHIPPED)
def test_each_mission_writes_its_own_plots_and_no_other(name, tmp_path, observers):
    s, obs = observers[name]
    written = sorted(Path(p).name for p in write_plots(tmp_path, obs))
    kind = s.world.get("kind", "cmommt")
    assert written == (BOX_PLOTS if kind == "boxpush" else CMOMMT_PLOTS), written
    for p in written:
        assert (tmp_path / "plots" / p).stat().st_size > 10_000


def data_axes(fig):
    """The panels that show data (not the faults strip, a seconds axis or a twin)."""
    return [ax for ax in fig.axes if ax.get_ylabel() not in ("faults", "targets") and (ax.get_lines() or ax.collections)
            and type(ax).__name__ != "SecondaryAxis"]


def test_every_panel_is_labelled_has_data_and_nothing_leaves_its_axes(drawn):
    for name, figs in drawn.items():
        for plot, d in figs.items():
            fig = figure_of(d)
            axes = data_axes(fig)
            assert axes, (name, plot)
            assert any(ax.get_xlabel() for ax in axes), (name, plot, "no x label")
            for ax in axes:
                where = (name, plot, ax.get_ylabel())
                assert ax.get_ylabel(), where
                y0, y1 = ax.get_ylim()
                x0, x1 = ax.get_xlim()
                y0, y1 = sorted((y0, y1))
                points = 0
                for line in ax.get_lines():
                    xs, ys = line.get_xdata(), line.get_ydata()
                    if len(xs) < 2 or line.get_transform() != ax.transData:
                        continue  # a marker, or a reference line drawn in the axes' own coordinates
                    for x, y in zip(xs, ys):
                        if isinstance(y, float) and math.isnan(y):
                            continue
                        points += 1
                        assert y0 - 1e-9 <= y <= y1 + 1e-9 and x0 - 1e-9 <= x <= x1 + 1e-9, (where, x, y, (y0, y1))
                bars = [c for c in ax.collections if not (c.get_gid() or "").startswith("fault:") and len(c.get_paths())]
                assert points >= 2 or bars, (where, "an empty panel")
            if plot != "trajectories.png":  # the same time axis in every time plot
                assert axes[-1].get_xlabel() == "tick", (name, plot, axes[-1].get_xlabel())


def legend_texts(fig) -> set[str]:
    return {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()}


def fault_colours(fig) -> dict[str, set]:
    from matplotlib.colors import to_hex
    from matplotlib.lines import Line2D

    out: dict[str, set] = {}
    for a in fig.findobj(lambda a: (a.get_gid() or "").startswith("fault:")):
        c = a.get_color() if isinstance(a, Line2D) else a.get_facecolor()[0]
        out.setdefault(a.get_gid().split(":", 1)[1], set()).add(to_hex(c, keep_alpha=False))
    return out


def test_fault_kinds_are_in_the_legend_with_one_colour_everywhere_and_labels_apart(drawn):
    from matplotlib.text import Text

    every: dict[str, set] = {}
    for name, figs in drawn.items():
        for plot, d in figs.items():
            fig = figure_of(d)
            colours = fault_colours(fig)
            for kind, cs in colours.items():
                every.setdefault(kind, set()).update(cs)
            if plot != "trajectories.png":
                assert {f"fault: {k}" for k in colours} <= legend_texts(fig), (name, plot, legend_texts(fig))
            fig.canvas.draw()
            r = fig.canvas.get_renderer()
            # the text itself (an annotation's own extent takes in its leader line)
            boxes = [Text.get_window_extent(t, r) for t in fig.findobj(lambda a: a.get_gid() == "fault-label")]
            for i, a in enumerate(boxes):
                for b in boxes[i + 1:]:
                    assert not a.overlaps(b), (name, plot, "two fault labels overlap")
    assert every and all(len(cs) == 1 for cs in every.values()), every
    assert {"kill", "partition", "loss", "join"} <= set(every)


def test_a_monitor_gap_is_a_gap_and_a_world_kill_is_labelled():
    from monitor._plots import draw_plots

    _, obs = observer_of("cmommt-chaos", drop_ticks=range(700, 760),
                         extra_faults=[{"kind": "world-kill", "target": "world", "tick": 700, "ident": 99,
                                        "params": {"restart_after": 2.0}}])
    figs = draw_plots(obs)
    fig = figure_of(figs["observed_fraction.png"])
    (ax,) = data_axes(fig)
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "observed fraction")
    xs = list(line.get_xdata())
    k = next(i for i, x in enumerate(xs) if isinstance(x, float) and math.isnan(x))
    assert xs[k - 1] == 699 and xs[k + 1] == 760  # broken across the ticks not recorded
    assert "not recorded (monitor gap)" in legend_texts(fig)
    labels = [t.get_text() for t in fig.findobj(lambda a: a.get_gid() == "fault-label")]
    assert any("world-kill" in t for t in labels), labels
    import matplotlib.pyplot as plt

    plt.close("all")
