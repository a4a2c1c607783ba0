"""Monitor + the real world service (python -m world_service) over real zenoh.

Stand-ins in the test process hold the robots' liveliness tokens (they never send
commands; the world's short lockstep deadline moves on) and answer as the supervisor.
"""

import threading

import pytest

from monitor import read_records
from swarm_bus import Bus, ProcessControl, ProcessReport, SessionOptions, dump_scenario, keys, open_session, parse_scenario

pytestmark = pytest.mark.integration


def run_once(tmp_path, spawn, port, sid, name):
    scn = parse_scenario({"name": "mw", "seed": 11, "ticks": 12, "robots": [{"name": "r", "count": 3}],
                          "world": {"targets": 4, "lockstep_deadline": 0.01, "start_timeout": 10, "arena_radius": 1500},
                          "monitor": {"plots": False},
                          "faults": [{"at": 5, "kind": "kill", "target": "r1"},
                                     {"at": 7, "kind": "degrade", "target": "r2", "params": {"max_speed": 1}, "duration": 2}]})
    d = tmp_path / name
    d.mkdir()
    dump_scenario(scn, d / "scenario.json")
    ep = f"tcp/127.0.0.1:{port}"
    seen = threading.Event()
    with open_session(SessionOptions(listen=[ep])) as session:
        sup = Bus(session, sid, "supervisor", listen_impairment_control=False)
        try:
            def on_control(msg, key):
                threading.Thread(target=sup.publish, args=(keys.supervisor_report(sid),
                                 ProcessReport(target=msg.target, event="done", request=msg.request))).start()

            sup.subscribe(keys.supervisor_control(sid), on_control, expect=ProcessControl)
            sup.watch_alive(lambda n, a: seen.set() if n == "monitor" and a else None)
            sup.declare_alive("supervisor")
            flags = ["--swarm-id", sid, "--connect", ep, "--listen", "tcp/127.0.0.1:0"]
            mon = spawn("monitor", "--scenario", str(d / "scenario.json"), "--out", str(d), *flags, name=f"monitor-{name}")
            assert seen.wait(15), spawn.log(mon)
            # kept referenced: a dropped token object is undeclared
            tokens = [sup.session.liveliness().declare_token(keys.liveliness(sid, "robot", r)) for r in ("r0", "r1", "r2")]
            world = spawn("world_service", "--scenario", str(d / "scenario.json"), *flags, name=f"world-{name}")
            assert mon.wait(timeout=40) == 0, spawn.log(mon) + spawn.log(world)
            world.wait(timeout=10)
            for tok in tokens:
                tok.undeclare()
        finally:
            sup.close()
    return d


def truth_records(d):
    return [r["m"] for r in read_records(d / "trace.rec") if r["rec"] == "truth"]


def test_kill_at_tick_t_is_dead_at_t_and_reruns_replay(tmp_path, spawn, port, swarm_id):
    from tests.helpers import free_port

    d1 = run_once(tmp_path, spawn, port, swarm_id, "a")
    truths = truth_records(d1)
    ticks = [t["tick"] for t in truths]
    assert ticks[:12] == list(range(12))
    r1 = truths[0]["robot_ids"].index("r1")
    assert [t["alive"][r1] for t in truths[:12]] == [True] * 5 + [False] * 7  # dead from tick 5 exactly
    faults = [r["fault"] for r in read_records(d1 / "trace.rec") if r["rec"] == "fault"]
    assert [(f["kind"], f["tick"]) for f in faults] == [("kill", 5), ("degrade", 7), ("restore", 9)]

    d2 = run_once(tmp_path, spawn, free_port(), swarm_id + "b", "b")
    strip = lambda ms: [{k: v for k, v in m.items() if k not in ("src", "seq")} for m in ms]
    assert strip(truth_records(d2)) == strip(truths)  # same seed, same schedule: the same truth, tick by tick
