"""Figure 3's verdict against what the seed leaves open: targets per sensing disc (arena radius) and n/m.

The seed's Figure 3 comes from earlier work whose arena is not given. Ours (deploy/scenarios/
cmommt-paper.toml: disc of radius 5000, sensing range 1000) puts n (1000/5000)^2 = 0.04 n targets
in a robot's sensing disc, 0.4 at n/m = 1, so A-CMOMMT's weights rarely have two targets to trade
off. This runs A-CMOMMT and Local seed by seed over arena radii and target counts, on tuning seeds
only, and reports the paired difference A-CMOMMT - Local per setting: where it is above 0 the seed's
"A-CMOMMT best for n/m > 1/2" holds against Local, where below it is reversed. Writes
bench/results/fig3_sensitivity.md, .json and .png.

    nice -n 5 .venv/bin/python bench/fig3_sensitivity.py [--seeds 20] [--workers 2]
        [--radii 2500,3500,5000,7000] [--targets 10,20] [--ticks 1000]

Seeds: tuning seeds 1000 to 1000+K-1 (K at most 100); no evaluation seed is used.

``--evaluate RADIUS`` then scores the radius chosen on those tuning seeds (the named scenario
deploy/scenarios/cmommt-dense.toml is radius 2500) on evaluation seeds 1-K (``--eval-seeds``,
default 100), beside the literal radius 5000 on the same seeds (Figure 3's own runs, read from
docs/figures/fig3_paired.json); writes bench/results/fig3_sensitivity_eval.md, .json and .png.

    nice -n 5 .venv/bin/python bench/fig3_sensitivity.py --evaluate 2500 [--eval-seeds 100] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from deploy import _figures as F  # noqa: E402
from deploy._stats import paired_difference  # noqa: E402

RESULTS = REPO / "bench" / "results"
LITERAL = REPO / "docs" / "figures" / "fig3_paired.json"  # Figure 3's A-CMOMMT and Local on seeds 1-100
LITERAL_RADIUS = 5000
SENSING = 1000.0  # cmommt-paper's sensing range: the radius of the disc "targets per disc" counts in


def ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def per_disc(n: int, radius: float) -> float:
    return n * (SENSING / radius) ** 2


def run(radii: list[int], targets: list[int], seeds: list[int], ticks: int, workers: int) -> list[dict]:
    from deploy._sweep import summarize

    grid, table = F._sweep({"controllers": F.FIG3_PAIR, "seeds": seeds, "ticks": ticks,
                            "overrides": {"world": {"target_motion": F.FIG3_MOTIONS, "targets": targets,
                                                    "arena_radius": [float(r) for r in radii]}}},
                           workers=workers, progress=lambda m: print(m, file=sys.stderr, flush=True),
                           label="fig3-sensitivity")
    val = {(e["world.target_motion"], e["world.targets"], float(e["world.arena_radius"]), e["controller"]):
           e["cmommt.observed_fraction"]["per_seed"] for e in summarize(grid, table)}
    out = []
    for motion in F.FIG3_MOTIONS:
        for n in targets:
            for r in radii:
                a, b = val[(motion, n, float(r), "a-cmommt")], val[(motion, n, float(r), "local")]
                d = paired_difference(list(a), list(b))
                out.append({"target_motion": motion, "targets": n, "n_over_m": n / F.FIG3_ROBOTS, "arena_radius": r,
                            "targets_per_disc": per_disc(n, r), "paired": d, "verdict": verdict_of(d)})
    return out


def verdict_of(d: dict) -> str:
    return "holds" if d["ci95"][0] > 0 else "reversed" if d["ci95"][1] < 0 else "undecided"


def literal_pairs(path: Path, seeds: list[int], targets: list[int]) -> dict:
    """(motion, n) -> (A-CMOMMT, Local) per-seed scores of Figure 3 itself on ``seeds``."""
    data = json.loads(path.read_text())
    where = [data["seeds"].index(s) for s in seeds]  # ValueError: the file lacks a seed
    out = {}
    for row in data["settings"]:
        if row["targets"] in targets:
            ps = row["per_seed"]
            out[(row["target_motion"], row["targets"])] = ([ps["a-cmommt"][i] for i in where],
                                                           [ps["local"][i] for i in where])
    return out


def evaluate(radius: int, targets: list[int], seeds: list[int], ticks: int, workers: int,
             literal: dict) -> list[dict]:
    """The chosen radius on evaluation seeds, each setting beside the literal radius on the same seeds."""
    rows = []
    for r in run([radius], targets, seeds, ticks, workers):
        a, b = literal[(r["target_motion"], r["targets"])]
        d = paired_difference(list(a), list(b))
        rows.append({**r, "literal": {"arena_radius": LITERAL_RADIUS, "targets_per_disc":
                                      per_disc(r["targets"], LITERAL_RADIUS), "paired": d, "verdict": verdict_of(d)}})
    return rows


def evaluation_markdown(rows: list[dict], radius: int, seeds: list[int], cmd: str) -> list[str]:
    md = [f"# Figure 3 on evaluation seeds: the named scenario cmommt-dense (radius {radius}) beside the literal one",
          "", f"Command: `{cmd}`.", "",
          f"Seeds: evaluation seeds {seeds[0]}-{seeds[-1]}. Radius {radius} was chosen beforehand on tuning seeds "
          "1000-1019 (fig3_sensitivity.md: the largest radius at which A-CMOMMT - Local holds in all four "
          "settings with n/m > 1/2); the literal radius 5000 is Figure 3's own runs on the same seeds "
          "(docs/figures/fig3_paired.json). Everything else as fig3_sensitivity.md; paired seed by seed, 95 % "
          "Student-t interval.", "",
          "| target motion | n/m | literal (radius 5000, 0.4 n/m targets per disc): A-CMOMMT - Local | verdict "
          f"| cmommt-dense (radius {radius}): A-CMOMMT - Local | A-CMOMMT ahead | verdict |",
          "|---|---|---|---|---|---|---|"]
    for r in rows:
        d, lit = r["paired"], r["literal"]["paired"]
        md.append(f"| {r['target_motion']} | {r['n_over_m']:g} | {lit['mean']:+.3f} [{lit['ci95'][0]:+.3f}, "
                  f"{lit['ci95'][1]:+.3f}] | {r['literal']['verdict']} | {d['mean']:+.3f} [{d['ci95'][0]:+.3f}, "
                  f"{d['ci95'][1]:+.3f}] | {d['wins']} of {d['seeds']} | {r['verdict']} |")
    return md


def plot_evaluation(path: Path, rows: list[dict], radius: int, seeds: list[int]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    names = [f"{r['target_motion']}, n/m = {r['n_over_m']:g}" for r in rows]
    for k, (label, key) in enumerate(((f"literal (radius {LITERAL_RADIUS})", "literal"),
                                      (f"cmommt-dense (radius {radius})", None))):
        ds = [r[key]["paired"] if key else r["paired"] for r in rows]
        x = [i + (k - 0.5) * 0.35 for i in range(len(rows))]
        ax.errorbar(x, [d["mean"] for d in ds], yerr=[[d["mean"] - d["ci95"][0] for d in ds],
                                                      [d["ci95"][1] - d["mean"] for d in ds]],
                    fmt="o", capsize=3, label=label)
    ax.axhline(0, color="grey", linewidth=0.8)
    ax.set_xticks(range(len(rows)), names)
    ax.set_ylabel("A-CMOMMT - Local, paired (95 % interval)")
    ax.set_title(f"Figure 3 on evaluation seeds {seeds[0]}-{seeds[-1]}: literal and dense arena", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main_evaluate(a: argparse.Namespace, targets: list[int], cmd: str) -> int:
    if not 3 <= a.eval_seeds <= 100:
        print(f"fig3_sensitivity: --eval-seeds {a.eval_seeds}: must be 3 to 100 (evaluation seeds 1-100)",
              file=sys.stderr)
        return 2
    seeds = list(range(1, a.eval_seeds + 1))
    try:
        literal = literal_pairs(Path(a.literal), seeds, targets)
    except (OSError, ValueError, KeyError) as e:
        print(f"fig3_sensitivity: --literal {a.literal}: cannot read the literal runs of seeds "
              f"{seeds[0]}-{seeds[-1]} ({type(e).__name__}: {e})", file=sys.stderr)
        return 2
    rows = evaluate(a.evaluate, targets, seeds, a.ticks, a.workers, literal)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fig3_sensitivity_eval.json").write_text(json.dumps(
        {"seeds": seeds, "ticks": a.ticks, "radius": a.evaluate, "rows": rows}, indent=1) + "\n")
    plot_evaluation(out / "fig3_sensitivity_eval.png", rows, a.evaluate, seeds)
    md = evaluation_markdown(rows, a.evaluate, seeds, cmd)
    (out / "fig3_sensitivity_eval.md").write_text("\n".join(md + ["", "![plot](fig3_sensitivity_eval.png)"]) + "\n")
    print("\n".join(md))
    return 0


def plot(path: Path, rows: list[dict], seeds: list[int], ticks: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(F.FIG3_MOTIONS), figsize=(10, 4), sharey=True)
    for ax, motion in zip(axes, F.FIG3_MOTIONS):
        for n in sorted({r["targets"] for r in rows}):
            mine = sorted((r for r in rows if r["target_motion"] == motion and r["targets"] == n),
                          key=lambda r: r["targets_per_disc"])
            x = [r["targets_per_disc"] for r in mine]
            y = [r["paired"]["mean"] for r in mine]
            err = [[r["paired"]["mean"] - r["paired"]["ci95"][0] for r in mine],
                   [r["paired"]["ci95"][1] - r["paired"]["mean"] for r in mine]]
            ax.errorbar(x, y, yerr=err, marker="o", capsize=3, label=f"n/m = {n / F.FIG3_ROBOTS:g}")
        ax.axhline(0, color="grey", linewidth=0.8)
        ax.axvline(per_disc(10, 5000), color="grey", linestyle=":", linewidth=0.8, label="Figure 3, n/m = 1")
        ax.set_xscale("log")
        # one tick per nominal density: 0.40 and 0.41 (n/m = 1 and 2) printed over each other
        where = sorted({round(r["targets_per_disc"], 1) for r in rows})
        ax.set_xticks(where, [f"{t:g}" for t in where])
        ax.minorticks_off()
        ax.set_xlabel("targets per sensing disc: n (1000 / arena radius)^2")
        ax.set_title(f"{motion} targets")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("A-CMOMMT - Local, paired (95 % interval)")
    fig.suptitle(f"Figure 3 sensitivity: tuning seeds {seeds[0]}-{seeds[-1]}, m = {F.FIG3_ROBOTS}, {ticks} ticks",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20, metavar="K", help="tuning seeds 1000 to 1000+K-1")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--radii", default="2500,3500,5000,7000")
    ap.add_argument("--targets", default="10,20")
    ap.add_argument("--ticks", type=int, default=1000)
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--evaluate", type=int, default=0, metavar="RADIUS",
                    help="score this radius (chosen on tuning seeds) on evaluation seeds beside the literal 5000")
    ap.add_argument("--eval-seeds", type=int, default=100, metavar="K", help="with --evaluate: seeds 1..K")
    ap.add_argument("--literal", default=str(LITERAL), help="with --evaluate: Figure 3's per-seed runs")
    a = ap.parse_args(argv)
    try:
        radii, targets = ints(a.radii), ints(a.targets)
    except ValueError:
        print(f"fig3_sensitivity: --radii {a.radii!r} / --targets {a.targets!r}: comma-separated whole numbers",
              file=sys.stderr)
        return 2
    if not 3 <= a.seeds <= 100:
        print(f"fig3_sensitivity: --seeds {a.seeds}: must be 3 to 100 (tuning seeds 1000-1099)", file=sys.stderr)
        return 2
    if not radii or not targets or min(radii) <= 0 or min(targets) <= 0 or a.ticks < 1 or a.evaluate < 0:
        print("fig3_sensitivity: radii, targets and ticks must be positive", file=sys.stderr)
        return 2
    cmd = " ".join(["nice -n 5 .venv/bin/python bench/fig3_sensitivity.py", *(argv if argv is not None else sys.argv[1:])])
    if a.evaluate:
        return main_evaluate(a, targets, cmd)
    seeds = list(range(1000, 1000 + a.seeds))
    rows = run(radii, targets, seeds, a.ticks, a.workers)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "fig3_sensitivity.json").write_text(json.dumps({"seeds": seeds, "ticks": a.ticks, "rows": rows},
                                                          indent=1) + "\n")
    plot(out / "fig3_sensitivity.png", rows, seeds, a.ticks)
    md = ["# Figure 3: A-CMOMMT - Local against targets per sensing disc", "",
          f"Command: `{cmd}`.", "",
          f"Seeds: tuning seeds {seeds[0]}-{seeds[-1]} (no evaluation seed). m = {F.FIG3_ROBOTS} robots, "
          f"{a.ticks} ticks, sensing range {SENSING:g}, everything else deploy/scenarios/cmommt-paper.toml; "
          "A-CMOMMT and Local with their defaults. Paired seed by seed, 95 % Student-t interval. "
          "Verdict of the seed's \"A-CMOMMT best for n/m > 1/2\" against Local: holds (interval above 0), "
          "reversed (below 0), undecided (contains 0). Figure 3 itself is radius 5000.", "",
          "| target motion | n/m | arena radius | targets per disc | A-CMOMMT - Local | A-CMOMMT ahead | verdict |",
          "|---|---|---|---|---|---|---|"]
    for r in rows:
        d = r["paired"]
        md.append(f"| {r['target_motion']} | {r['n_over_m']:g} | {r['arena_radius']} | {r['targets_per_disc']:.2f} | "
                  f"{d['mean']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] | {d['wins']} of {d['seeds']} | "
                  f"{r['verdict']} |")
    (out / "fig3_sensitivity.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
