"""Run one scenario both ways (real processes under `swarm up` lockstep, and deploy/sim.py
in-process) and list every difference: cmommt.A, detections, suspicions, and each truth tick.

Also the hypothesis strategy of random fault schedules the replay property test draws from
(every kind, ``join`` and ``router`` included). ``EXTRA_KINDS`` is the hook for kinds added later: a kind
registered there with a drawing function is drawn like the built-in ones.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from hypothesis import strategies as st

from tests.helpers import run_swarm_up

# A small, fast base: 5 robots, 4 targets, a 2500 arena so that robots meet and hear each
# other; rho 2/s and tau 1.5 s so that a few hundred ticks hold several broadcast periods.
BASE = {
    "name": "chaos-replay", "mode": "lockstep", "seed": 7, "tick_seconds": 0.1,
    "world": {"kind": "cmommt", "arena_radius": 2500.0, "sensing_range": 1000.0, "targets": 4},
    "robots": [{"name": "r", "count": 5, "controller": "a-cmommt"}],
    "alliance": {"tau": 1.5, "rho": 2.0},
    "bus": {"lease_ms": 1000},
    "monitor": {"plots": False},
}
ROBOTS = [f"r{i}" for i in range(5)]

# kind -> function(draw, robots, ticks) -> a list of fault tables (a kind may need two: pause and resume)
EXTRA_KINDS: dict[str, Callable] = {}


def scenario_raw(faults: list[dict], ticks: int, seed: int = 7, **extra) -> dict:
    raw = json.loads(json.dumps(BASE))
    raw.update(ticks=ticks, seed=seed, faults=faults)
    for dotted, v in extra.items():
        node = raw
        parts = dotted.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = v
    return raw


# --- the strategy ------------------------------------------------------------
def _at(draw, ticks: int) -> int:
    return draw(st.integers(1, ticks - 2))


def _robot(draw, robots) -> str:
    return draw(st.sampled_from(robots))


def _some(draw, robots, min_size=1) -> list[str]:
    return draw(st.lists(st.sampled_from(robots), min_size=min_size, max_size=len(robots), unique=True))


def _process_fault(kind):
    def draw_it(draw, robots, ticks):
        f = {"at": _at(draw, ticks), "kind": kind, "target": _robot(draw, robots)}
        if kind in ("kill", "stop", "pause") and draw(st.booleans()):
            f["duration"] = draw(st.integers(1, max(1, ticks // 2)))
        return [f]
    return draw_it


def _replace(draw, robots, ticks):
    return [{"at": _at(draw, ticks), "kind": "replace", "target": _robot(draw, robots),
             "params": {"controller": draw(st.sampled_from(["a-cmommt", "local", "random"]))}}]


def _pause_resume(draw, robots, ticks):
    at = _at(draw, ticks)
    target = _robot(draw, robots)
    return [{"at": at, "kind": "pause", "target": target},
            {"at": draw(st.integers(at, ticks - 1)), "kind": "resume", "target": target}]


def _links(draw, robots) -> tuple[str, dict]:
    """(target, params) of a loss or latency fault: some senders heard by some robots, or (one
    draw in three each) every sender (the world's sensors too) or every receiver (the world
    hearing commands too): in lockstep each sensors and command link is decided per tick."""
    target = "" if draw(st.integers(0, 2)) == 0 else ",".join(_some(draw, robots))
    params: dict = {} if draw(st.integers(0, 2)) == 0 else {"dst": _some(draw, robots)}
    return target, params


def _loss(draw, robots, ticks):
    target, params = _links(draw, robots)
    if draw(st.booleans()):
        params["probability"] = draw(st.sampled_from([0.1, 0.3, 0.6, 1.0]))
    else:
        params["burst"] = {"p_enter": draw(st.sampled_from([0.05, 0.2])), "p_exit": draw(st.sampled_from([0.2, 0.5])),
                           "loss_bad": 0.9, "loss_good": 0.0}
    f = {"at": _at(draw, ticks), "kind": "loss", "target": target, "params": params}
    if draw(st.booleans()):
        f["duration"] = draw(st.integers(1, ticks))
    return [f]


def _latency(draw, robots, ticks):
    target, params = _links(draw, robots)
    params.update(latency=draw(st.integers(1, 8)), jitter=draw(st.sampled_from([0, 0, 2])))
    f = {"at": _at(draw, ticks), "kind": "latency", "target": target, "params": params}
    if draw(st.booleans()):
        f["duration"] = draw(st.integers(1, ticks))
    return [f]


def _partition(draw, robots, ticks):
    members = draw(st.permutations(robots))
    cut = draw(st.integers(1, len(robots) - 1))
    f = {"at": _at(draw, ticks), "kind": "partition",
         "params": {"groups": [list(members[:cut]), list(members[cut:])], "oneway": draw(st.booleans())}}
    if draw(st.booleans()):
        f["duration"] = draw(st.integers(1, ticks))
    return [f]


def _heal(draw, robots, ticks):
    return [{"at": _at(draw, ticks), "kind": "heal"}]


def _degrade(draw, robots, ticks):
    params = draw(st.sampled_from([{"max_speed": 10.0}, {"sensing_range": 300.0}, {"stuck": True},
                                   {"sensor_miss_probability": 0.5}]))
    f = {"at": _at(draw, ticks), "kind": "degrade", "target": _robot(draw, robots), "params": params}
    if draw(st.booleans()):
        f["duration"] = draw(st.integers(1, ticks))
    return [f]


def _router(draw, robots, ticks):
    # a kill of the router process for restart_after wall seconds (0 = a restart of it)
    return [{"at": _at(draw, ticks), "kind": "router", "params": {"restart_after": draw(st.sampled_from([0.0, 0.5, 1.5]))}}]


def _join(draw, robots, ticks):
    # the target is absent from tick 0 (Scenario.joining_ids) and starts at `at`
    return [{"at": _at(draw, ticks), "kind": "join", "target": _robot(draw, robots)}]


KINDS: dict[str, Callable] = {
    "kill": _process_fault("kill"), "stop": _process_fault("stop"), "pause": _process_fault("pause"),
    "pause-resume": _pause_resume, "restart": _process_fault("restart"), "replace": _replace,
    "loss": _loss, "latency": _latency, "partition": _partition, "heal": _heal, "degrade": _degrade,
    "join": _join, "router": _router,
}
# A SIGSTOPped process cannot reconnect: paused across a router outage, a robot misses the
# ImpairmentControls sent before its resume (docs/architecture.md "Router faults"), so the
# strategy does not draw a pause into a schedule with a router fault.
PAUSES = ("pause", "pause-resume")


@st.composite
def fault_schedules(draw, ticks: int, robots=ROBOTS, max_faults: int = 4, kinds: list[str] | None = None):
    table = {**KINDS, **EXTRA_KINDS}
    names = kinds or sorted(table)
    out: list[dict] = []
    joined: set[str] = set()
    drawn = [draw(st.sampled_from(names)) for _ in range(draw(st.integers(1, max_faults)))]
    if "router" in drawn:
        drawn = [k for k in drawn if k not in PAUSES] or ["router"]
    for name in drawn:
        for f in table[name](draw, robots, ticks):
            if f["kind"] == "join":  # a scenario lets a robot join once
                if f["target"] in joined:
                    continue
                joined.add(f["target"])
            out.append(f)
    return out


# --- running both ways -------------------------------------------------------
def run_up(raw: dict, out: Path, *flags: str, timeout: float = 240) -> tuple[int, str]:
    """`swarm up` of `raw` into out/up; `flags` are more of its command line (e.g. --router)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenario.json"
    path.write_text(json.dumps(raw))
    return run_swarm_up(str(path), "--out", str(out / "up"), *flags, timeout=timeout)


def up_truths(run_dir: Path) -> dict[int, dict]:
    from monitor import read_records

    out = {}
    for rec in read_records(run_dir / "trace.rec"):
        if rec.get("rec") == "truth":
            m = {k: v for k, v in rec["m"].items() if k not in ("k", "src", "seq")}
            out[m["tick"]] = m
    return out


def run_sim(raw: dict) -> tuple[dict, list[dict]]:
    """(report, truths as field maps) of the in-process run."""
    from deploy._simcmd import _seed_report
    from deploy.sim import simulate
    from swarm_bus import parse_scenario

    sc = parse_scenario(raw)
    run = simulate(sc)
    report, _ = _seed_report(run, sc, sc.seed)
    return report, [t.to_fields() for t in run.truths]


def _liveness_view(report: dict) -> dict:
    s = report.get("suspicions", {})
    return {k: s.get(k) for k in ("false", "true", "false_by_pair", "true_by_pair", "detection_latency_s")}


def differences(raw: dict, tmp: Path, *up_flags: str) -> list[str]:
    """Everything in which the two runs of `raw` differ ([] = an exact replay)."""
    code, text = run_up(raw, tmp, *up_flags)
    if code != 0:
        return [f"swarm up exited {code}: {text[-2000:]}"]
    up = json.loads((tmp / "up" / "report.json").read_text())
    sim, sim_truths = run_sim(raw)
    diffs = []
    if up["cmommt"]["A"] != sim["cmommt"]["A"]:
        diffs.append(f"cmommt.A up {up['cmommt']['A']} sim {sim['cmommt']['A']}")
    for key in ("detections", "undetected"):
        a = [{k: v for k, v in d.items() if k != "latency_seconds"} for d in up[key]]
        b = [{k: v for k, v in d.items() if k != "latency_seconds"} for d in sim[key]]
        if a != b:
            diffs.append(f"{key} up {a} sim {b}")
    if _liveness_view(up) != _liveness_view(sim):
        diffs.append(f"suspicions up {_liveness_view(up)} sim {_liveness_view(sim)}")
    upt = up_truths(tmp / "up")
    if sorted(upt) != list(range(len(sim_truths))):
        diffs.append(f"truth ticks up {len(upt)} (missing {sorted(set(range(len(sim_truths))) - set(upt))[:10]}) "
                     f"sim {len(sim_truths)}")
    for t, s in enumerate(sim_truths):
        u = upt.get(t)
        if u is not None and u != s:
            fields = [k for k in s if u.get(k) != s.get(k)]
            diffs.append(f"first truth difference at tick {t}: fields {fields}")
            break
    if up["world"].get("deadline_misses"):
        diffs.append(f"world deadline misses: {up['world']['deadline_misses_per_robot']} "
                     "(the world went on without a command: no exact replay)")
    return diffs
