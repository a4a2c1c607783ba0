"""The robot brain's CPU per tick (RobotBrain.on_sensors and what it calls), in-process.

Prints JSON. Each case builds the brains as ``swarm sim`` does (deploy.sim.simulate on
cmommt-paper scaled to N robots) and runs a few hundred ticks with on_sensors wrapped by a
thread_time clock: ``brain_us_per_robot_tick`` is the brain's CPU per robot-tick after a
warm-up (the world, delivery and scoring are not counted).

``--baseline DIR`` runs the same cases with the code of another checkout (e.g. an export
of main: ``git archive main | tar -x -C DIR``) in child processes, alternated with this
tree's, and reports ``ratio`` = this tree / baseline per N (the machine is shared: the
best of ``--repeats`` runs of each, interleaved, so a load spike hits both sides alike).

``--hashes`` prints, per guard case (cmommt-paper at N = 10/30/100, cmommt-chaos, the
boxpush scenarios, a-cmommt's weight rules, predictive_range, covered_search, local and
learned-forces), a sha256 of everything the run produced: every truth, every broadcast,
every command and the score. With ``--baseline DIR`` the same for DIR and ``identical``.

``--callgrind`` counts instructions (valgrind --tool=callgrind, repeatable on a loaded
machine) of ten robots' brains (r0 and nine more spread over the team) replaying the
inputs they got in a simulate run (their sensors and the broadcasts delivered to them,
recorded first): instructions of on_activity and
on_sensors per robot-tick after the warm-up (a replay of the warm-up ticks alone is subtracted).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _use_root(root: str | None) -> None:
    """Import the project from `root` (a baseline checkout) instead of the installed one."""
    if root:
        sys.path.insert(0, os.path.abspath(root))


def _scenario(n: int, name: str = "cmommt-paper", overrides: dict | None = None):
    import swarm_bus

    sc = swarm_bus.load_scenario(name)
    if n:
        sc = sc.scaled("r", n)
    if overrides:
        sc = sc.with_overrides(**overrides)
    return sc


# --- timing ------------------------------------------------------------------
def time_brain(n: int, ticks: int, warmup: int) -> dict:
    from deploy.sim import simulate
    from robot_agent import RobotBrain

    total = [0, 0]  # ns, robot-ticks (after the warm-up)
    inner = RobotBrain.on_sensors
    clock_ns = time.thread_time_ns

    def on_sensors(self, msg):
        t0 = clock_ns()
        out = inner(self, msg)
        if msg.tick >= warmup:
            total[0] += clock_ns() - t0
            total[1] += 1
        return out

    RobotBrain.on_sensors = on_sensors
    try:
        t0 = time.thread_time()
        simulate(_scenario(n), ticks=ticks, keep_truths=False)
        whole = time.thread_time() - t0
    finally:
        RobotBrain.on_sensors = inner
    return {"n": n, "ticks": ticks, "robot_ticks": total[1],
            "brain_us_per_robot_tick": total[0] / 1e3 / max(1, total[1]),
            "whole_sim_s": whole}


# --- trace hashes ------------------------------------------------------------
def guard_cases() -> dict[str, tuple]:
    """name -> (scenario, N to scale r to (0: as shipped), overrides, ticks)."""
    ac = "controllers.a-cmommt."
    cases = {
        "paper-n10": ("cmommt-paper", 10, {}, 400),
        "paper-n30": ("cmommt-paper", 30, {}, 300),
        "paper-n100": ("cmommt-paper", 100, {}, 200),
        "chaos": ("cmommt-chaos", 0, {}, 700),
        "closer-n30": ("cmommt-paper", 30, {ac + "weight_rule": "closer"}, 300),
        "count-n30": ("cmommt-paper", 30, {ac + "weight_rule": "count"}, 300),
        "shared-n30": ("cmommt-paper", 30, {ac + "weight_rule": "shared"}, 300),
        "predictive-n30": ("cmommt-paper", 30, {ac + "predictive_range": 2000.0}, 300),
        "predictive-closer-n100": ("cmommt-paper", 100, {ac + "predictive_range": 1800.0,
                                                         ac + "weight_rule": "closer"}, 120),
        "covered-n30": ("cmommt-paper", 30, {ac + "covered_search": 0.5}, 300),
        "local-n30": ("cmommt-paper", 30, {"robots[0].controller": "local"}, 300),
        "learned-n30": ("cmommt-paper", 30, {"robots[0].controller": "learned-forces"}, 300),
        "gossip-n30": ("cmommt-paper", 30, {"alliance.liveness": "gossip"}, 300),
    }
    for f in sorted(os.listdir(os.path.join(ROOT, "deploy", "scenarios"))):
        if f.startswith("boxpush"):
            cases[f[:-5]] = (f[:-5], 0, {}, 600)
    return cases


def trace_hash(name: str, n: int, overrides: dict, ticks: int) -> str:
    from deploy.sim import simulate
    from robot_agent import RobotBrain
    from swarm_bus import encode

    h = hashlib.sha256()
    inner = RobotBrain.on_sensors

    def on_sensors(self, msg):
        cmd, acts = inner(self, msg)
        h.update(encode(cmd))
        return cmd, acts

    RobotBrain.on_sensors = on_sensors
    try:
        run = simulate(_scenario(n, name, overrides), ticks=ticks)
    finally:
        RobotBrain.on_sensors = inner
    for truth, acts in zip(run.truths, run.activities):
        h.update(encode(truth))
        for a in acts:
            h.update(encode(a))
    h.update(json.dumps(run.score, sort_keys=True, default=str).encode())
    h.update(json.dumps([run.faults, run.failed], sort_keys=True, default=str).encode())
    return h.hexdigest()


def hashes(only: list[str] | None) -> dict[str, str]:
    out = {}
    for case, (name, n, ov, ticks) in guard_cases().items():
        if only and case not in only:
            continue
        out[case] = trace_hash(name, n, ov, ticks)
    return out


# --- callgrind replay --------------------------------------------------------
def replay_robots(n: int) -> list[str]:
    """The robots whose brains the callgrind replay runs: ten spread over the team (one
    robot alone may see no target for the whole run)."""
    return [f"r{i}" for i in range(0, n, max(1, n // 10))]


def record(n: int, ticks: int, path: str) -> None:
    """Some robots' inputs in a simulate run, in the order the sim handed them over:
    (clock tick, robot, 'a' broadcast delivered | 's' sensors, pickled message)."""
    from deploy.sim import simulate
    from robot_agent import RobotBrain

    robots = set(replay_robots(n))
    log: list = []
    inner_s, inner_a = RobotBrain.on_sensors, RobotBrain.on_activity

    def on_activity(self, msg, now=None):
        if self.id in robots:
            log.append((self.clock.tick, self.id, "a", pickle.dumps(msg)))
        return inner_a(self, msg, now)

    def on_sensors(self, msg):
        if self.id in robots:
            log.append((self.clock.tick, self.id, "s", pickle.dumps(msg)))
        return inner_s(self, msg)

    RobotBrain.on_sensors, RobotBrain.on_activity = on_sensors, on_activity
    try:
        simulate(_scenario(n), ticks=ticks, keep_truths=False)
    finally:
        RobotBrain.on_sensors, RobotBrain.on_activity = inner_s, inner_a
    with open(path, "wb") as f:
        pickle.dump({"n": n, "robots": sorted(robots), "log": log}, f)


def replay(path: str, ticks: int) -> None:
    """The recorded robots' brains, each on its own clock, fed their inputs up to `ticks`."""
    from robot_agent import RobotBrain
    from swarm_bus import SimClock

    with open(path, "rb") as f:
        rec = pickle.load(f)
    sc = _scenario(rec["n"])
    brains = {}
    for rid in rec["robots"]:
        brains[rid] = RobotBrain(sc.robot(rid), sc, SimClock(sc.tick_seconds), sc.seed, 0)
    steps = [(t, brains[rid], kind == "s", pickle.loads(m)) for t, rid, kind, m in rec["log"]]  # all: the same
    for t, brain, sensors, msg in steps:  # work in the warm-up replay that is subtracted
        if t >= ticks:
            break
        brain.clock.on_tick(t)
        if sensors:
            brain.on_sensors(msg)
        else:
            brain.on_activity(msg)


def callgrind_instructions(root: str | None, path: str, ticks: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cg.out")
        cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, __file__,
               "--child-replay", path, "--ticks", str(ticks), "--root", root or THIS]
        # a fixed string hash: dict layouts, and so the instruction count, repeat from run to run
        env = {**os.environ, "PYTHONHASHSEED": "0"}
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        with open(out) as f:
            for line in f:
                if line.startswith("summary:") or line.startswith("totals:"):
                    return int(line.split()[1])
    raise RuntimeError("no callgrind summary")


# --- driver ------------------------------------------------------------------
THIS = ROOT  # the tree measured as "this" (--this)


def _child(args: list[str], root: str | None) -> dict:
    """This script in a child process on the code of `root` (None: --this)."""
    cmd = [sys.executable, __file__, *args, "--root", root or THIS]
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", default="10,30,100", help="team sizes")
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=30)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", help="another checkout to compare against, in the same run")
    ap.add_argument("--this", help="the checkout measured as this one (default: the tree of this script)")
    ap.add_argument("--hashes", action="store_true", help="trace hashes of the guard cases")
    ap.add_argument("--only", help="guard cases, comma separated")
    ap.add_argument("--callgrind", action="store_true", help="instructions per robot-tick of ten brains replaying a run")
    ap.add_argument("--root", help=argparse.SUPPRESS)
    ap.add_argument("--child-time", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--child-hashes", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--child-record", help=argparse.SUPPRESS)
    ap.add_argument("--child-replay", help=argparse.SUPPRESS)
    return ap


def _run_child_part(a: argparse.Namespace, only: list[str] | None) -> bool:
    """The part a child process was started for (--child-*), if it is one; True when done."""
    if a.child_time is not None:
        print(json.dumps(time_brain(a.child_time, a.ticks, a.warmup)))
    elif a.child_hashes:
        print(json.dumps(hashes(only)))
    elif a.child_record:
        record(int(a.n), a.ticks, a.child_record)
        print("{}")
    elif a.child_replay:
        replay(a.child_replay, a.ticks)
    else:
        return False
    return True


def _hash_rows(a: argparse.Namespace, result: dict) -> None:
    mine = _child(["--child-hashes"] + (["--only", a.only] if a.only else []), None)
    result["hashes"] = mine
    if a.baseline:
        base = _child(["--child-hashes"] + (["--only", a.only] if a.only else []), a.baseline)
        result["baseline_hashes"] = base
        result["identical"] = {k: mine[k] == base.get(k) for k in mine}
        result["all_identical"] = all(result["identical"].values())


def _callgrind_rows(a: argparse.Namespace, sizes: list[int]) -> list[dict]:
    rows = []
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            rec = os.path.join(tmp, "rec.pkl")
            _child(["--child-record", rec, "--n", str(n), "--ticks", str(a.ticks)], None)
            row = {"n": n, "ticks": a.ticks}
            for label, root in (("this", None), ("baseline", a.baseline)):
                if label == "baseline" and not root:
                    continue
                zero = callgrind_instructions(root, rec, a.warmup)
                full = callgrind_instructions(root, rec, a.ticks)
                robot_ticks = len(replay_robots(n)) * (a.ticks - a.warmup)
                row[f"{label}_instructions_per_robot_tick"] = (full - zero) / robot_ticks
            if a.baseline:
                row["ratio"] = row["this_instructions_per_robot_tick"] / row["baseline_instructions_per_robot_tick"]
            rows.append(row)
    return rows


def _timing_rows(a: argparse.Namespace, sizes: list[int]) -> list[dict]:
    rows = []
    for n in sizes:
        this, base = [], []
        for _ in range(a.repeats):
            args = ["--child-time", str(n), "--ticks", str(a.ticks), "--warmup", str(a.warmup)]
            this.append(_child(args, None)["brain_us_per_robot_tick"])
            if a.baseline:
                base.append(_child(args, a.baseline)["brain_us_per_robot_tick"])
        row = {"n": n, "ticks": a.ticks, "this_us": min(this), "this_runs": this}
        if a.baseline:
            row.update(baseline_us=min(base), baseline_runs=base, ratio=min(this) / min(base))
        rows.append(row)
    return rows


def main() -> None:
    a = _parser().parse_args()
    _use_root(a.root)
    global THIS
    THIS = os.path.abspath(a.this) if a.this else ROOT
    only = a.only.split(",") if a.only else None
    if _run_child_part(a, only):
        return
    sizes = [int(x) for x in a.n.split(",")]
    result: dict = {"machine": os.uname().nodename, "cpus": os.cpu_count(), "tree": THIS, "baseline": a.baseline}
    if a.hashes:
        _hash_rows(a, result)
    elif a.callgrind:
        result["callgrind"] = _callgrind_rows(a, sizes)
    else:
        result["brain_us_per_robot_tick"] = _timing_rows(a, sizes)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
