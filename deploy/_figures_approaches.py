"""Figure 14: the learned CMOMMT approaches (lazy Q, VQQL) beside the hand-made ones, on the
evaluation seeds, each approach's training seeds named; `swarm figures 14` (deploy._figures)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ._figures import (BASE_SCENARIO, EVALUATION_SEEDS, TITLES, Progress, _fmt, _header, _seeds_line, command,
                       _sweep)


# --- Figure 14 -----------------------------------------------------------------
@dataclass(frozen=True)
class Approach:
    label: str
    controller: str
    params: tuple = ()  # (name, value) pairs
    paper: str = "-"
    note: str = ""


FIG14_APPROACHES = [
    Approach("a-cmommt", "a-cmommt", paper="71 %", note="the best human-generated solution"),
    Approach("local", "local", note="Figure 3's unweighted force vectors"),
    Approach("local-blind", "local-blind", note="Figure 5's robot-unaware policy; the seed: below lazy Q"),
    Approach("random", "random", note="the seed: lowest"),
    Approach("fixed", "fixed"),
    Approach("lazyq", "lazyq", paper="50 %", note="pessimistic lazy Q-learning, shipped memory"),
    Approach("vqql-2attr-16", "vqql", (("attributes", 2),), paper="59 %", note="VQQL exp. 1, shipped policy"),
    Approach("vqql-6attr-2048", "vqql", (("attributes", 6),), paper="64-65 %",
             note="VQQL exp. 2, shipped policy (the seed: 64 % in the text, about 65 % in Figure 14)"),
]


def approach_available(a: Approach) -> str | None:
    """None when the approach can run in this tree, else why not (a controller or policy not there yet)."""
    import copy

    from swarm_bus import ScenarioError, parse_scenario

    from . import _scenarios
    from ._sweep import ControllerChoice, apply_controller

    raw = copy.deepcopy(_scenarios.resolve(BASE_SCENARIO).raw)
    apply_controller(raw, ControllerChoice(a.label, a.controller, dict(a.params)))
    try:
        parse_scenario(raw, BASE_SCENARIO)
        from robot_agent.controllers import make_controller

        make_controller(a.controller, dict(a.params), "")
    except (ScenarioError, ValueError, OSError, KeyError) as e:
        return f"{type(e).__name__}: {e}"
    except Exception as e:  # noqa: BLE001 - e.g. a policy file of an older format: that row only
        return f"{type(e).__name__}: {e}"
    return None


def make_fig14(out: Path, *, quick: bool = False, workers: int = 1, progress: Progress | None = None,
               seeds: list[int] | None = None) -> None:
    """The seed's Figure 14: every approach on the same scenario and seeds, the seed's numbers beside.

    seeds: the evaluation seeds (default 1-30; quick 1-3)."""
    seeds = list(seeds) if seeds else [1, 2, 3] if quick else EVALUATION_SEEDS
    ticks = 200 if quick else 1000
    missing = {a.label: approach_available(a) for a in FIG14_APPROACHES}
    runnable = [a for a in FIG14_APPROACHES if missing[a.label] is None]
    for a in FIG14_APPROACHES:
        if missing[a.label] and progress:
            progress(f"{a.label}: not available ({missing[a.label]})")
    controllers = [{"label": a.label, "controller": a.controller, "params": dict(a.params)} for a in runnable]
    grid, table = _sweep({"controllers": controllers, "seeds": seeds, "ticks": ticks}, workers=workers,
                         progress=progress, label="fig14-quick" if quick else "fig14")
    from ._sweep import summarize

    res = {e["controller"]: e.get("cmommt.observed_fraction") for e in summarize(grid, table)}
    _write_fig14_per_seed(out / "fig14.json", seeds, res)
    _plot_fig14(out / "fig14.png", res, quick, len(seeds), ticks)
    lines = ["# Figure 14: " + TITLES[14], ""] + _header(14, quick, seeds)
    lines += [
        f"Mean fraction of targets observed by at least one robot (the seed's A / n) with its 95 % interval "
        f"(Student t over seeds): 10 robots, 10 randomly moving targets, {ticks} ticks, the fixed "
        "parameters of docs/parameters.md (`deploy/scenarios/cmommt-paper.toml`). Controllers by name with their "
        "default parameters; "
        "the learned ones with their shipped policies (`robot_agent/learning/policies/`).", "",
        "| approach | controller | ours | paper | what it is |", "|---|---|---|---|---|",
    ]
    for a in FIG14_APPROACHES:
        params = "".join(f", {k} = {v}" for k, v in a.params)
        ours = "not available" if missing[a.label] else _fmt(res.get(a.label))
        lines.append(f"| {a.label} | `{a.controller}`{params} | {ours} | {a.paper} | {a.note} |")
    lines += ["", "The seed's numbers are from its text (section 2.4: lazy Q about 50 %, VQQL 59 % with 16 "
              "states and 64 % with 2048, A-CMOMMT 71 %); \"-\" where it gives none.", "",
              f"Command: `{command(14, quick, seeds)}` (runs through the sweep engine, `deploy/_sweep.py`).", "",
              f"Seeds: {_seeds_line(seeds)}. " + _training_seeds(runnable), ""]
    not_avail = [f"`{k}` ({v})" for k, v in missing.items() if v]
    if not_avail:
        lines += ["Not available in this tree: " + "; ".join(not_avail) + ".", ""]
    lines += ["Where we match the seed and where not:", ""] + _fig14_notes(res)
    lines += _fig14_paired(res)
    (out / "fig14.md").write_text("\n".join(lines) + "\n")


# the seed's order of its four, pair by pair, and its "Random lowest" against lazy Q
FIG14_PAIRS = [("a-cmommt", "vqql-6attr-2048"), ("vqql-6attr-2048", "vqql-2attr-16"), ("vqql-2attr-16", "lazyq"),
               ("lazyq", "random")]


def _fig14_paired(res: dict) -> list[str]:
    """First minus second seed by seed (every approach runs on the same seeds and starts): what decides
    an order where the two intervals overlap (deploy/_claims.py reads this table)."""
    from ._stats import paired_difference

    rows = []
    for first, second in FIG14_PAIRS:
        a, b = res.get(first), res.get(second)
        if not a or not b or len(a["per_seed"]) != len(b["per_seed"]) or len(a["per_seed"]) < 3:
            continue
        d = paired_difference(list(a["per_seed"]), list(b["per_seed"]))
        rows.append(f"| {first} - {second} | {d['mean']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] "
                    f"| {d['wins']} of {d['seeds']} |")
    if not rows:
        return []
    return ["", "Paired seed by seed (mean difference, its 95 % interval, seeds on which the first is ahead):", "",
            "| pair | difference | first ahead |", "|---|---|---|", *rows]


def _write_fig14_per_seed(path: Path, seeds: list[int], res: dict) -> None:
    """Every run's observed fraction by approach, in seed order (any other paired difference can be
    formed from the committed files)."""
    import json

    data = {"seeds": list(seeds), "score": "cmommt.observed_fraction",
            "per_seed": {k: [round(x, 6) for x in v["per_seed"]] for k, v in sorted(res.items()) if v}}
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def _training_seeds(approaches: list[Approach]) -> str:
    """What the shipped policies' own headers say they were trained on (the policy file is the record)."""
    parts = []
    for a in approaches:
        if a.controller not in ("lazyq", "vqql"):
            continue
        try:
            from robot_agent.learning import read_header, resolve_policy_path

            params = dict(a.params)
            path = resolve_policy_path(a.controller, None, params.get("attributes"))
            header = read_header(path)  # the whole header: method, params, seed, training world
            seeds = {k: v for k, v in header.items() if "seed" in k}
            parts.append(f"{a.label} (`{path.name}`): " + (", ".join(f"{k} {v}" for k, v in sorted(seeds.items()))
                                                          or "no seed in its header"))
        except Exception as e:  # noqa: BLE001 - an older or newer policy format: say so, do not fail the figure
            parts.append(f"{a.label}: header not readable ({type(e).__name__})")
    if not parts:
        return ""
    return "Training seeds of the learned policies, from their files' headers: " + "; ".join(parts) + "."


def _fig14_notes(res: dict) -> list[str]:
    def m(label):
        s = res.get(label)
        return s["mean"] if s else None

    notes = []
    order = sorted((k for k in res if m(k) is not None), key=lambda k: -m(k))
    notes.append("- Order here: " + " > ".join(f"{k} ({m(k):.3f})" for k in order) + ".")
    paper_order = ["a-cmommt", "vqql-6attr-2048", "vqql-2attr-16", "lazyq"]
    ours = [k for k in order if k in paper_order]
    notes.append(f"- The seed's order of the four it gives numbers for is {' > '.join(paper_order)}; ours is "
                 f"{' > '.join(ours)}{' (the same)' if ours == paper_order else ''}.")
    if m("lazyq") is not None and m("local-blind") is not None:
        verdict = "above" if m("lazyq") > m("local-blind") else "not above"
        notes.append(f"- Lazy Q is {verdict} the robot-unaware Local ({m('lazyq'):.3f} vs {m('local-blind'):.3f}); "
                     "the seed's Figure 5 puts it above.")
    low = min((k for k in order), key=lambda k: m(k)) if order else None
    if low:
        notes.append(f"- Lowest: {low} (the seed: Random lowest).")
    return notes


def _plot_fig14(path: Path, res: dict, quick: bool, n_seeds: int, ticks: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [a.label for a in FIG14_APPROACHES]
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ys = range(len(labels))
    for y, a in zip(ys, FIG14_APPROACHES):
        s = res.get(a.label)
        if s:
            lo, hi = s["ci95"] or (s["mean"], s["mean"])
            ax.barh(y, s["mean"], xerr=[[s["mean"] - lo], [hi - s["mean"]]], color="tab:blue",
                    capsize=3, label="ours (95 % interval)" if y == 0 else None)
        else:
            ax.text(0.01, y, "not available", va="center", color="grey")
        if a.paper != "-":
            v = float(a.paper.split()[0].split("-")[-1]) / 100
            ax.plot([v], [y], "D", color="tab:red", label="paper" if a.label == "a-cmommt" else None)
    ax.set_yticks(list(ys), labels)
    ax.invert_yaxis()
    ax.set_xlim(0, 1)
    ax.set_xlabel("observed fraction (A / n)")
    ax.grid(axis="x", alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(f"Figure 14{' (quick)' if quick else ''}: 10 robots, 10 random targets, {n_seeds} seeds, "
                 f"{ticks} ticks")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
