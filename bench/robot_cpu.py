"""A robot process's CPU per robot-tick in the whole lockstep stack, this tree against another
checkout in the same run (`--process world` or `monitor`: that process's per tick instead).

Each run is `swarm up cmommt-paper --scale r=N --ticks T` (bench/scale.py's run_stack, plots
off) with SWARM_PROFILE on for robot/r0 alone: its CPU per tick over every thread
(``cpu_us_per_tick``: the process's CPU clock), the main thread's, each thread's, and the
main loop's sections. ``--baseline DIR`` (e.g. ``git archive main | tar -x -C DIR``) runs the
same with DIR's code, alternated with this tree's run by run, so that the shared machine's
load hits both alike; ``ratio`` is this tree's median over the baseline's median per N.

    .venv/bin/python bench/robot_cpu.py --baseline /tmp/old --n 10,30 --repeats 3

Prints one JSON object. CPU, not wall: the other sessions' load stretches the wall clock.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEFAULT_TICKS = {10: 400, 30: 200, 100: 100}
KEPT = ("cpu_us_per_tick", "main_thread_cpu_us_per_tick", "threads_cpu_us_per_tick", "rusage_per_tick",
        "sections_us_per_tick")


def one_run(root: Path, n: int, ticks: int, process: str = "robot/r0") -> dict:
    """`process`'s profile of one stack run with the code of `root` (in a child: its imports)."""
    code = ("import json, sys; sys.path[:0] = [sys.argv[1], sys.argv[1] + '/bench']; import scale; "
            "r = scale.run_stack(int(sys.argv[2]), int(sys.argv[3]), profile_only=sys.argv[4]); "
            "p = r['profiles'].get(sys.argv[4].replace('/', '-'), {}); "
            "print(json.dumps({'exit_code': r['exit_code'], 'ticks_per_s': r['ticks_per_s'], "
            f"**{{k: p.get(k) for k in {KEPT!r}}}}}))")
    env = dict(os.environ, PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", code, str(root), str(n), str(ticks), process], cwd=root, env=env,
                         stdout=subprocess.PIPE, check=True)
    return json.loads(out.stdout.decode().strip().splitlines()[-1])


def _median_row(runs: list[dict]) -> dict:
    ok = [r for r in runs if r["exit_code"] == 0 and r["cpu_us_per_tick"]]
    if not ok:
        return {"runs": runs}
    mid = sorted(ok, key=lambda r: r["cpu_us_per_tick"])[len(ok) // 2]  # one whole run: its threads add up
    return {"cpu_us_per_tick": mid["cpu_us_per_tick"], "cpu_us_per_tick_runs": [r["cpu_us_per_tick"] for r in runs],
            "median_run": mid}


def _fail(message: str) -> None:
    print(f"robot_cpu: {message}", file=sys.stderr)
    sys.exit(2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", default="10,30", help="robot counts, comma separated (default 10,30)")
    ap.add_argument("--ticks", type=int, default=0, help="ticks per run (default 400 at N=10, 200 at 30, 100 at 100)")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each tree per N, alternated (default 3)")
    ap.add_argument("--baseline", default=None, help="another checkout to compare against, in the same run")
    ap.add_argument("--out", default=None, help="also write the JSON here (e.g. bench/results/robot_cpu.json)")
    ap.add_argument("--process", default="robot/r0",
                    help="the process profiled: robot/<id>, world or monitor (default robot/r0)")
    a = ap.parse_args()
    if a.repeats < 1:
        _fail("--repeats must be 1 or more")
    try:
        sizes = [int(x) for x in a.n.split(",") if x.strip()]
    except ValueError:
        _fail(f"--n {a.n!r}: robot counts, comma separated")
    if a.baseline and not (Path(a.baseline) / "bench" / "scale.py").is_file():
        _fail(f"--baseline {a.baseline}: not a checkout of this project (no bench/scale.py)")
    load_before = list(os.getloadavg())
    trees = [("this", ROOT)] + ([("baseline", Path(a.baseline).resolve())] if a.baseline else [])
    rows = []
    for n in sizes:
        ticks = a.ticks or DEFAULT_TICKS.get(n, 100)
        runs: dict[str, list] = {label: [] for label, _ in trees}
        for i in range(a.repeats):
            for label, root in (trees if i % 2 == 0 else trees[::-1]):  # alternate who goes first
                runs[label].append(one_run(root, n, ticks, a.process))
        row = {"n": n, "ticks": ticks, **{label: _median_row(r) for label, r in runs.items()}}
        if a.baseline and "cpu_us_per_tick" in row["this"] and "cpu_us_per_tick" in row["baseline"]:
            row["ratio"] = round(row["this"]["cpu_us_per_tick"] / row["baseline"]["cpu_us_per_tick"], 3)
        rows.append(row)
    text = json.dumps({"bench": "robot_cpu", "command": " ".join(["bench/robot_cpu.py", *sys.argv[1:]]), "process": a.process,
                       "tree": str(ROOT), "baseline": a.baseline, "cpus": os.cpu_count(),
                       "loadavg_before": load_before, "loadavg_after": list(os.getloadavg()), "rows": rows}, indent=1)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")


if __name__ == "__main__":
    main()
