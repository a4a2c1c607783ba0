"""Benchmark: the whole swarm in lockstep against two bare Zenoh skeletons, in one run.

For each N (default 10, 30, 100), back to back so that the machine's load hits both alike:

- **skeleton**: a hub (this process: a Zenoh router session, as `swarm up`'s launcher is)
  and N client processes. Per tick the hub puts one ~300-byte msgpack message to each
  process's own key; each answers with one ~300-byte message from its callback; the
  hub starts the next tick when all N answers are in. Nothing else: no validation, no
  world, no monitor. This is the bus-bound ceiling of a lockstep swarm of N on this
  machine.
- **protocol skeleton** (bench/protocol_skeleton.py): the same hub and N robot clients plus a
  monitor client, carrying the swarm's own lockstep traffic and nothing else: sensors and
  command per robot-tick, a (300 + 9N)-byte activity broadcast from every robot to every
  teammate and the monitor every 10 ticks (all on the same tick), each robot answering tick
  t from its main loop only once it holds every teammate broadcast of t-1, and one truth
  per tick. The floor of this protocol in Python + Zenoh: where the stack's time goes
  beyond it is the stack's own work.
- **whole stack**: `swarm up cmommt-paper --scale r=N --ticks T` (lockstep, default
  security), ticks/s as the world counts them (its ticking wall time, start-up
  excluded), with SWARM_PROFILE on for robot/r0, the world and the monitor (a few
  clock reads per tick), so the JSON says where each one's time goes per tick.

    .venv/bin/python bench/scale.py [--n 10,30,100] [--ticks 10=400,30=200,100=100] [--out FILE]
    .venv/bin/python bench/scale.py --n 10 --no-write     # a quick look, nothing written

Prints one JSON object; `ratio_to_skeleton` per N is stack ticks/s over echo skeleton ticks/s,
`ratio_to_protocol_skeleton` over the protocol skeleton's.
With --out (default bench/results/scale.json) it is also written there and the README's
performance table is regenerated (bench/perf_table.py).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import uuid
from pathlib import Path

import protocol_skeleton

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
PY = sys.executable
PAYLOAD_BYTES = 300
DEFAULT_TICKS = {10: 400, 30: 200, 100: 100}


# --- the machine ---------------------------------------------------------------
def loadavg() -> list[float]:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return []


def machine() -> dict:
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = 0
    try:
        mem = int(Path("/proc/meminfo").read_text().split()[1]) // 1024
    except (OSError, ValueError, IndexError):
        pass
    from importlib.metadata import version

    return {"cpus": os.cpu_count(), "cpu_model": model, "mem_mb": mem, "kernel": platform.release(),
            "python": platform.python_version(), "eclipse-zenoh": version("eclipse-zenoh"),
            "msgspec": version("msgspec"), "numpy": version("numpy"),
            "note": "shared machine: other work ran beside this benchmark; compare ratios, not absolute figures"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# --- the skeleton ----------------------------------------------------------------
def skeleton_child(args: argparse.Namespace) -> int:
    """One skeleton process: answer every tick message on its key with one message."""
    import msgpack
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    stop = threading.Event()
    import signal

    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    me = args.skeleton_child
    with zenoh.open(conf) as session:
        pub = session.declare_publisher(f"skel/{args.sid}/c/{me}", congestion_control=zenoh.CongestionControl.BLOCK)
        pad = b"x" * (PAYLOAD_BYTES - 40)

        def on_tick(sample) -> None:
            m = msgpack.unpackb(sample.payload.to_bytes())
            pub.put(msgpack.packb({"robot": me, "tick": m["tick"], "pad": pad}))

        sub = session.declare_subscriber(f"skel/{args.sid}/s/{me}", on_tick)
        token = session.liveliness().declare_token(f"skel/{args.sid}/alive/{me}")
        parent = os.getppid()
        while not stop.wait(0.2) and os.getppid() == parent:
            pass
        token.undeclare()
        sub.undeclare()
    return 0


def run_skeleton(n: int, ticks: int, warmup: int = 20) -> dict:
    import msgpack
    import zenoh

    sid = uuid.uuid4().hex[:8]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    procs: list[subprocess.Popen] = []
    cond = threading.Condition()
    state = {"tick": -1, "answers": 0, "alive": set()}
    with zenoh.open(conf) as session:
        def on_answer(sample) -> None:
            m = msgpack.unpackb(sample.payload.to_bytes())
            with cond:
                if m["tick"] == state["tick"]:
                    state["answers"] += 1
                    if state["answers"] == n:
                        cond.notify()

        def on_alive(sample) -> None:
            with cond:
                name = str(sample.key_expr).rsplit("/", 1)[-1]
                (state["alive"].add if sample.kind == zenoh.SampleKind.PUT else state["alive"].discard)(name)
                cond.notify()

        subs = [session.declare_subscriber(f"skel/{sid}/c/*", on_answer),
                session.liveliness().declare_subscriber(f"skel/{sid}/alive/*", on_alive, history=True)]
        pubs = [session.declare_publisher(f"skel/{sid}/s/{i}", congestion_control=zenoh.CongestionControl.BLOCK)
                for i in range(n)]
        t_start = time.monotonic()
        try:
            for i in range(n):
                procs.append(subprocess.Popen([PY, __file__, "--skeleton-child", str(i), "--sid", sid,
                                               "--connect", endpoint], stdin=subprocess.DEVNULL))
            with cond:
                if not cond.wait_for(lambda: len(state["alive"]) >= n, 300 - (time.monotonic() - t_start)):
                    raise TimeoutError(f"skeleton: {len(state['alive'])}/{n} processes live after 300 s")
            startup = time.monotonic() - t_start
            pad = b"y" * (PAYLOAD_BYTES - 40)
            t0 = 0.0
            for tick in range(warmup + ticks):
                if tick == warmup:
                    t0 = time.perf_counter()
                with cond:
                    state["tick"], state["answers"] = tick, 0
                for i, p in enumerate(pubs):
                    p.put(msgpack.packb({"robot": i, "tick": tick, "pad": pad}))
                with cond:
                    while state["answers"] < n:
                        if not cond.wait(10.0):
                            raise TimeoutError(f"skeleton: tick {tick} unanswered ({state['answers']}/{n})")
            wall = time.perf_counter() - t0
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            for s in subs:
                s.undeclare()
    return {"ticks": ticks, "wall_s": round(wall, 3), "ticks_per_s": round(ticks / wall, 1),
            "startup_s": round(startup, 2)}


# --- the whole stack ---------------------------------------------------------------
def run_stack(n: int, ticks: int, mode: str = "lockstep", extra_args: list[str] | None = None,
              profile_only: str = "robot/r0,world,monitor", keep: str | None = None, timeout: float = 3600) -> dict:
    """`swarm up cmommt-paper --scale r=N`; returns the world's figures and the profiles."""
    work = Path(tempfile.mkdtemp(prefix=f"scale{n}-"))
    out, prof = work / "run", work / "profile"
    env = dict(os.environ, SWARM_PROFILE=str(prof), SWARM_PROFILE_ONLY=profile_only)
    import copy

    import swarm_bus

    # cmommt-paper as shipped but for its end-of-run plots (minutes of matplotlib for 100 robots;
    # nothing of the ticking)
    raw = copy.deepcopy(swarm_bus.load_scenario("cmommt-paper").raw)
    raw.setdefault("monitor", {})["plots"] = False
    scenario_file = work / "cmommt-paper.json"
    swarm_bus.dump_scenario(swarm_bus.parse_scenario(raw), scenario_file)
    argv = [PY, "-m", "deploy.cli", "up", str(scenario_file), "--scale", f"r={n}", "--ticks", str(ticks),
            "--time-mode", mode, "--out", str(out), *(extra_args or [])]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0, t0_unix = time.monotonic(), time.time()
    try:
        done = subprocess.run(argv, cwd=ROOT, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, timeout=timeout)
        wall = time.monotonic() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        world = json.loads((out / "world.json").read_text()) if (out / "world.json").exists() else {}
        report = json.loads((out / "report.json").read_text()) if (out / "report.json").exists() else {}
        profiles = {}
        for f in sorted(prof.glob("*.json")) if prof.exists() else []:
            profiles[f.stem] = json.loads(f.read_text())
        first_tick = (profiles.get("world") or {}).get("first_tick_unix")
        res = {
            "exit_code": done.returncode, "outcome": report.get("outcome"),
            "problems": [p.get("code") for p in report.get("problems", []) if isinstance(p, dict)],
            "ticks": world.get("ticks_run"), "ticks_per_s": world.get("ticks_per_s"),
            "world_wall_s": world.get("wall_seconds"), "deadline_misses": world.get("deadline_misses"),
            "observed_fraction": (report.get("cmommt") or {}).get("observed_fraction"),
            "startup_s": round(first_tick - t0_unix, 2) if first_tick else None,
            "launcher_wall_s": round(wall, 2),
            "cpu_s_all_processes": round((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime), 2),
            "profiles": profiles,
        }
        if done.returncode != 0:
            res["launcher_tail"] = done.stdout.decode(errors="replace")[-3000:]
        res["world_summary"] = {k: world.get(k) for k in ("deadline_misses_per_robot", "late_commands_per_robot",
                                                          "commands_missing_per_robot") if world.get(k)}
        return res
    finally:
        if keep:
            shutil.copytree(work, Path(keep) / f"n{n}-{mode}", dirs_exist_ok=True)
        shutil.rmtree(work, ignore_errors=True)


def summarize_profile(p: dict) -> dict:
    """The per-tick figures of one process's profile (microseconds), without the raw detail."""
    keep = ("ticks", "wall_us_per_tick", "cpu_us_per_tick", "main_thread_cpu_us_per_tick", "threads_cpu_us_per_tick",
            "rusage_per_tick", "sections_us_per_tick",
            "section_calls_per_tick", "counts_per_tick", "memory", "samples", "cprofile_top")
    return {k: p[k] for k in keep if k in p}


def parse_ticks(text: str) -> dict[int, int]:
    out = dict(DEFAULT_TICKS)
    for part in filter(None, (t.strip() for t in text.split(","))):
        n, _, t = part.partition("=")
        out[int(n)] = int(t)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="10,30,100", help="robot counts, comma separated (default 10,30,100)")
    ap.add_argument("--ticks", default="", help="ticks per N, e.g. 10=400,30=200,100=100 (those are the defaults)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "scale.json"))
    ap.add_argument("--no-write", action="store_true", help="print only")
    ap.add_argument("--keep", default=None, help="copy each stack run's folder and profiles here")
    ap.add_argument("--skip-skeleton", action="store_true", help="the stack only (no ratios)")
    ap.add_argument("--skeleton-child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--sid", default="", help=argparse.SUPPRESS)
    ap.add_argument("--connect", default="", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.skeleton_child is not None:
        return skeleton_child(args)
    ticks = parse_ticks(args.ticks)
    result: dict = {"bench": "scale", "scenario": "cmommt-paper --scale r=N, lockstep, default security, "
                                                "monitor.plots off (end-of-run only)",
                    "skeleton": f"router hub + N client processes, one {PAYLOAD_BYTES}-byte msgpack message each way "
                                "per tick, answered from the Zenoh callback",
                    "protocol_skeleton": "router hub + N robot clients + a monitor client: sensors and command per "
                                         "robot-tick, a (300 + 9N)-byte activity from every robot to every teammate "
                                         "and the monitor every 10 ticks, each robot answering tick t from its main "
                                         "loop once it holds every teammate broadcast of t-1, one truth per tick "
                                         "(bench/protocol_skeleton.py)",
                    "machine": machine(), "by_n": {}}
    for n in [int(x) for x in args.n.split(",") if x.strip()]:
        t = ticks.get(n, max(50, 4000 // n))
        entry: dict = {"ticks": t, "loadavg_before": loadavg()}
        if not args.skip_skeleton:
            entry["skeleton"] = run_skeleton(n, t)
            entry["protocol_skeleton"] = protocol_skeleton.run(n, t)
        entry["loadavg_between"] = loadavg()
        stack = run_stack(n, t, keep=args.keep)
        profiles = stack.pop("profiles")
        entry["stack"] = stack
        entry["loadavg_after"] = loadavg()
        if not args.skip_skeleton and stack.get("ticks_per_s"):
            entry["ratio_to_skeleton"] = round(stack["ticks_per_s"] / entry["skeleton"]["ticks_per_s"], 3)
            entry["ratio_to_protocol_skeleton"] = round(
                stack["ticks_per_s"] / entry["protocol_skeleton"]["ticks_per_s"], 3)
        entry["profile"] = {name: summarize_profile(p) for name, p in profiles.items()}
        result["by_n"][str(n)] = entry
        print(f"N={n}: stack {stack.get('ticks_per_s')} ticks/s, skeleton "
              f"{(entry.get('skeleton') or {}).get('ticks_per_s')} ticks/s, ratio {entry.get('ratio_to_skeleton')}, "
              f"protocol skeleton {(entry.get('protocol_skeleton') or {}).get('ticks_per_s')} ticks/s, ratio "
              f"{entry.get('ratio_to_protocol_skeleton')}, load {entry['loadavg_after']}", file=sys.stderr)
    result["ratio_to_skeleton"] = {n: e.get("ratio_to_skeleton") for n, e in result["by_n"].items()}
    result["ratio_to_protocol_skeleton"] = {n: e.get("ratio_to_protocol_skeleton") for n, e in result["by_n"].items()}
    return write_result(result, args)


def write_result(result: dict, args) -> int:
    """Print the JSON and, unless --no-write, keep it at --out and regenerate the README's
    performance table from it (scale.py and realtime.py both end here)."""
    text = json.dumps(result, indent=2)
    print(text)
    if not args.no_write:
        Path(args.out).write_text(text + "\n")
        import perf_table

        perf_table.main([])
    return 0


if __name__ == "__main__":
    sys.exit(main())
