"""Figure 5's sensitivity to the choices the seed leaves open (issue 29).

Lazy Q (900-pair memory, the matcher's n = 8) against Random and the robot-unaware
Local (local-blind) on cmommt-paper, over three open choices:
  blind   what a robot with nothing in view does: "memory" (the literal reading,
          probe the memory anyway) or "wander" (move as exploration did);
  actions the forward speeds of the action set, every one with the 8 rotations:
          "0/0.5/1" (ours, literal: 24 actions), "0.5/1" (16: no standing still),
          "1" (8: rotation only, always full speed);
  pair    how many ticks one memory pair covers (pair_ticks): 1 (ours) or 5, the
          memory explored and the controller acting at that cadence.

Choosing happens on tuning seeds only (1000-1099): a mission on tuning seed 1000+i
uses a memory explored on tuning seed 1050+i. ``--evaluate SETTING`` then scores the
literal setting and SETTING on evaluation seeds 1-30 (memories explored on tuning
seeds 1050-1079), which nothing here was chosen on.

    nice -n 5 .venv/bin/python bench/fig5_sensitivity.py --seeds 1000-1009 --workers 2
    nice -n 5 .venv/bin/python bench/fig5_sensitivity.py --evaluate wander/0.5-1/pair1 --workers 2

Prints JSON; writes bench/results/fig5_sensitivity.{json,md,png} (``--evaluate``:
fig5_sensitivity_eval.{json,md,png}).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from deploy._figures_learning import Job, _map, run_jobs  # noqa: E402
from deploy._stats import interval, paired_difference  # noqa: E402

TUNING = range(1000, 1100)
MEMORY_SEED_OFFSET = 50  # mission seed 1000+i (or evaluation seed i+1) uses a memory explored on 1050+i
MEMORY_SIZE = 900
TICKS = 1000
SPEED_SETS = {"0-0.5-1": (0, 1, 2), "0.5-1": (1, 2), "1": (2,)}  # indices into LAZY_SPEEDS (0, 0.5, 1)
REFERENCES = ("random", "local-blind")
RESULTS = REPO / "bench" / "results"


class SeedError(ValueError):
    """Seeds that may not be used for what they were asked for."""


@dataclass(frozen=True)
class Setting:
    blind: str  # "memory" | "wander"
    speeds: str  # a key of SPEED_SETS
    pair_ticks: int

    @property
    def name(self) -> str:
        return f"{self.blind}/{self.speeds}/pair{self.pair_ticks}"

    @property
    def literal(self) -> bool:
        return self == LITERAL

    def params(self) -> dict:
        return {} if self.literal else {"blind": self.blind, "pair_ticks": self.pair_ticks}


LITERAL = Setting("memory", "0-0.5-1", 1)
SETTINGS = tuple(Setting(b, s, k) for b in ("memory", "wander") for s in SPEED_SETS for k in (1, 5))


def setting_named(name: str) -> Setting:
    for s in SETTINGS:
        if s.name == name:
            return s
    raise SeedError(f"unknown setting {name!r}; one of: {', '.join(s.name for s in SETTINGS)}")


def parse_seeds(text: str) -> list[int]:
    """"A-B" or "A,B,C" as tuning seeds; evaluation seeds (or any outside 1000-1099) are refused."""
    try:
        seeds = []
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            seeds += list(range(int(lo), int(hi or lo) + 1))
    except ValueError:
        raise SeedError(f"seeds {text!r}: expected A-B or A,B,C (whole numbers)") from None
    outside = [s for s in seeds if s not in TUNING]
    if not seeds or outside:
        raise SeedError(f"seeds {text!r}: settings are chosen on tuning seeds 1000-1099 only "
                        f"(got {outside[0] if outside else 'none'}); evaluation seeds are for --evaluate")
    return seeds


def verdict(diff: dict) -> str:
    """"holds" (lazy Q above the reference: the interval of the paired difference above 0),
    "does not hold" (below 0), or "undecided" (the interval covers 0)."""
    lo, hi = diff["ci95"]
    if lo > 0:
        return "holds"
    if hi < 0:
        return "does not hold"
    return "undecided"


def explore(args: tuple) -> str:
    """One memory for a setting: the seed's exploration run (one robot among 15-25 fixed targets,
    a new random action with probability 0.05 per tick), restricted to the setting's speeds, one pair
    per ``pair_ticks`` ticks (the rotation in the first tick, the speed held for all of them)."""
    from robot_agent.learning import train_lazyq
    from robot_agent.learning._policy import save_policy
    from robot_agent.learning._train import explore_run

    path, speeds, pair_ticks, seed = args
    if speeds == LITERAL.speeds and pair_ticks == 1:  # the literal memory: exactly the shipped trainer's
        train_lazyq(path, memory_size=MEMORY_SIZE, seed=seed, progress=None)
        return path
    change = 1.0 - (1.0 - 0.05) ** pair_ticks  # the same mean time between changes as the literal run
    m = explore_run(MEMORY_SIZE, np.random.default_rng(seed), change_probability=change,
                    speed_indices=SPEED_SETS[speeds], pair_ticks=pair_ticks)
    save_policy(path, "lazyq", {"neighbours": 8, "memory_size": m.size, "pair_ticks": pair_ticks,
                                "speeds": speeds}, seed=seed,
                situations=m.situations.astype(np.float32), actions=m.actions.astype(np.int16),
                followers=m.followers.astype(np.float32), utilities=m.utilities.astype(np.int8))
    return path


def measure(settings: list[Setting], seeds: list[int], memory_seeds: list[int], workers: int,
            say) -> dict:
    """Scores per setting and reference on ``seeds`` (paired: the same mission seeds)."""
    with tempfile.TemporaryDirectory() as tmp:
        kinds = sorted({(s.speeds, s.pair_ticks) for s in settings})
        train = [(str(Path(tmp) / f"{sp}-{k}-{m}.npz"), sp, k, m) for sp, k in kinds for m in memory_seeds]
        t0 = time.perf_counter()
        _map(explore, train, workers)
        say(f"fig5 sensitivity: {len(train)} memories explored in {time.perf_counter() - t0:.0f} s")
        path = {(sp, k, m): p for p, sp, k, m in train}
        # seed by seed, so a run cut short (its scores in SWARM_SCORE_CACHE) has whole pairs for fewer seeds
        rows = [(s.name, "lazyq", s.params(), s) for s in settings] + [(c, c, {}, None) for c in REFERENCES]
        jobs = [Job.of(controller, seed, params, path[(s.speeds, s.pair_ticks, m)] if s else "", TICKS)
                for seed, m in zip(seeds, memory_seeds) for _, controller, params, s in rows]
        scores = run_jobs(jobs, workers, say, "fig5 sensitivity: ")
    per_row = {name: scores[i::len(rows)] for i, (name, *_) in enumerate(rows)}
    return {"lazyq": {s.name: per_row[s.name] for s in settings}, "references": {c: per_row[c] for c in REFERENCES}}


def summarise(settings: list[Setting], measured: dict, seeds: list[int]) -> dict:
    rows = []
    refs = measured["references"]
    literal_verdict = None
    for s in settings:
        v = measured["lazyq"][s.name]
        m, lo, hi = interval(v)
        d = {c: paired_difference(v, refs[c]) for c in REFERENCES}
        rows.append({"setting": s.name, "blind": s.blind, "speeds": s.speeds, "pair_ticks": s.pair_ticks,
                     "literal": s.literal, "mean": m, "ci95": [lo, hi], "per_seed": v,
                     "minus_random": d["random"], "verdict_above_random": verdict(d["random"]),
                     "minus_local_blind": d["local-blind"], "verdict_above_local_blind": verdict(d["local-blind"])})
        if s.literal:
            literal_verdict = rows[-1]["verdict_above_random"]
    for r in rows:
        r["reverses_literal_verdict"] = literal_verdict is not None and r["verdict_above_random"] != literal_verdict
    ref = {c: dict(zip(("mean", "low", "high"), interval(v)), per_seed=v) for c, v in refs.items()}
    holding = [r for r in rows if r["verdict_above_random"] == "holds"]
    best = max(holding, key=lambda r: r["minus_random"]["ci95"][0], default=None)
    return {"seeds": seeds, "memory_size": MEMORY_SIZE, "ticks": TICKS, "rows": rows, "references": ref,
            "literal_verdict_above_random": literal_verdict,
            # the rule fixed before looking at evaluation seeds: the largest lower bound of lazy Q - Random
            "chosen": None if best is None else best["setting"]}


def table(result: dict) -> list[str]:
    lines = ["| setting (blind / speeds / ticks per pair) | lazy Q mean (95%) | lazy Q - Random (95%) | wins | "
             "above Random | lazy Q - Local (95%) | above Local | reverses |",
             "|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        d, e = r["minus_random"], r["minus_local_blind"]
        lines.append(f"| {r['setting']}{' (literal)' if r['literal'] else ''} | {r['mean']:.3f} "
                     f"({r['ci95'][0]:.3f} to {r['ci95'][1]:.3f}) | {d['mean']:+.3f} ({d['ci95'][0]:+.3f} to "
                     f"{d['ci95'][1]:+.3f}) | {d['wins']}/{d['seeds']} | {r['verdict_above_random']} | "
                     f"{e['mean']:+.3f} ({e['ci95'][0]:+.3f} to {e['ci95'][1]:+.3f}) | "
                     f"{r['verdict_above_local_blind']} | {'yes' if r['reverses_literal_verdict'] else 'no'} |")
    for c, v in result["references"].items():
        lines.append(f"| {c} (reference) | {v['mean']:.3f} ({v['low']:.3f} to {v['high']:.3f}) | | | | | | |")
    return lines


def plot(result: dict, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result["rows"]
    fig, ax = plt.subplots(figsize=(7.5, 0.42 * len(rows) + 1.6))
    y = np.arange(len(rows))[::-1]
    for yi, r in zip(y, rows):
        d = r["minus_random"]
        colour = {"holds": "tab:green", "does not hold": "tab:red", "undecided": "tab:gray"}[r["verdict_above_random"]]
        ax.errorbar(d["mean"], yi, xerr=[[d["mean"] - d["ci95"][0]], [d["ci95"][1] - d["mean"]]], fmt="o",
                    color=colour, capsize=3)
        ax.annotate(f"lazy Q {r['mean']:.2f}", (d["ci95"][1], yi), xytext=(4, -3), textcoords="offset points",
                    fontsize=7)
    lo, hi = ax.get_xlim()
    ax.set_xlim(lo, hi + 0.25 * (hi - lo))  # room for the labels right of each interval
    ax.axvline(0.0, color="k", linewidth=0.8)
    ax.set_yticks(y, [r["setting"] + (" (literal)" if r["literal"] else "") for r in rows], fontsize=8)
    ax.set_xlabel("paired difference lazy Q - Random, mean observed fraction (95% interval)")
    ax.set_title(title, fontsize=9)
    ax.plot([], [], "o", color="tab:green", label="above Random")
    ax.plot([], [], "o", color="tab:red", label="below Random")
    ax.plot([], [], "o", color="tab:gray", label="undecided")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1000-1009", help="tuning seeds, A-B or A,B,C (1000-1099 only)")
    p.add_argument("--settings", default="", help="comma-separated setting names (default: all)")
    p.add_argument("--evaluate", default="", metavar="SETTING",
                   help="score the literal setting and SETTING on evaluation seeds 1-30 instead")
    p.add_argument("--eval-seeds", type=int, default=30, help="with --evaluate: seeds 1..N (at most 50)")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    try:
        if a.evaluate:
            if not 1 <= a.eval_seeds <= 50:
                raise SeedError(f"--eval-seeds {a.eval_seeds}: expected 1 to 50 (memories come from tuning seeds "
                                "1050-1099)")
            chosen = setting_named(a.evaluate)
            settings = [LITERAL] + ([chosen] if chosen != LITERAL else [])
            seeds = list(range(1, a.eval_seeds + 1))
            memory_seeds = [1000 + MEMORY_SEED_OFFSET + s - 1 for s in seeds]
        else:
            seeds = parse_seeds(a.seeds)
            if max(seeds) + MEMORY_SEED_OFFSET not in TUNING:
                raise SeedError(f"seeds {a.seeds!r}: at most 1049 (the memories come from seed + 50)")
            settings = [setting_named(n) for n in a.settings.split(",")] if a.settings else list(SETTINGS)
            if LITERAL not in settings:
                settings.insert(0, LITERAL)
            memory_seeds = [s + MEMORY_SEED_OFFSET for s in seeds]
    except SeedError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    result = summarise(settings, measure(settings, seeds, memory_seeds, a.workers, say), seeds)
    if a.evaluate:  # chosen on tuning seeds beforehand, never on these
        result["chosen"] = chosen.name
    result["seconds"] = round(time.perf_counter() - t0, 1)
    result["command"] = "bench/fig5_sensitivity.py " + " ".join(sys.argv[1:] if argv is None else argv)
    stem = "fig5_sensitivity_eval" if a.evaluate else "fig5_sensitivity"
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{stem}.json").write_text(json.dumps(result, indent=1) + "\n")
    kind = "evaluation" if a.evaluate else "tuning"
    title = (f"Figure 5 sensitivity, {kind} seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} per setting), "
             f"{MEMORY_SIZE}-pair memories")
    md = [f"# {title}", "", f"`nice -n 5 .venv/bin/python {result['command']}` ({result['seconds']} s).", "",
          "Each mission: 10 robots, 10 randomly moving targets, cmommt-paper, 1000 ticks. Lazy Q's memory for "
          f"mission seed i is explored on tuning seed {MEMORY_SEED_OFFSET} above it (evaluation seed s: 1049+s). "
          "Paired differences are over the same mission seeds; intervals 95% Student t (deploy/_stats.py). "
          "A verdict holds when the paired difference's interval lies above 0; 'reverses' marks a setting whose "
          "verdict on 'lazy Q above Random' differs from the literal setting's.", "", *table(result), "",
          (f"Scored beside the literal one: {result['chosen']}, chosen on tuning seeds (fig5_sensitivity.md)."
           if a.evaluate else
           f"Chosen (the largest lower bound of lazy Q - Random among the settings that hold): {result['chosen']}."),
          ""]
    md.append(f"![plot]({stem}.png)")
    plot(result, RESULTS / f"{stem}.png", title)
    (RESULTS / f"{stem}.md").write_text("\n".join(md) + "\n")
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
