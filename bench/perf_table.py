"""Regenerate the README's performance table from bench/results/scale.json (the stack against the echo
and the protocol skeletons) and realtime.json
(and realtime-staggered.json, our broadcast option measured beside the default, when present).

    .venv/bin/python bench/perf_table.py [--check]

The table sits between the README's `<!-- perf-table:begin -->` and `<!-- perf-table:end -->`
markers; bench/scale.py and bench/realtime.py call this after writing their results, so
the table is made from the files, never typed. `--check` exits 1 if the README is stale.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "bench" / "results"
README = ROOT / "README.md"
BEGIN, END = "<!-- perf-table:begin -->", "<!-- perf-table:end -->"


def _load(name: str) -> dict | None:
    path = RESULTS / name
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _us(p: dict | None, key: str = "cpu_us_per_tick") -> str:
    v = (p or {}).get(key)
    return f"{v:,.0f}" if isinstance(v, (int, float)) else "-"


def _verdict(result: dict) -> str:
    """How `swarm up` judged the run: realtime runs missing more than monitor.max_missed_share fail."""
    stack = result.get("stack") or {}
    if stack.get("exit_code") in (None, 0):
        return ""
    codes = ", ".join(c for c in stack.get("problems") or [] if c) or "see report.json"
    return f", so `swarm up` exits {stack.get('exit_code')} ({codes})"


def _misses_and_latency(rt: dict) -> str:
    lat = rt.get("command_latency_ms") or {}
    return (f"{rt.get('deadline_misses')} of {rt.get('robot_ticks')} robot-ticks missed their deadline "
            f"({100 * (rt.get('missed_share') or 0):.2f} %){_verdict(rt)}; command latency (sensors out -> command read, on the world's 10 ms polls) "
            f"p50 {lat.get('p50')} ms, p99 {lat.get('p99')} ms")


def table() -> str:
    lines = [BEGIN, "<!-- made by bench/perf_table.py from bench/results/scale.json and realtime.json; "
             "do not edit by hand -->"]
    scale = _load("scale.json")
    if scale:
        m = scale.get("machine", {})
        lines += [f"Lockstep, `cmommt-paper --scale r=N` against two bare Zenoh skeletons run just before it "
                  f"(`bench/scale.py`; {m.get('cpus')} cores, {m.get('cpu_model', '')}, shared with other work: the "
                  "load average is in the table): the echo skeleton (a hub and N processes, one 300-byte message each "
                  "way per tick) and the protocol skeleton (`bench/protocol_skeleton.py`: the swarm's own lockstep "
                  "traffic and nothing else, sensors and command per robot-tick, a (300 + 9N)-byte activity from "
                  "every robot to every teammate and a monitor every 10 ticks, one truth per tick). Ratio = stack "
                  "over skeleton. CPU columns: microseconds per tick, every thread of the process (robot/r0, the "
                  "world, the monitor).",
                  "",
                  "| N | whole stack ticks/s | echo skeleton ticks/s | ratio | protocol skeleton ticks/s | ratio "
                  "| robot CPU us/tick | world | monitor | start-up s (all live) | robot RSS / PSS MB | load avg |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for n, e in sorted(scale.get("by_n", {}).items(), key=lambda kv: int(kv[0])):
            st, sk, prof = e.get("stack", {}), e.get("skeleton", {}), e.get("profile", {})
            psk = e.get("protocol_skeleton") or {}
            mem = (prof.get("robot-r0") or {}).get("memory", {})
            lines.append(f"| {n} | {st.get('ticks_per_s')} | {sk.get('ticks_per_s')} | {e.get('ratio_to_skeleton')} "
                         f"| {psk.get('ticks_per_s', '-')} | {e.get('ratio_to_protocol_skeleton', '-')} "
                         f"| {_us(prof.get('robot-r0'))} | {_us(prof.get('world'))} | {_us(prof.get('monitor'))} "
                         f"| {st.get('startup_s')} | {mem.get('max_rss_mb')} / {mem.get('pss_mb')} "
                         f"| {(e.get('loadavg_after') or ['-'])[0]} |")
    rt = _load("realtime.json")
    if rt:
        age, mem = rt.get("command_age_ticks") or {}, rt.get("robot_memory_mb") or {}
        lines += ["", f"Realtime (`bench/realtime.py`): {rt.get('robots')} robots at 10 Hz for {rt.get('ticks')} ticks: "
                  f"{_misses_and_latency(rt)}; age of the command used p99 {age.get('p99')} "
                  f"tick(s); all robots live and ticking {rt.get('startup_s')} s after launch; robot RSS "
                  f"{mem.get('max_rss_mb')} MB (PSS {mem.get('pss_mb')} MB); load average "
                  f"{(rt.get('loadavg_after') or ['-'])[0]}."]
    staggered = _load("realtime-staggered.json")
    if staggered:  # our option beside the seed's cadence (bench/realtime.py --set ... --out realtime-staggered.json)
        lines += ["", "The same with `alliance.broadcast_phase = \"staggered\"` (our option, off by default: robot i of N "
                  f"shifts its 1/rho broadcast cadence, first broadcast included, by i/N of the period): "
                  f"{_misses_and_latency(staggered)}; "
                  f"load average {(staggered.get('loadavg_after') or ['-'])[0]}."]
    lines.append(END)
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the README's table is not the results'")
    args = ap.parse_args(argv)
    text = README.read_text()
    if BEGIN not in text or END not in text:
        print(f"README.md has no {BEGIN} ... {END} section", file=sys.stderr)
        return 1
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = head + table() + tail
    if args.check:
        return 0 if new == text else 1
    README.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
