"""In-process CMOMMT evaluation (deploy/sim.py, no bus) of the hand-made controllers.

The DESIGN.md fixed scenario (10 robots, 10 targets moving randomly, disc of
radius 5000, sensing range 1000, 1000 ticks) over seeds 1..N for a-cmommt,
local, random and fixed. Writes bench/results/cmommt_eval.md and .json: the
mean observed fraction (the paper's A / n) and its 95 percent interval
(Student t over seeds), and prints the JSON.

    nice .venv/bin/python bench/cmommt_eval.py [--seeds 30] [--controllers a-cmommt,local]
        [--param a-cmommt.shared_weight=0.3 ...]

Only controller parameters are tuned (TUNED below, --param for experiments);
the scenario's parameters are fixed by DESIGN.md and never changed here.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from deploy.sim import simulate
from swarm_bus import parse_scenario

RESULTS = Path(__file__).resolve().parent / "results"
CONTROLLERS = ("a-cmommt", "local", "random", "fixed")

# The fixed CMOMMT comparison scenario of DESIGN.md: every value is the schema's default.
FIXED_SCENARIO = {
    "name": "cmommt-fixed", "ticks": 1000,
    "world": {"kind": "cmommt", "arena_radius": 5000.0, "sensing_range": 1000.0, "targets": 10,
              "target_speed": 20.0, "target_motion": "random", "heading_change_probability": 0.05},
    "robots": [{"name": "r", "count": 10}],
}

# Controller parameters chosen by this benchmark (everything else: the documented defaults).
# Tuned on seeds 1..8 (mean observed fraction; Local 0.713 on the same seeds):
#   weight_rule closer / shared_weight 0.25, no covered search: 0.723; shared 0.25: 0.709;
#   shared 0.5: 0.724; count 0.5: 0.715; closer 0.0: 0.723; closer 0.5: 0.724;
#   closer 0.25 + covered_search 1.0: 0.747 (chosen); covered_search 0.5: 0.739.
# The chosen values are also the controller's defaults; written out so the results say so.
TUNING_NOTE = ("Tuned on seeds 1..8 only (Local 0.713 there): weight_rule/shared_weight closer 0.25 0.723, "
               "shared 0.25 0.709, shared 0.5 0.724, count 0.5 0.715, closer 0.0 0.723, closer 0.5 0.724; "
               "adding covered_search 1.0 (a robot whose targets in view are all covered by nearer teammates "
               "wanders off to search) 0.747, covered_search 0.5 0.739. do1/do2/dr1/dr2, robot_size and the "
               "search parameters were not tuned (defaults).")
TUNED: dict[str, dict] = {
    "a-cmommt": {"weight_rule": "closer", "shared_weight": 0.25, "covered_search": 1.0},
    "local": {},
}

# t(0.975, df) for the 95 percent interval; df >= 30 uses the normal value.
_T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262, 10: 2.228,
         11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120, 17: 2.110, 18: 2.101, 19: 2.093,
         20: 2.086, 21: 2.080, 22: 2.074, 23: 2.069, 24: 2.064, 25: 2.060, 26: 2.056, 27: 2.052, 28: 2.048,
         29: 2.045}


def interval(values: list[float]) -> tuple[float, float, float]:
    a = np.asarray(values, dtype=float)
    mean = float(a.mean())
    if len(a) < 2:
        return mean, mean, mean
    half = _T975.get(len(a) - 1, 1.96) * float(a.std(ddof=1)) / math.sqrt(len(a))
    return mean, mean - half, mean + half


def scenario_for(controller: str, params: dict):
    raw = json.loads(json.dumps(FIXED_SCENARIO))
    raw["robots"][0]["controller"] = controller
    if params:
        raw["controllers"] = {controller: params}
    return parse_scenario(raw, "bench/cmommt_eval.py")


def _value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--param", action="append", default=[], metavar="CONTROLLER.NAME=VALUE")
    ap.add_argument("--render", metavar="JSON", help="only rewrite the .md (and paired stats) from a saved .json")
    ap.add_argument("--out", default=str(RESULTS), help="folder for cmommt_eval.md/.json ('' = do not write)")
    args = ap.parse_args(argv)
    if args.render:
        saved = json.loads(Path(args.render).read_text())
        saved["paired"] = paired(saved["controllers"])
        Path(args.render).write_text(json.dumps(saved, indent=2))
        Path(args.render).with_suffix(".md").write_text(markdown(saved))
        return 0
    controllers = [c for c in args.controllers.split(",") if c]
    params = {c: dict(TUNED.get(c, {})) for c in controllers}
    for p in args.param:
        key, _, val = p.partition("=")
        ctrl, _, name = key.partition(".")
        if ctrl not in params or not name or not val:
            ap.error(f"--param {p!r}: expected CONTROLLER.NAME=VALUE with CONTROLLER in {', '.join(controllers)}")
        params[ctrl][name] = _value(val)
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    rows = {}
    started = time.process_time()
    total = len(seeds) * len(controllers)
    done = 0
    for c in controllers:
        sc = scenario_for(c, params[c])
        values = []
        for s in seeds:
            values.append(simulate(sc, seed=s, keep_truths=False).observed_fraction)
            done += 1
            print(f"\r[{done}/{total}] {c} seed {s}: {values[-1]:.3f}  ({time.process_time() - started:.0f}s cpu)",
                  end="", file=sys.stderr, flush=True)
        mean, lo, hi = interval(values)
        rows[c] = {"mean": mean, "ci95": [lo, hi], "std": float(np.std(values, ddof=1)) if len(values) > 1 else 0.0,
                   "per_seed": values, "params": params[c]}
    print(file=sys.stderr)
    result = {
        "paired": paired(rows),
        "bench": "cmommt_eval", "scenario": FIXED_SCENARIO, "seeds": seeds, "metric": "observed_fraction (A / n)",
        "controllers": rows, "cpu_seconds": round(time.process_time() - started, 1),
        "tuned": {c: TUNED.get(c, {}) for c in controllers},
        "order": sorted(rows, key=lambda c: -rows[c]["mean"]),
    }
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "cmommt_eval.json").write_text(json.dumps(result, indent=2))
        (out / "cmommt_eval.md").write_text(markdown(result))
    print(json.dumps({k: v for k, v in result.items() if k != "scenario"} | {
        "controllers": {c: {"mean": r["mean"], "ci95": r["ci95"]} for c, r in rows.items()}}, indent=1))
    return 0


def paired(rows: dict) -> dict:
    """Per-seed differences (same seeds, same starts): tighter than comparing two intervals."""
    out = {}
    names = list(rows)
    for a, b in zip(names, names[1:]):
        d = [x - y for x, y in zip(rows[a]["per_seed"], rows[b]["per_seed"])]
        mean, lo, hi = interval(d)
        out[f"{a} - {b}"] = {"mean": mean, "ci95": [lo, hi], "wins": sum(x > 0 for x in d), "seeds": len(d)}
    return out


def markdown(result: dict) -> str:
    lines = [
        "# CMOMMT in-process evaluation (bench/cmommt_eval.py)", "",
        f"Scenario: DESIGN.md fixed parameters (10 robots, 10 randomly moving targets, arena radius 5000, "
        f"sensing range 1000, 1000 ticks), seeds {result['seeds'][0]}..{result['seeds'][-1]} "
        f"({len(result['seeds'])} seeds). Metric: mean fraction of targets observed by at least one robot "
        f"(the paper's A / n). Interval: 95 percent, Student t over seeds.", "",
        "| controller | mean observed fraction | 95% interval | std |", "|---|---|---|---|",
    ]
    for c, r in result["controllers"].items():
        lines.append(f"| {c} | {r['mean']:.3f} | {r['ci95'][0]:.3f} - {r['ci95'][1]:.3f} | {r['std']:.3f} |")
    lines += ["", "Paired differences over the same seeds:", "", "| pair | mean difference | 95% interval | seeds won |",
              "|---|---|---|---|"]
    for k, r in result.get("paired", {}).items():
        lines.append(f"| {k} | {r['mean']:+.3f} | {r['ci95'][0]:+.3f} - {r['ci95'][1]:+.3f} | {r['wins']}/{r['seeds']} |")
    lines += ["", f"Order: {' > '.join(result['order'])}. CPU: {result['cpu_seconds']} s.", "",
              "Tuned controller parameters (all others are the defaults documented in "
              "robot_agent/controllers/_cmommt.py; the scenario is never tuned):", ""]
    for c, p in result["tuned"].items():
        lines.append(f"- {c}: {json.dumps(p) if p else 'defaults'}")
    lines += ["", TUNING_NOTE]
    lines += ["", "Command: `nice .venv/bin/python bench/cmommt_eval.py`", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
