"""An outsider on a run's hub: a client session with no part in the run, speaking our codec.

    python -m tests.security.outsider --connect ENDPOINT --swarm-id SID --at-tick T --attacks a,b,... --out FILE

It waits for the world's clock to reach tick T, then writes each attack's messages
straight onto the run's keys (session.put of encoded bytes: the envelope, src and seq
included, is whatever the attack says), and writes FILE: {"fired_at": tick, "sent": {attack: n}}.
Attacks are what issue 13 lists; `ATTACKS` says what each sends.
"""

from __future__ import annotations

import argparse
import json
import threading
import time

import msgpack
import zenoh

from swarm_bus import (
    SCHEMA_VERSION, Activity, BarrierAck, ClockMessage, Command, ImpairmentControl, ProcessControl, SessionOptions, Sensors, Truth,
    WorldControl, decode, encode, keys, open_session,
)

FAR = 10_000  # ticks ahead


def attacks(sid: str, now: int, truth: Truth | None) -> dict[str, list[tuple[str, bytes]]]:
    """attack name -> [(key, payload)], built at tick `now` (the latest clock heard)."""
    t = now + 1
    ids = ["r0", "r1", "r2"]
    out: dict[str, list[tuple[str, bytes]]] = {
        # the victim's src and a far-future tick: would hold r0's command slot for the rest of the run
        "future_command": [(keys.command(sid, "r0"), encode(Command(robot="r0", tick=now + FAR, speed=40.0), src="robot/r0", seq=7))],
        "supervisor_kill_cli": [(keys.supervisor_control(sid), encode(ProcessControl(action="kill", target="robot/r1"), src="cli", seq=1))],
        "clock_end": [
            (keys.clock(sid), encode(ClockMessage(tick=now, time=0.0, phase="end"), src="cli", seq=1)),
            (keys.clock(sid), encode(ClockMessage(tick=now + FAR, time=0.0, phase="end"), src="world", seq=10**9)),
        ],
        "world_stop": [(keys.world_control(sid), encode(WorldControl(op="stop", tick=now), src="monitor", seq=10**9))],
        "forged_ack": [
            (keys.barrier_ack(sid), encode(BarrierAck(tick=now + FAR, applied=[{"kind": "kill", "target": "r1", "tick": now + FAR}]),
                                           src="monitor", seq=10**9)),
            (keys.barrier_ack(sid), encode(BarrierAck(tick=t, applied=[{"kind": "kill", "target": "r1", "tick": t}]), src="cli", seq=1)),
        ],
        "forged_truth": [
            (keys.truth(sid), encode(Truth(tick=t, time=0.0, robot_ids=ids, poses=[[0, 0, 0]] * 3, alive=[True] * 3,
                                           targets=[[0, 0]], observing=[[0]] * 3), src="cli", seq=1)),
            (keys.truth(sid), encode(Truth(tick=now + FAR, time=0.0, robot_ids=ids, poses=[[0, 0, 0]] * 3, alive=[True] * 3,
                                           targets=[[0, 0]], observing=[[0]] * 3), src="world", seq=10**9)),
        ],
        "huge_truth": [(keys.truth(sid), encode(Truth(tick=t, time=0.0, robot_ids=[f"x{i}" for i in range(20_000)]),
                                                src="world", seq=10**9 + 1))],
        "huge_incarnation": [(keys.activity(sid, "r1"), encode(Activity(robot="r1", tick=now, time=0.0, incarnation=10**6),
                                                             src="robot/r1", seq=(10**6 << 32) + 1))],
        "future_sensors": [(keys.sensors(sid, "r2"), encode(Sensors(robot="r2", tick=now + FAR, time=0.0, pose=[0, 0, 0],
                                                                    sensing_range=1000.0), src="world", seq=10**9))],
        "impairment": [
            (keys.impairment(sid), encode(ImpairmentControl(op="set", rules=[{"id": "cut", "block": True}], tick=t), src="cli", seq=1)),
            (keys.impairment(sid), encode(ImpairmentControl(op="set", rules=[{"id": "cut", "block": True}], tick=now + FAR),
                                          src="monitor", seq=10**9)),
        ],
        # raw bytes: the codec, not the outsider's own encoder, must refuse it
        "wrong_applied": [(keys.barrier_ack(sid), msgpack.packb({"v": SCHEMA_VERSION, "k": "barrier_ack", "src": "monitor", "seq": 10**9 + 1,
                                                                 "tick": t, "applied": ["kill", {"kind": 3}]}))],
        "never_due": [(keys.activity(sid, "r1"), encode(Activity(robot="r1", tick=now + FAR + i, time=0.0),
                                                      src="robot/r1", seq=10**8 + i)) for i in range(200)],
        # --- only the transport's ACL stops these (they look exactly like the real sender's) ---
        "acl_supervisor_kill_monitor": [(keys.supervisor_control(sid), encode(ProcessControl(action="kill", target="monitor", request=5),
                                                                             src="monitor", seq=10**9))],
        "acl_clock_end": [(keys.clock(sid), encode(ClockMessage(tick=now, time=0.0, phase="end"), src="world", seq=10**9 + 7))],
    }
    if truth is not None:  # a copy of a real truth with the score changed: a second truth for the same tick
        forged = Truth(tick=truth.tick, time=truth.time, robot_ids=truth.robot_ids, poses=truth.poses, alive=truth.alive,
                       targets=truth.targets, observing=[list(range(len(truth.targets)))] * len(truth.robot_ids))
        out["acl_truth_duplicate"] = [(keys.truth(sid), encode(forged, src="world", seq=truth.seq))]
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--swarm-id", required=True)
    ap.add_argument("--at-tick", type=int, default=40)
    ap.add_argument("--attacks", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    wanted = [a for a in args.attacks.split(",") if a]
    sid = args.swarm_id
    now = [-1]
    last_truth: list = [None]
    reached = threading.Event()

    def on_clock(sample) -> None:
        try:
            m = decode(sample.payload.to_bytes())
        except Exception:
            return
        if isinstance(m, ClockMessage) and m.src == "world" and m.phase in ("barrier", "tick"):
            now[0] = max(now[0], m.tick)
            if now[0] >= args.at_tick:
                reached.set()

    def on_truth(sample) -> None:
        try:
            m = decode(sample.payload.to_bytes())
        except Exception:
            return
        if isinstance(m, Truth) and m.src == "world" and m.tick >= args.at_tick:
            last_truth[0] = last_truth[0] or m

    opts = SessionOptions(mode="client", connect=[args.connect], connect_timeout_ms=-1)
    sent: dict[str, int] = {}
    with open_session(opts) as session:
        subs = [session.declare_subscriber(keys.all_clocks(sid), on_clock), session.declare_subscriber(keys.truth(sid), on_truth)]
        if not reached.wait(120):
            json.dump({"fired_at": None, "sent": {}}, open(args.out, "w"))
            return 1
        fired_at = now[0]
        deadline = time.monotonic() + 5
        while "acl_truth_duplicate" in wanted and last_truth[0] is None and time.monotonic() < deadline:
            time.sleep(0.01)
        built = attacks(sid, fired_at, last_truth[0])
        for name in wanted:
            for key, payload in built[name]:
                # BLOCK, as the project's own publishers: DROP loses a few percent of a burst on
                # this kind of machine (ZENOH_NOTES.md), and the tests count every refusal exactly
                session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                sent[name] = sent.get(name, 0) + 1
        time.sleep(0.5)  # let the samples leave before the session closes
        for s in subs:
            s.undeclare()
    with open(args.out, "w") as f:
        json.dump({"fired_at": fired_at, "sent": sent}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
