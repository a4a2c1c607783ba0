"""The world's checkpoint per tick: prints JSON of microseconds and bytes per checkpoint.

For cmommt-paper at N robots (default 10 and 100; "noisy" adds sensor misses, range and
bearing noise and odometry noise, which put random draws into the readings), after some
ticks of varied commands, the world service's ``save_checkpoint`` as a run calls it at each
tick (the world's snapshot, the service's accounts, the record, the pwrite into its slot;
fsync is left out: a run does it at most once a second), in microseconds of this thread's
CPU time (the median over the checkpoints of the best of a few passes), the snapshot alone,
the record's bytes, and what a resume costs (reading the newest slot and loading the world).

``--baseline DIR`` runs the same in a checkout at DIR (e.g. a `git worktree` of main) in a
subprocess, alternating with this one, and adds the ratios this/baseline: the machine is
shared, so absolute microseconds move with its load; a ratio from the same run does less.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import swarm_bus
from world_service import make_world

NOISY = {"world.sensor_noise_range": 20.0, "world.sensor_noise_bearing": 0.05,
         "world.sensor_miss_probability": 0.2, "world.odometry_noise": 3.0}


class _StubBus:
    """What WorldService needs of a bus to checkpoint: every robot's activity seen, as in a lockstep run."""

    swarm_id = "bench"
    prof = None

    def __init__(self, robots):
        self._seen = {f"robot/{r}": (1 << 32) + 40 + i for i, r in enumerate(robots)}

    def seen(self, kind: str) -> dict:
        return dict(self._seen) if kind == "activity" else {}


def case(name: str) -> swarm_bus.Scenario:
    base = swarm_bus.load_scenario(os.path.join(os.path.dirname(__file__), "..", "deploy", "scenarios", "cmommt-paper.toml"))
    robots, _, noisy = name.partition("-")
    sc = base if int(robots) == len(base.robot_ids) else base.scaled("r", int(robots))
    return sc.with_overrides(**NOISY) if noisy == "noisy" else sc


def measure(name: str, warm: int, checkpoints: int) -> dict:
    from world_service._service import WorldService

    sc = case(name)
    rng = np.random.default_rng(3)
    cpu = time.thread_time
    world = make_world(sc)
    with tempfile.TemporaryDirectory() as folder:
        service = WorldService(_StubBus(sc.robot_ids), sc, world, out=folder, monitor_timeout=0, checkpoint_sync=1e9)
        world.reset(sc.seed)
        service._incarnation_start = service.wall()
        save, snap = [], []
        for t in range(warm + checkpoints):
            cmds = {rid: swarm_bus.Command(robot=rid, tick=t, speed=float(rng.uniform(20, 40)),
                                           turn_rate=float(rng.uniform(-0.3, 0.3)), activity_seq=(1 << 32) + t)
                    for rid in sc.robot_ids}
            if t >= warm:
                c0 = cpu()
                service.save_checkpoint(t)
                c1 = cpu()
                world.snapshot()
                c2 = cpu()
                save.append(c1 - c0)
                snap.append(c2 - c1)
            world.step(cmds)
        size = service.checkpoints.bytes
        service.save_checkpoint(warm + checkpoints)
        service.checkpoints.close()
        resume = []
        for _ in range(5):
            fresh = WorldService(_StubBus(sc.robot_ids), sc, make_world(sc), out=folder, monitor_timeout=0)
            c0 = cpu()
            ck = fresh.checkpoints.find(fresh.world.load_snapshot)
            fresh.world.load_snapshot(ck["world"])  # again, as start_resumed does
            fresh.world.observe()  # the resumed tick's messages
            resume.append(cpu() - c0)
            assert fresh.world.observe() == world.observe(), "the resumed world's tick differs"
    return {"checkpoint_us": statistics.median(save) * 1e6, "snapshot_us": statistics.median(snap) * 1e6,
            "checkpoint_bytes": size, "resume_us": min(resume) * 1e6}


def run(names, warm: int, checkpoints: int, passes: int) -> dict:
    out = {}
    for name in names:
        runs = [measure(name, warm, checkpoints) for _ in range(passes)]
        out[name] = {k: (runs[0][k] if k == "checkpoint_bytes" else round(min(r[k] for r in runs), 1)) for k in runs[0]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default="10,100,100-noisy", help="robot counts, '-noisy' for noisy sensing (default 10,100,100-noisy)")
    ap.add_argument("--warm", type=int, default=30, help="ticks before the first measured checkpoint (default 30)")
    ap.add_argument("--checkpoints", type=int, default=200, help="checkpoints measured per pass (default 200)")
    ap.add_argument("--passes", type=int, default=3, help="passes; the best is kept (default 3)")
    ap.add_argument("--baseline", default=None, metavar="DIR", help="also in the checkout at DIR, alternating, with ratios")
    a = ap.parse_args()
    names = [c for c in a.cases.split(",") if c]
    for c in names:
        robots, _, kind = c.partition("-")
        if not robots.isdigit() or int(robots) < 1 or kind not in ("", "noisy"):
            ap.error(f"case {c!r}: a robot count, optionally with '-noisy'")
    if not a.baseline:
        print(json.dumps({"per_checkpoint": run(names, a.warm, a.checkpoints, a.passes), "warm_ticks": a.warm,
                          "checkpoints": a.checkpoints, "passes": a.passes}))
        return
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cmd = [sys.executable, os.path.abspath(__file__), "--cases", a.cases, "--warm", str(a.warm),
           "--checkpoints", str(a.checkpoints), "--passes", "1"]
    runs: dict[str, list[dict]] = {"this": [], "baseline": []}
    for _ in range(a.passes):  # alternate, so that a change in the machine's load hits both
        for which, root in (("baseline", os.path.abspath(a.baseline)), ("this", here)):
            done = subprocess.run(cmd, cwd=root, env=dict(os.environ, PYTHONPATH=root), capture_output=True, text=True)
            if done.returncode:
                sys.exit(f"{which} run failed: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else done.returncode}")
            runs[which].append(json.loads(done.stdout)["per_checkpoint"])
    merged = {w: {n: {k: min(r[n][k] for r in rs) for k in rs[0][n]} for n in rs[0]} for w, rs in runs.items()}
    ratio = {n: {k: round(merged["this"][n][k] / merged["baseline"][n][k], 3) for k in merged["this"][n]
                 if merged["baseline"][n][k]} for n in merged["this"]}
    print(json.dumps({"per_checkpoint": merged["this"], "baseline_per_checkpoint": merged["baseline"],
                      "ratio_to_baseline": ratio, "baseline": os.path.abspath(a.baseline),
                      "baseline_commit": _commit(a.baseline), "commit": _commit(here), "warm_ticks": a.warm,
                      "checkpoints": a.checkpoints, "passes": a.passes}))


def _commit(root: str) -> str | None:
    done = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return done.stdout.strip() or None


if __name__ == "__main__":
    main()
