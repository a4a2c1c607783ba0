"""Benchmark: 100 robots in realtime at 10 Hz (the world's wall rate) for 2 minutes.

    .venv/bin/python bench/realtime.py [--robots 100] [--seconds 120] [--out FILE] [--no-write]

`swarm up cmommt-paper --scale r=N --mode realtime --ticks 10*seconds` with SWARM_PROFILE
on for the world and robot/r0. It reports:

- robot-ticks that missed their deadline (the world's count: no command for that tick
  by the end of its period), as a share of every robot-tick;
- command latency p50/p99 (world: its sensors of tick t computed -> the command of
  tick t read, on its polls every 10 ms: up to 10 ms after it arrived), and the age of the
  command used at each robot-tick (0 = this tick's answer);
- start-up: from launching `swarm up` to the world's first tick (the world starts once
  every robot is live), and the robots' memory (robot/r0's RSS, PSS and USS).

Prints one JSON object; with --out (default bench/results/realtime.json) also writes it
and regenerates the README's performance table (bench/perf_table.py).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from scale import ROOT, loadavg, machine, run_stack, summarize_profile, write_result  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", type=int, default=100)
    ap.add_argument("--seconds", type=float, default=120.0, help="run length in wall seconds at 10 Hz (default 120)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "realtime.json"))
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--keep", default=None, help="copy the run folder and profiles here")
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="a scenario override passed to swarm up, e.g. alliance.broadcast_phase=staggered (repeatable)")
    args = ap.parse_args(argv)
    ticks = int(round(args.seconds * 10))
    before = loadavg()
    overrides = [a for kv in args.set for a in ("--set", kv)]
    stack = run_stack(args.robots, ticks, mode="realtime", extra_args=overrides, profile_only="robot/r0,world", keep=args.keep,
                      timeout=args.seconds * 3 + 900)
    profiles = stack.pop("profiles")
    world = profiles.get("world", {})
    counts = world.get("counts_per_tick", {})
    samples = world.get("samples", {})
    robot_ticks = args.robots * (stack.get("ticks") or ticks)
    misses = stack.get("deadline_misses")
    robot = profiles.get("robot-r0", {})
    result = {
        "bench": "realtime", "scenario": f"cmommt-paper --scale r={args.robots} --mode realtime, 10 Hz, {ticks} ticks, "
                                                "monitor.plots off (end-of-run only)",
        "overrides": args.set,
        "machine": machine(), "loadavg_before": before, "loadavg_after": loadavg(),
        "robots": args.robots, "ticks": stack.get("ticks"), "robot_ticks": robot_ticks,
        "deadline_misses": misses,
        "missed_share": round(misses / robot_ticks, 4) if isinstance(misses, int) and robot_ticks else None,
        "no_command_per_tick": counts.get("no_command"),
        "command_latency_ms": samples.get("command_latency_ms"),
        "command_age_ticks": samples.get("command_age_ticks"),
        "startup_s": stack.get("startup_s"),
        "robot_memory_mb": robot.get("memory"),
        "stack": stack,
        "profile": {name: summarize_profile(p) for name, p in profiles.items()},
    }
    return write_result(result, args)


if __name__ == "__main__":
    sys.exit(main())
