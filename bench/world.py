"""World core throughput: prints JSON {"ticks_per_s", "batched_robot_steps_per_s", ...}.

ticks_per_s: one CMOMMT world, 10 robots and 10 targets (the fixed scenario),
physics and sensing with both 16-sector rings, in-process (CmommtCore.step).
batched_robot_steps_per_s: 64 such worlds stepped together (BatchedCmommt),
counted as robots x worlds x steps per second. Also the message-level
World.step (Truth and Sensors objects built) for reference.
Each figure is the best of a few repeats (the machine is shared and noisy); the
cpu_* figures divide by this process's CPU time instead of wall time.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

import swarm_bus
from world_service import BatchedCmommt, CmommtCore, CmommtParams, make_world


def best_rate(fn, iterations: int, repeats: int = 5, timer=time.perf_counter) -> float:
    best = 0.0
    for _ in range(repeats):
        t0 = timer()
        fn(iterations)
        dt = timer() - t0
        best = max(best, iterations / dt)
    return best


def main() -> None:
    robots, targets, worlds = 10, 10, 64
    params = CmommtParams(robots=robots, targets=targets)
    rng = np.random.default_rng(0)

    single = CmommtCore(params)
    single.reset(1)
    speeds = rng.uniform(0, 40, (256, 1, robots))
    turns = rng.uniform(-0.5, 0.5, (256, 1, robots))

    def run_single(n: int) -> None:
        for i in range(n):
            single.step(speeds[i & 255], turns[i & 255])

    batched = BatchedCmommt(params, worlds=worlds)
    batched.reset(list(range(worlds)))
    bspeeds = rng.uniform(0, 40, (16, worlds, robots))
    bturns = rng.uniform(-0.5, 0.5, (16, worlds, robots))

    def run_batched(n: int) -> None:
        for i in range(n):
            batched.step(bspeeds[i & 15], bturns[i & 15])

    world = make_world(swarm_bus.parse_scenario({"world": {"targets": targets}, "robots": [{"name": "r", "count": robots}]}))
    world.reset(1)
    cmds = {rid: swarm_bus.Command(robot=rid, tick=0, speed=30.0, turn_rate=0.1) for rid in world.possible_agents}

    def run_world(n: int) -> None:
        for _ in range(n):
            world.step(cmds)

    run_single(500)
    run_batched(50)
    ticks_per_s = best_rate(run_single, 5000)
    batched_steps_per_s = best_rate(run_batched, 300) * worlds * robots
    world_ticks_per_s = best_rate(run_world, 500, repeats=3)
    # the same per CPU second of this process: less sensitive to other work on a shared machine
    cpu_ticks_per_s = best_rate(run_single, 5000, timer=time.process_time)
    cpu_batched = best_rate(run_batched, 300, timer=time.process_time) * worlds * robots
    print(json.dumps({
        "ticks_per_s": round(ticks_per_s),
        "batched_robot_steps_per_s": round(batched_steps_per_s),
        "message_level_world_ticks_per_s": round(world_ticks_per_s),
        "cpu_ticks_per_s": round(cpu_ticks_per_s), "cpu_batched_robot_steps_per_s": round(cpu_batched),
        "robots": robots, "targets": targets, "batched_worlds": worlds,
        "numpy": np.__version__, "python": sys.version.split()[0],
    }))


if __name__ == "__main__":
    main()
