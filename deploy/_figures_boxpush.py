"""The seed's Figures 21 and 23 (section 3.1.4): motivation traces of the box-pushing experiments.

``make_fig21`` / ``make_fig23`` follow the shared ``swarm figures`` interface: each runs its
experiment's learning twin in-process (deploy.sim, the same cores and delivery rule as
``swarm up``; tests/boxpush checks that both give the same pushes), plots the motivation the
robots broadcast with the monitor's own plotter (monitor._plots.plot_motivation, the run folder's
motivation.png), and writes a table of what the seed reports beside our values, with the
ablation twin's (teammates' task times not learned) for contrast.

Seeds: in the adaptive phase the box-pushing robots and world draw no random number, so every
seed gives the same run; the full figure checks that on evaluation seeds 1-3 and reports seed 1.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

REPO = Path(__file__).resolve().parents[1]
SCEN = REPO / "deploy" / "scenarios"


def _say(progress: Callable[[str], None] | None, text: str) -> None:
    if progress is not None:
        progress(text)


def _simulate(name: str, seed: int = 1, **overrides):
    import swarm_bus
    from deploy.sim import simulate

    s = swarm_bus.load_scenario(SCEN / f"{name}.toml")
    if overrides:
        s = s.with_overrides(**overrides)
    return s, simulate(s, seed=seed)


def _observer(s, run):
    from monitor.report import build_report

    out: list = []
    build_report(s, run.truths, [a for acts in run.activities for a in acts], run.faults, seed=run.seed,
                 mode=s.mode, observer_out=out)
    return out[0]


def _checks():
    """tests/boxpush/boxpush_checks.py: the figures' numbers are the experiments' own measures."""
    here = str(REPO / "tests" / "boxpush")
    if here not in sys.path:
        sys.path.insert(0, here)
    import boxpush_checks

    return boxpush_checks


def _same_on_seeds(name: str, seeds, progress) -> bool:
    first = None
    for seed in seeds:
        _say(progress, f"{name}: seed {seed}")
        _, run = _simulate(name, seed)
        if first is None:
            first = run.score["pushes"]
        elif run.score["pushes"] != first:
            return False
    return True


def _write_md(path: Path, title: str, quick: bool, number: int, rows: list[tuple[str, str, str, str]],
              notes: list[str], seeds: str) -> None:
    cmd = f"swarm figures {number}" + (" --quick" if quick else "")
    lines = (["**quick** (a small version: seed 1 only)", ""] if quick else []) + [f"# {title}", ""]
    lines += ["| measure | ours (learning twin) | ours (ablation twin) | paper |", "|---|---|---|---|"]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    lines += ["", f"Command: `{cmd}`", "", f"Seeds: {seeds}", "", *notes, ""]
    path.write_text("\n".join(lines))


def make_fig21(out: Path, *, quick: bool = False, workers: int = 1,
               progress: Callable[[str], None] | None = None) -> None:
    """Writes out / "fig21.png" and out / "fig21.md" (Experiment 1, robot failure)."""
    from monitor import plot_motivation

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chk = _checks()
    _say(progress, "fig21: boxpush-failure (learning twin)")
    s, run = _simulate("boxpush-failure")
    acts = chk.sim_broadcasts(run)
    fig = chk.check_experiment_1(s, acts, run.score)
    _say(progress, "fig21: boxpush-failure-nolearning at two delta_slow settings")
    ablation, misaligned = {}, {}
    for initial in (4.0, 6.0):
        sa, ra = _simulate("boxpush-failure-nolearning", **{"alliance.initial_task_time": initial})
        ablation[initial] = chk.check_experiment_1(sa, chk.sim_broadcasts(ra), ra.score, with_return=False)
        misaligned[initial] = ra.score["ticks_over_misalignment_limit"]
    seeds = "evaluation seed 1 (the adaptive phase draws no random number)"
    if not quick:
        same = _same_on_seeds("boxpush-failure", (1, 2, 3), progress)
        seeds += "; seeds 1-3 give the same pushes" if same else "; WARNING: seeds 1-3 differ"
    plot_motivation(_observer(s, run), out / "fig21.png",
                    title="Fig. 21 (ours): Experiment 1, GREEN killed during a push at 93.5 s and restarted at 193.5 s "
                          "(dashed: threshold)", dpi=110)
    a4, a6 = ablation[4.0], ablation[6.0]
    rows = [
        ("delta_slow(BLUE, GREEN) for push_left", f"{fig['delta_slow']:.3f}/s (theta / learned 4.0 s)",
         f"{a4['delta_slow']:.3f}/s; {a6['delta_slow']:.3f}/s (initial_task_time 4; 6)", "-"),
        ("BLUE's pause: heard GREEN start -> activates push_left", f"{fig['pause_after_heard']:.1f} s",
         f"{a4['pause_after_heard']:.1f} s; {a6['pause_after_heard']:.1f} s", "a brief pause, \"dependent upon delta_slow\""),
        ("expected pause from delta_slow (theta/delta_slow, in ticks)",
         f"{fig['expected_activation'] - fig['heard_green_start']:.1f} s",
         f"{a4['expected_activation'] - a4['heard_green_start']:.1f} s; {a6['expected_activation'] - a6['heard_green_start']:.1f} s", "-"),
        ("BLUE's pushes while GREEN is dead (both ends)", str(fig["pushes_alone"]), f"{a4['pushes_alone']}; {a6['pushes_alone']}",
         "both ends, back and forth"),
        ("GREEN back: BLUE pushes one end again after (s)", f"{max(0.0, fig['return_after_restart']):.1f}", "- (not checked)",
         "\"now just pushing one side\""),
        ("alternating pushes after the return", str(fig["alternating_pushes_after"]), "-", "-"),
        ("ticks over the misalignment limit", str(run.score["ticks_over_misalignment_limit"]),
         f"{misaligned[4.0]}; {misaligned[6.0]}", "-"),
    ]
    notes = [
        "Match: BLUE takes over GREEN's end after a pause set by delta_slow(BLUE, GREEN) = theta / task_time(GREEN, push_left);",
        "the pause follows delta_slow (4 s at 0.25/s, 6 s at 1/6 s), pushes both ends alone, and returns to its end when GREEN is back.",
        "Differ: the pause depends on delta_slow only because GREEN dies during a push BLUE heard it start; killed while idle, BLUE",
        "waits tau for GREEN to leave robots_present instead. Our traces are sampled from the 1/3 Hz broadcasts, not every step;",
        "a restarted GREEN has learned nothing and needs its boredom (16 s) to push first.",
    ]
    _write_md(out / "fig21.md", "Figure 21: motivation levels during Experiment 1 (robot failure)", quick, 21, rows, notes, seeds)


def make_fig23(out: Path, *, quick: bool = False, workers: int = 1,
               progress: Callable[[str], None] | None = None) -> None:
    """Writes out / "fig23.png" and out / "fig23.md" (Experiment 2, increased heterogeneity)."""
    from monitor import plot_motivation

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chk = _checks()
    _say(progress, "fig23: boxpush-heterogeneity (learning twin)")
    s, run = _simulate("boxpush-heterogeneity")
    fig = chk.check_experiment_2(s, chk.sim_broadcasts(run), run.score, chk.sim_truths(run))
    _say(progress, "fig23: boxpush-heterogeneity-nolearning (ablation twin)")
    sa, ra = _simulate("boxpush-heterogeneity-nolearning")
    abl = chk.check_experiment_2_ablation(sa, chk.sim_broadcasts(ra), ra.score, chk.sim_truths(ra))
    seeds = "evaluation seed 1 (the adaptive phase draws no random number)"
    if not quick:
        same = _same_on_seeds("boxpush-heterogeneity", (1, 2, 3), progress)
        seeds += "; seeds 1-3 give the same pushes" if same else "; WARNING: seeds 1-3 differ"
    plot_motivation(_observer(s, run), out / "fig23.png",
                    title="Fig. 23 (ours): Experiment 2, GREEN killed at 80 s, GENGHIS joins at 85 s, BLUE killed at 200 s "
                          "(dashed: threshold)", dpi=110)
    rows = [
        ("delta_slow(BLUE, GREEN) / delta_slow(BLUE, GENGHIS)", f"{fig['delta_slow_green']:.3f} / {fig['delta_slow_genghis']:.3f} per s",
         f"{1 / sa.alliance['initial_task_time']:.3f} / {1 / sa.alliance['initial_task_time']:.3f} per s", "they \"differ somewhat\""),
        ("BLUE's push rate with GREEN -> with GENGHIS", f"{fig['blue_push_rate_with_green']:.4f} -> {fig['blue_push_rate_with_genghis']:.4f} /s",
         f"{abl['blue_push_rate_with_green']:.4f} -> {abl['blue_push_rate_with_genghis']:.4f} /s", "\"much less frequently\""),
        ("BLUE takes over GENGHIS's end while GENGHIS pushes", str(fig["blue_takeovers_while_genghis_pushes"]),
         str(abl["blue_takeovers_while_genghis_pushes"]), "0 (\"prevents BLUE from taking over\")"),
        ("BLUE's pushes on GENGHIS's end", str(fig["blue_left_pushes_with_genghis"]), str(abl["blue_left_pushes_with_genghis"]), "-"),
        ("GENGHIS's pushes (80-200 s)", str(fig["genghis_pushes"]), str(abl["genghis_pushes"]), "-"),
        ("ticks over the misalignment limit / max misalignment", f"{fig['ticks_over_misalignment_limit']} / {fig['max_misalignment']:.1f}",
         f"{abl['ticks_over_misalignment_limit']} / {abl['max_misalignment']:.1f}", "\"more or less aligned\""),
        ("GENGHIS goes home after BLUE falls silent (s)", f"{fig['go_home_after_blue_silent']:.1f}", "-", "goes home"),
    ]
    notes = [
        "Match: BLUE learns GENGHIS's 10 s push, so delta_slow toward GENGHIS (0.1/s) is below delta_slow toward GREEN (0.25/s);",
        "its push_left motivation stays under theta until GENGHIS announces completion, BLUE never takes over GENGHIS's end,",
        "pushes less often, and GENGHIS goes home once BLUE is gone. Without learned teammates' times (ablation) BLUE sets off",
        "for GENGHIS's end during every GENGHIS push. Differ: the box stays aligned in both twins, because in our physics a",
        "GENGHIS push moves the box as far as an R-2's and the feedback alternates the ends; the seed's misalignment is not modelled.",
    ]
    _write_md(out / "fig23.md", "Figure 23: motivation levels during Experiment 2 (increased heterogeneity)", quick, 23, rows, notes, seeds)
