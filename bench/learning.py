"""Evaluate the learned CMOMMT controllers against the paper's figures.

In-process (deploy.sim.simulate: the world core plus one RobotBrain per robot,
the lockstep delivery rule) on the DESIGN.md fixed scenario
deploy/scenarios/cmommt-paper.toml (10 robots, 10 random targets, 1000 ticks),
with every robot group switched to the controller under test. Prints JSON and
writes bench/results/learning_eval.{json,md}.

    python bench/learning.py [--seeds 10] [--ticks 1000] [--controllers lazyq,vqql,...]

Rows of controllers not run this time are kept from the previous result file
(same scenario, ticks and seeds), so one controller can be re-measured alone.

    python bench/learning.py --lazyq-memory-sweep [--sizes 100,300,500,700,900]

is the seed's Figure 5: lazy Q against memory size; experiment i (i = 1..seeds)
explores with memory seed i and is scored on scenario seed i. Writes
bench/results/learning_lazyq_memory.{json,md}.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # tiny matrices: threads only cost

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from swarm_bus import parse_scenario  # noqa: E402

SCENARIO = REPO / "deploy" / "scenarios" / "cmommt-paper.toml"
POLICIES = REPO / "robot_agent" / "learning" / "policies"
# name -> (controller, policy file, controller_params)
ENTRIES = {
    "lazyq": ("lazyq", POLICIES / "lazyq.npz", {}),
    "lazyq-blind-memory": ("lazyq", POLICIES / "lazyq.npz", {"blind": "memory"}),
    "vqql-2attr-16": ("vqql", POLICIES / "vqql-2attr-16.npz", {}),
    "vqql-2attr-16-wander": ("vqql", POLICIES / "vqql-2attr-16.npz", {"blind": "wander"}),
    "vqql-6attr": ("vqql", POLICIES / "vqql-6attr-2048.npz", {}),
    "vqql-6attr-wander": ("vqql", POLICIES / "vqql-6attr-2048.npz", {"blind": "wander"}),
    "a-cmommt": ("a-cmommt", None, {}),
    "local": ("local", None, {}),
    "random": ("random", None, {}),
}
PAPER = {"lazyq": "about 50%", "vqql-2attr-16": "about 59%", "vqql-6attr": "64-65% (2048 states)",
         "a-cmommt": "about 71%", "local": "below lazy Q", "random": "lowest"}


def scenario_for(controller: str, policy: Path | None, params: dict, ticks: int):
    raw = tomllib.loads(SCENARIO.read_text())
    raw["ticks"] = ticks
    raw["name"] = f"cmommt-paper-{controller}"
    for group in raw["robots"]:
        group["controller"] = controller
        group["policy"] = str(policy) if policy else ""
        group["controller_params"] = dict(params)
    raw.setdefault("monitor", {})["plots"] = False
    if controller == "lazyq":  # its wander turns back at the wall; the mission does not pass the radius
        for group in raw["robots"]:
            group["controller_params"].setdefault("arena_radius", float(raw["world"]["arena_radius"]))
    return parse_scenario(raw, str(SCENARIO))


def interval(xs: list[float]) -> tuple[float, float, float]:
    """Mean and a 95% t-interval (normal approximation beyond 30 samples)."""
    n = len(xs)
    mean = sum(xs) / n
    if n < 2:
        return mean, mean, mean
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    t = {2: 12.71, 3: 4.30, 4: 3.18, 5: 2.78, 6: 2.57, 7: 2.45, 8: 2.36, 9: 2.31, 10: 2.26, 11: 2.23, 12: 2.20,
         13: 2.18, 14: 2.16, 15: 2.14, 16: 2.13, 20: 2.09, 25: 2.06, 30: 2.05}.get(n, 1.96 if n > 30 else 2.1)
    half = t * sd / math.sqrt(n)
    return mean, mean - half, mean + half


def main(argv=None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--ticks", type=int, default=1000)
    p.add_argument("--controllers", default=",".join(ENTRIES))
    p.add_argument("--out", default=str(REPO / "bench" / "results" / "learning_eval"))
    p.add_argument("--lazyq-memory-sweep", action="store_true")
    p.add_argument("--sizes", default="100,300,500,700,900")
    a = p.parse_args(argv)
    from deploy.sim import simulate

    if a.lazyq_memory_sweep:
        return memory_sweep(a, simulate)

    rows = []
    for name in a.controllers.split(","):
        controller, policy, params = ENTRIES[name]
        if policy is not None and not policy.is_file():
            print(f"skip {name}: no policy file {policy}", file=sys.stderr)
            continue
        sc = scenario_for(controller, policy, params, a.ticks)
        scores, t0 = [], time.perf_counter()
        for seed in range(a.first_seed, a.first_seed + a.seeds):
            scores.append(simulate(sc, seed, keep_truths=False).observed_fraction)
        mean, lo, hi = interval(scores)
        row = {"name": name, "controller": controller, "policy": str(policy.relative_to(REPO)) if policy else "",
               "params": params, "seeds": a.seeds, "mean": round(mean, 4), "ci95": [round(lo, 4), round(hi, 4)],
               "scores": [round(s, 4) for s in scores], "paper": PAPER.get(name, ""),
               "seconds": round(time.perf_counter() - t0, 1)}
        print(f"{name}: {mean:.3f} [{lo:.3f}, {hi:.3f}] ({row['seconds']} s)", file=sys.stderr)
        rows.append(row)
    out = Path(a.out)
    if out.with_suffix(".json").is_file():
        old = json.loads(out.with_suffix(".json").read_text())
        if (old.get("ticks"), old.get("first_seed"), old.get("seeds")) == (a.ticks, a.first_seed, a.seeds):
            fresh = {r["name"] for r in rows}
            kept = [r for r in old["results"] if r["name"] not in fresh]
            order = list(ENTRIES)
            rows = sorted(kept + rows, key=lambda r: order.index(r["name"]) if r["name"] in order else len(order))
    result = {"bench": "learning", "scenario": str(SCENARIO.relative_to(REPO)), "ticks": a.ticks,
              "first_seed": a.first_seed, "seeds": a.seeds, "results": rows}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [f"# Learned CMOMMT controllers: mean observed fraction ({a.ticks} ticks, seeds "
             f"{a.first_seed}-{a.first_seed + a.seeds - 1}, `{SCENARIO.relative_to(REPO)}`)", "",
             "| controller | mean | 95% interval | paper |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['mean']:.3f} | {r['ci95'][0]:.3f} - {r['ci95'][1]:.3f} | {r['paper']} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(json.dumps(result))
    return 0


def memory_sweep(a, simulate) -> int:
    import tempfile

    from robot_agent.learning import train_lazyq

    sizes = [int(x) for x in a.sizes.split(",")]
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    variants = {"pooled": {}, "single-run": {"runs": 1, "run_ticks": None, "event_share": None}}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for variant, kw in variants.items():
            for size in sizes:
                scores, events, t0 = [], [], time.perf_counter()
                for seed in seeds:
                    policy = Path(tmp) / f"lazyq-{variant}-{size}-{seed}.npz"
                    info = train_lazyq(policy, memory_size=size, seed=seed, progress=None, **kw)
                    events.append(info["gains"] + info["losses"])
                    sc = scenario_for("lazyq", policy, {}, a.ticks)
                    scores.append(simulate(sc, seed, keep_truths=False).observed_fraction)
                mean, lo, hi = interval(scores)
                rows.append({"variant": variant, "memory_size": size, "mean": round(mean, 4),
                             "ci95": [round(lo, 4), round(hi, 4)], "scores": [round(x, 4) for x in scores],
                             "mean_events": round(sum(events) / len(events), 1),
                             "seconds": round(time.perf_counter() - t0, 1)})
                print(f"{variant} {size}: {mean:.3f} [{lo:.3f}, {hi:.3f}]", file=sys.stderr)
    result = {"bench": "learning-lazyq-memory", "scenario": str(SCENARIO.relative_to(REPO)), "ticks": a.ticks,
              "seeds": seeds, "note": "experiment i: memory explored with seed i, scored on scenario seed i",
              "results": rows}
    out = REPO / "bench" / "results" / "learning_lazyq_memory"
    out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    lines = [f"# Lazy Q against memory size (seed Figure 5; {a.ticks} ticks, {len(seeds)} experiments per point, "
             f"`{SCENARIO.relative_to(REPO)}`)", "",
             "Experiment i explores a memory with seed i and is scored on scenario seed i. `pooled`: 20 runs of "
             "900 ticks, gains and losses kept (the shipped setting); `single-run`: the first N steps of one run.",
             "Paper: about 50% for the memory sizes shown; random 0.306, local 0.720 on this scenario.",
             "The shipped `lazyq.npz` is memory seed 0, picked as the best of memory seeds 0-2 (5-scenario-seed scores 0.585, 0.468, 0.391), so its 0.579 in learning_eval.md is optimistic; the pooled 900 row here (ten other memories) is the unbiased figure.", "",
             "| variant | memory | mean | 95% interval | gains+losses in memory |", "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {r['memory_size']} | {r['mean']:.3f} | {r['ci95'][0]:.3f} - "
                     f"{r['ci95'][1]:.3f} | {r['mean_events']} |")
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
