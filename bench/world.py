"""World core throughput: prints JSON {"ticks_per_s", "batched_robot_steps_per_s", ...}.

ticks_per_s: one CMOMMT world, 10 robots and 10 targets (the fixed scenario),
physics and sensing with both 16-sector rings, in-process (CmommtCore.step).
batched_robot_steps_per_s: 64 such worlds stepped together (BatchedCmommt),
counted as robots x worlds x steps per second. Also the message-level
World.step (Truth and Sensors objects built) for reference.
Each figure is the best of a few repeats (the machine is shared and noisy); the
cpu_* figures divide by this process's CPU time instead of wall time.

``--parts``: the world service's serial work per tick, in microseconds of this thread's CPU
time (the median over the ticks of the best of a few passes), part by part, for cmommt-paper
at N = 10, 30, 100 robots: the checkpoint (snapshot, record, write), publishing the tick
(every Sensors and the Truth encoded as the bus would send them; the bus's own put is not in
it), collecting the commands (the main thread's CPU in collect_lockstep while another thread
hands the N commands over as zenoh's callback thread would) and the step (commands resolved, physics, sensing, messages built), and within the step the
readings (core.observe) and the message building. ``--baseline DIR`` runs the same in a checkout
at DIR (e.g. a `git worktree` of main) in a subprocess, alternating with this one, and adds the
ratios this/baseline.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import statistics
import subprocess
import sys
import tempfile
import threading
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


class _StubBus:
    """What WorldService needs of a bus to checkpoint and publish a tick: publish encodes, as
    the real bus does before its put; `seen` lists every robot's activity, as in a lockstep run."""

    swarm_id = "bench"
    prof = None

    def __init__(self, robots):
        self._seen = {f"robot/{r}": (1 << 32) + 40 + i for i, r in enumerate(robots)}
        self.sent_bytes = 0

    def seen(self, kind: str) -> dict:
        return dict(self._seen) if kind == "activity" else {}

    def publish(self, key: str, msg) -> None:
        msg.src, msg.seq = "world", 1
        self.sent_bytes += len(swarm_bus.encode(msg))


def _answer(service, answers: "queue.Queue") -> None:
    """The robots' commands arriving as zenoh's callback thread hands them over, one every
    ~50 us of wall time (they come spread over the robots' compute, not at once)."""
    key = f"swarm/{service.sid}/robot/x/command"
    while True:
        commands = answers.get()
        for c in commands.values():
            time.sleep(50e-6)
            service.inbox.on_command(c, key)
        answers.task_done()


def parts(robots: int, ticks: int, passes: int) -> dict:
    """Per-part CPU microseconds per tick of the world service, in-process (see --parts)."""
    from world_service._service import WorldService

    base = swarm_bus.load_scenario(os.path.join(os.path.dirname(__file__), "..", "deploy", "scenarios", "cmommt-paper.toml"))
    scenario = base if robots == len(base.robot_ids) else base.scaled("r", robots)
    rng = np.random.default_rng(3)
    ids = list(scenario.robot_ids)
    plan = [{rid: swarm_bus.Command(robot=rid, tick=t, speed=float(rng.uniform(20, 40)), turn_rate=float(rng.uniform(-0.3, 0.3)),
                                    activity_seq=(1 << 32) + t)
             for rid in ids} for t in range(ticks)]
    cpu = time.thread_time
    best: dict[str, list[float]] = {}
    size = 0
    for _ in range(passes):
        world = make_world(scenario)
        bus = _StubBus(ids)
        with tempfile.TemporaryDirectory() as folder:
            service = WorldService(bus, scenario, world, out=folder, monitor_timeout=0)
            world.reset(scenario.seed)
            service._incarnation_start = service.wall()
            sample: dict[str, list[float]] = {k: [] for k in ("checkpoint", "publish", "collect", "step", "readings",
                                                              "messages")}
            service.inbox.live = set(ids)
            answers: queue.Queue = queue.Queue()
            threading.Thread(target=_answer, args=(service, answers), daemon=True).start()
            for t in range(ticks):
                service.tick_now = t
                c0 = cpu()
                service.save_checkpoint(t)
                c1 = cpu()
                service.publish_tick(t)
                c2 = cpu()
                answers.put(plan[t])
                service.collect_lockstep(t)
                c5 = cpu()
                answers.join()
                c6 = cpu()
                service.note_sent_activity(plan[t])
                world.step(plan[t])
                c3 = cpu()
                world._observe_core()  # the messages again (the step built them once)
                c4 = cpu()
                sample["checkpoint"].append(c1 - c0)
                sample["publish"].append(c2 - c1)
                sample["collect"].append(c5 - c2)
                sample["step"].append(c3 - c6)
                sample["messages"].append(c4 - c3)
            # the readings on a copy (sensing draws odometry: the run above must not see it)
            twin = make_world(scenario)
            twin.load_snapshot(world.snapshot())
            for _t in range(ticks):
                c0 = cpu()
                twin.core.observe()
                sample["readings"].append(cpu() - c0)
            size = service.checkpoints.bytes
            service.checkpoints.close()
        for k, v in sample.items():
            m = statistics.median(v) * 1e6
            best[k] = best.get(k, []) + [m]
    out = {k: round(min(v), 1) for k, v in best.items()}
    out["tick"] = round(out["checkpoint"] + out["publish"] + out.get("collect", 0.0) + out["step"], 1)
    out["checkpoint_bytes"] = size
    return out


def run_parts(sizes, ticks: int, passes: int) -> dict:
    return {str(n): parts(n, ticks, passes) for n in sizes}


def parts_main(args) -> None:
    sizes = [int(x) for x in args.robots.split(",")]
    if not args.baseline:
        result = run_parts(sizes, args.ticks, args.passes)
        print(json.dumps({"parts_us_per_tick": result, "ticks": args.ticks, "passes": args.passes}))
        return
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    cmd = [sys.executable, os.path.abspath(__file__), "--parts", "--robots", args.robots, "--ticks", str(args.ticks),
           "--passes", "1"]
    runs: dict[str, list[dict]] = {"this": [], "baseline": []}
    for _ in range(args.passes):  # alternate, so that a change in the machine's load hits both
        for name, root in (("baseline", os.path.abspath(args.baseline)), ("this", here)):
            env = dict(os.environ, PYTHONPATH=root)
            done = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, check=True)
            runs[name].append(json.loads(done.stdout)["parts_us_per_tick"])
    merged = {name: {n: {k: min(r[n][k] for r in rs) for k in rs[0][n]} for n in rs[0]} for name, rs in runs.items()}
    ratio = {n: {k: round(merged["this"][n][k] / merged["baseline"][n][k], 3) for k in merged["this"][n]
                 if merged["baseline"][n][k]} for n in merged["this"]}
    print(json.dumps({"parts_us_per_tick": merged["this"], "baseline_parts_us_per_tick": merged["baseline"],
                      "ratio_to_baseline": ratio, "baseline": os.path.abspath(args.baseline), "ticks": args.ticks,
                      "passes": args.passes}))


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", action="store_true", help="the world service's CPU per tick, part by part")
    ap.add_argument("--robots", default="10,30,100", help="team sizes for --parts (default 10,30,100)")
    ap.add_argument("--ticks", type=int, default=200, help="ticks per pass for --parts (default 200)")
    ap.add_argument("--passes", type=int, default=3, help="passes for --parts; the best is kept (default 3)")
    ap.add_argument("--baseline", default=None, metavar="DIR", help="--parts also in the checkout at DIR, with ratios")
    a = ap.parse_args()
    parts_main(a) if a.parts else main()
