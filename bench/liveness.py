"""Liveness under message loss: false "presumed dead" suspicions and kill detection latency,
for the seed's rule (alliance.liveness = "tau") and gossip heartbeats ("gossip").

In-process (deploy/sim.py, the same cores and impairment rules as `swarm up`): the fixed
CMOMMT scenario of docs/parameters.md (10 robots, 1000 ticks of 0.1 s, tau 3 s, rho 1/s), loss with
probability p on every robot-to-robot link from tick 1 (a study of the broadcasts: `dst` = the robots, so sensors and commands stay whole), and
r3 killed at tick 500 so that every run also measures detection. Counted by the monitor's
own SuspicionTracker (report.json "suspicions"): a false suspicion is a live teammate
dropped from an observer's robots_present; a true one is the killed robot dropped, its
latency from the kill to the broadcast that drops it.

Evaluation seeds 1..N (default 10: 100 runs of about 5 s on the shared 2-core machine; the
stated subset of seeds 1-30). Writes bench/results/liveness.json and .md, prints the JSON.
bench/results holds all 30 evaluation seeds (300 runs, about 40 minutes under nice):

    nice -n 5 .venv/bin/python bench/liveness.py --seeds 30 [--loss 0,0.1,0.2,0.3,0.4]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from deploy._simcmd import _seed_report
from deploy.sim import simulate
from swarm_bus import parse_scenario

RESULTS = Path(__file__).resolve().parent / "results"
RULES = ("tau", "gossip")
KILL_TICK = 500
KILLED = "r3"
SCENARIO = {
    "name": "liveness-bench", "ticks": 1000, "tick_seconds": 0.1,
    "world": {"kind": "cmommt", "arena_radius": 5000.0, "sensing_range": 1000.0, "targets": 10,
              "target_speed": 20.0, "target_motion": "random", "heading_change_probability": 0.05},
    "robots": [{"name": "r", "count": 10}],
    "monitor": {"plots": False},
}


def scenario(rule: str, loss: float, seed: int):
    raw = json.loads(json.dumps(SCENARIO))
    ids = [f"r{i}" for i in range(10)]
    faults = [{"at": KILL_TICK, "kind": "kill", "target": KILLED}]
    if loss > 0:
        faults.insert(0, {"at": 1, "kind": "loss", "target": ",".join(ids), "params": {"probability": loss, "dst": ids}})
    raw.update(seed=seed, faults=faults, alliance={"liveness": rule})
    return parse_scenario(raw)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="evaluation seeds 1..N (default 10)")
    ap.add_argument("--loss", default="0,0.1,0.2,0.3,0.4")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--markdown-only", action="store_true", help="rewrite liveness.md from liveness.json")
    args = ap.parse_args(argv)
    if args.markdown_only:
        (RESULTS / "liveness.md").write_text(markdown(json.loads((RESULTS / "liveness.json").read_text())))
        return 0
    losses = [float(x) for x in args.loss.split(",")]
    seeds = list(range(1, args.seeds + 1))
    t0 = time.process_time()
    sc0 = scenario("tau", 0.0, 1)
    tau, rho = float(sc0.alliance["tau"]), float(sc0.alliance["rho"])
    bound = tau + 1.0 / rho
    rows = []
    for loss in losses:
        for rule in RULES:
            false, true, lat, undetected = [], 0, [], 0
            for seed in seeds:
                sc = scenario(rule, loss, seed)
                run = simulate(sc)
                _, obs = _seed_report(run, sc, seed)
                eps = obs.suspicions.episodes
                false.append(sum(1 for e in eps if not e["true"]))
                mine = [e for e in eps if e["true"]]
                true += len(mine)
                lat += [e["latency_s"] for e in mine]
                observers = {e["observer"] for e in mine}
                undetected += 0 if observers else 1
                print(f"loss {loss:.1f} {rule:6s} seed {seed:2d}: false {false[-1]:4d} true {len(mine):2d}", file=sys.stderr)
            lat.sort()
            rows.append({
                "loss": loss, "liveness": rule, "runs": len(seeds),
                "false_per_run_mean": statistics.fmean(false), "false_total": sum(false),
                "true_total": true, "kills_undetected": undetected,
                "detection_latency_s": {"p50": statistics.median_low(lat) if lat else None,
                                        "max": lat[-1] if lat else None, "n": len(lat)},
                "detected_within_bound": bool(lat) and lat[-1] <= bound + 1e-9,
            })
    by = {(r["loss"], r["liveness"]): r for r in rows}
    ratios = {f"{loss:g}": (by[(loss, "tau")]["false_total"] / by[(loss, "gossip")]["false_total"]
                            if by[(loss, "gossip")]["false_total"] else None) for loss in losses}
    result = {
        "bench": "liveness", "scenario": "fixed CMOMMT of docs/parameters.md (10 robots, 1000 ticks), "
                 "loss on robot links, "
                 f"{KILLED} killed at tick {KILL_TICK}", "seeds": f"1-{args.seeds}", "tau_s": tau, "rho_hz": rho,
        "detection_bound_s": bound, "rows": rows,
        "false_ratio_tau_over_gossip": ratios,
        "cpu_s": round(time.process_time() - t0, 1),
    }
    print(json.dumps(result, indent=2))
    if not args.no_write:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "liveness.json").write_text(json.dumps(result, indent=2) + "\n")
        (RESULTS / "liveness.md").write_text(markdown(result))
    return 0


def markdown(r: dict) -> str:
    lines = ["# Liveness under loss (bench/liveness.py)", "",
             f"Scenario: {r['scenario']}; evaluation seeds {r['seeds']}; tau {r['tau_s']:g} s, rho {r['rho_hz']:g}/s, "
             f"so a kill must be detected within tau + 1/rho = {r['detection_bound_s']:g} s. In-process (deploy/sim.py). "
             "False = a live teammate dropped from an observer's robots_present (per run, summed over observers "
             "and teammates); true = the killed robot dropped; latency from the kill to that broadcast.", "",
             "| loss | liveness | false per run | false total | true | detection p50 (s) | detection max (s) | within bound |",
             "|---|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        d = row["detection_latency_s"]
        lines.append(f"| {row['loss']:.0%} | {row['liveness']} | {row['false_per_run_mean']:.1f} | {row['false_total']} | "
                     f"{row['true_total']} | {d['p50']} | {d['max']} | {'yes' if row['detected_within_bound'] else 'NO'} |")
    tau_false = {f"{row['loss']:g}": row["false_total"] for row in r["rows"] if row["liveness"] == "tau"}
    lines += ["", "False suspicions, tau / gossip: " + ", ".join(
        f"{float(k):.0%}: {f'tau {tau_false[k]}, gossip 0' if v is None else f'{v:.1f}x'}"
        for k, v in r["false_ratio_tau_over_gossip"].items()) + ".",
        "", "`true` counts episodes (an observer's broadcast dropping the killed robot); under tau at high loss some "
        "observers had already (falsely) dropped it when it was killed, so fewer than 9 per run are new episodes.",
        f"CPU: {r['cpu_s']} s.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
