"""Benchmark: what impairments on every link cost a lockstep run in wall time, and whether
it still replays.

    .venv/bin/python bench/lockstep_impairment.py [--robots 8] [--ticks 400] [--pairs 2] [--no-write]

cmommt-paper with N robots (default 8) as real processes (`swarm up`), twice per pair and
in alternating order: once without faults, once with latency 3 ticks on every link from
tick 50 for 150 ticks and then 30 % loss on every link from tick 200 for 150 ticks (an
empty target: every sender, the world's sensors included, heard by every process). The
figure is the ratio of the faulted run's wall time to the clean run's (medians over the
pairs, both measured in the same run of this script: the machine is noisy), the world's
deadline misses, and whether the faulted run is exactly what `swarm sim` computes (cmommt.A
and every truth tick). Prints one JSON object and, unless --no-write, keeps it at
bench/results/lockstep_impairment.json. Goal (issue 27): ratio <= 1.5, 0 misses, exact.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
PY = sys.executable
RESULTS = ROOT / "bench" / "results"


def faults(ticks: int) -> list[dict]:
    span = max(1, (ticks - 100) // 2)
    return [{"at": 50, "kind": "latency", "target": "", "duration": span, "params": {"latency": 3}},
            {"at": 50 + span, "kind": "loss", "target": "", "duration": span, "params": {"probability": 0.3}}]


def scenario(robots: int, ticks: int, faulted: bool) -> dict:
    from swarm_bus import load_scenario

    raw = json.loads(json.dumps(load_scenario("cmommt-paper").raw))
    raw["robots"][0]["count"] = robots
    raw.update(name="lockstep-impairment", ticks=ticks, faults=faults(ticks) if faulted else [])
    raw.setdefault("monitor", {})["plots"] = False
    return raw


def run_up(raw: dict, work: Path, label: str) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    path = work / f"{label}.json"
    path.write_text(json.dumps(raw))
    out = work / label
    t0 = time.perf_counter()
    p = subprocess.run([PY, "-m", "deploy.cli", "up", str(path), "--out", str(out), "--no-progress"], cwd=ROOT,
                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=3600)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"swarm up ({label}) exited {p.returncode}:\n{p.stdout.decode(errors='replace')[-3000:]}")
    world = json.loads((out / "world.json").read_text())
    report = json.loads((out / "report.json").read_text())
    return {"launcher_wall_s": round(wall, 2), "world_wall_s": world["wall_seconds"], "deadline_misses": world["deadline_misses"],
            "ticks_without_sensors": sum(world.get("ticks_without_sensors_per_robot", {}).values()),
            "dropped_by_impairment": world["bus"]["dropped_by_impairment"], "A": report["cmommt"]["A"], "out": out}


def replay(raw: dict, out: Path) -> dict:
    from deploy.sim import simulate
    from monitor import read_records
    from swarm_bus import parse_scenario

    run = simulate(parse_scenario(raw))
    truths = {}  # tick -> the recorded truth's fields, without the envelope
    for rec in read_records(out / "trace.rec"):
        if rec.get("rec") == "truth":
            m = {k: v for k, v in rec["m"].items() if k not in ("k", "src", "seq")}
            truths[m["tick"]] = m
    bad = [t for t, tr in enumerate(run.truths) if truths.get(t) != tr.to_fields()]
    up_a = json.loads((out / "report.json").read_text())["cmommt"]["A"]
    return {"sim_A": run.score.get("A"), "up_A": up_a, "exact": not bad and up_a == run.score.get("A"),
            "first_truth_difference": bad[0] if bad else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--ticks", type=int, default=400)
    ap.add_argument("--pairs", type=int, default=2, help="clean/faulted pairs, alternating order (default 2)")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="lockstep-impairment-"))
    clean, faulted = [], []
    for i in range(args.pairs):
        order = [("clean", False), ("faulted", True)] if i % 2 == 0 else [("faulted", True), ("clean", False)]
        for label, f in order:
            print(f"pair {i + 1}/{args.pairs}: {label} run ...", file=sys.stderr, flush=True)
            r = run_up(scenario(args.robots, args.ticks, f), work / f"pair{i}", label)
            (faulted if f else clean).append(r)
    check = replay(scenario(args.robots, args.ticks, True), faulted[-1]["out"])
    med = lambda rows, k: statistics.median(r[k] for r in rows)  # noqa: E731
    result = {
        "bench": "lockstep_impairment", "robots": args.robots, "ticks": args.ticks, "pairs": args.pairs,
        "faults": faults(args.ticks),
        "clean_world_wall_s": med(clean, "world_wall_s"), "faulted_world_wall_s": med(faulted, "world_wall_s"),
        "wall_ratio": round(med(faulted, "world_wall_s") / med(clean, "world_wall_s"), 3),
        "launcher_wall_ratio": round(med(faulted, "launcher_wall_s") / med(clean, "launcher_wall_s"), 3),
        "deadline_misses": max(r["deadline_misses"] for r in faulted + clean),
        "ticks_without_sensors": faulted[-1]["ticks_without_sensors"],
        "dropped_by_world_impairment": faulted[-1]["dropped_by_impairment"],
        "replay": check, "goal": {"wall_ratio_at_most": 1.5, "deadline_misses": 0, "exact": True},
    }
    result["goal_met"] = result["wall_ratio"] <= 1.5 and result["deadline_misses"] == 0 and check["exact"]
    text = json.dumps(result, indent=2)
    print(text)
    if not args.no_write:
        RESULTS.mkdir(parents=True, exist_ok=True)
        (RESULTS / "lockstep_impairment.json").write_text(text + "\n")
    return 0 if result["goal_met"] else 1


if __name__ == "__main__":
    sys.exit(main())
