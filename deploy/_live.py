"""`swarm live --swarm-id SID`: the running swarm served to Foxglove over its WebSocket
protocol (foxglove-sdk's server, on localhost), while `swarm up --live` runs.

It subscribes as an observer (name `cli`; it publishes nothing on the swarm) to the
world's truth, the robots' activity and every event, and logs:

| topic | what | schema |
|---|---|---|
| `/scene` | robots (spheres, grey when dead) and targets (red) at their true poses, the arena's rim | foxglove.SceneUpdate |
| `/observed_fraction` | per tick: `tick`, `time`, `fraction` observed, `running_mean` (A/n so far), `robots_alive` | JSON |
| `/motivation` | per activity broadcast: `robot`, `tick`, `time`, `behaviour`, `threshold`, `motivation` (set -> level) | JSON |
| `/faults` | each fault the monitor applied or refused (its events `fault_*`, `applied`), as the event's fields | JSON |
| `/events` | every event | JSON |

Scene units: metres in Foxglove's 3D panel; `--scale` metres per arena unit
(default 0.001: the CMOMMT disc of radius 5000 is 10 m across). Needs the
optional `foxglove-sdk` (`pip install 'alliance-swarm[live]'`).
"""

from __future__ import annotations

import math
import signal
import sys
import threading

import swarm_bus
from swarm_bus import Activity, Event, Truth, keys

JSON_OBJECT = {"type": "object"}
SCHEMAS = {
    "/observed_fraction": {"type": "object", "properties": {
        "tick": {"type": "integer"}, "time": {"type": "number"}, "fraction": {"type": "number"},
        "running_mean": {"type": "number"}, "robots_alive": {"type": "integer"}}},
    "/motivation": {"type": "object", "properties": {
        "robot": {"type": "string"}, "tick": {"type": "integer"}, "time": {"type": "number"},
        "behaviour": {"type": "string"}, "threshold": {"type": "number"},
        "motivation": {"type": "object", "additionalProperties": {"type": "number"}}}},
    "/faults": JSON_OBJECT,
    "/events": JSON_OBJECT,
}


def observed_fraction(truth: Truth) -> float:
    """Fraction of targets inside some alive robot's sensing range (a row of B(t) per robot)."""
    if not truth.targets:
        return 0.0
    seen = set()
    for alive, row in zip(truth.alive, truth.observing):
        if alive:
            seen.update(row)
    return len(seen) / len(truth.targets)


def scene_spheres(truth: Truth, scale: float) -> list[tuple[str, float, float, tuple[float, float, float, float], float]]:
    """(id, x m, y m, rgba, diameter m) of every robot and target: the pure part of /scene."""
    out = []
    for rid, pose, alive in zip(truth.robot_ids, truth.poses, truth.alive):
        colour = (0.1, 0.5, 1.0, 1.0) if alive else (0.5, 0.5, 0.5, 0.6)
        out.append((f"robot/{rid}", pose[0] * scale, pose[1] * scale, colour, 150 * scale))
    for j, (x, y) in enumerate(truth.targets):
        out.append((f"target/{j}", x * scale, y * scale, (0.9, 0.1, 0.1, 1.0), 100 * scale))
    return out


class LiveView:
    def __init__(self, scale: float, arena_radius: float | None, context=None):
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        self.fg = foxglove
        self.scale, self.arena_radius = scale, arena_radius
        self.scene = SceneUpdateChannel("/scene", context=context)
        self.json = {t: foxglove.Channel(t, schema=s, message_encoding="json", context=context) for t, s in SCHEMAS.items()}
        self.lock = threading.Lock()
        self.fractions: list[float] = []

    def _sphere(self, m, x, y, rgba, d):
        return m.SpherePrimitive(pose=m.Pose(position=m.Vector3(x=x, y=y, z=0.0),
                                             orientation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                                 size=m.Vector3(x=d, y=d, z=d), color=m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))

    def on_truth(self, truth: Truth, key: str) -> None:
        from foxglove import messages as m

        frac = observed_fraction(truth)
        with self.lock:
            self.fractions.append(frac)
            mean = sum(self.fractions) / len(self.fractions)
        self.json["/observed_fraction"].log({"tick": truth.tick, "time": truth.time, "fraction": frac,
                                             "running_mean": mean, "robots_alive": sum(truth.alive)})
        entities = [m.SceneEntity(frame_id="arena", id=ident, spheres=[self._sphere(m, x, y, rgba, d)])
                    for ident, x, y, rgba, d in scene_spheres(truth, self.scale)]
        if self.arena_radius:
            r = self.arena_radius * self.scale
            rim = [m.Point3(x=r * math.cos(2 * math.pi * k / 64), y=r * math.sin(2 * math.pi * k / 64), z=0.0)
                   for k in range(65)]
            entities.append(m.SceneEntity(frame_id="arena", id="arena", lines=[m.LinePrimitive(
                type=m.LinePrimitiveLineType.LineStrip, points=rim, thickness=0.02,
                color=m.Color(r=0.6, g=0.6, b=0.6, a=1.0))]))
        self.scene.log(m.SceneUpdate(entities=entities))

    def on_activity(self, act: Activity, key: str) -> None:
        self.json["/motivation"].log({"robot": act.robot, "tick": act.tick, "time": act.time,
                                      "behaviour": act.behaviour, "threshold": act.threshold,
                                      "motivation": dict(act.motivation)})

    def on_event(self, ev: Event, key: str) -> None:
        fields = ev.to_fields()
        self.json["/events"].log(fields)
        if ev.name.startswith("fault") or ev.name in ("degraded", "restored", "replaced", "robot_left", "robot_joined"):
            self.json["/faults"].log(fields)


NEEDS = "needs foxglove-sdk: pip install 'alliance-swarm[live]'"


def foxglove_missing() -> bool:
    """No usable foxglove-sdk (the [live] extra): `swarm up --live` says so before it starts."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        return True
    return False


# What the view shows under a process's name is what that process's own key carried: a payload
# naming another process (the ACL lets each put only on its own keys) is refused.
def truth_check(msg: Truth, key: str) -> str | None:
    return None if msg.src == "world" else "not from the world"


def activity_check(msg: Activity, key: str) -> str | None:
    own = f"robot/{msg.robot}"
    return None if msg.src == own and key.endswith(f"/{own}/activity") else "src or key is not the robot's own"


def event_check(msg: Event, key: str) -> str | None:
    who = keys.event_process(key)
    return None if who is not None and msg.source == msg.src == who else "source is not its key's process"


def _add_live(sub) -> None:
    p = sub.add_parser("live", description="Serve a running swarm to Foxglove (WebSocket, localhost)")
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--port", type=int, default=8765, help="WebSocket port (default 8765; 0 = any free one)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default localhost only)")
    p.add_argument("--scale", type=float, default=0.001, help="scene metres per arena unit")
    p.add_argument("--arena-radius", type=float, default=5000.0, help="arena radius drawn in the scene (0 = none)")
    swarm_bus.add_session_arguments(p)
    p.set_defaults(func=live_main)


VERBS = {"live": _add_live}


def live_main(args) -> int:
    try:
        keys.check_chunk(args.swarm_id, "swarm id")
        options = swarm_bus.options_from_args(args)
        import foxglove  # noqa: F401
    except ValueError as e:
        print(f"swarm live: {e}", file=sys.stderr)
        return 2
    except ImportError:
        print(f"swarm live: {NEEDS}", file=sys.stderr)
        return 2
    import foxglove

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    view = LiveView(args.scale, args.arena_radius or None)
    server = foxglove.start_server(name=f"swarm {args.swarm_id}", host=args.host, port=args.port)
    print(f"swarm live: Foxglove WebSocket on ws://{args.host}:{server.port} (swarm {args.swarm_id})", flush=True)
    try:
        with swarm_bus.open_bus(options, args.swarm_id, "cli") as bus:
            sid = args.swarm_id
            bus.subscribe(keys.truth(sid), view.on_truth, expect=Truth, check=truth_check)
            bus.subscribe(keys.all_activity(sid), view.on_activity, expect=Activity, check=activity_check)
            bus.subscribe(keys.all_events(sid), view.on_event, expect=Event, check=event_check)
            stop.wait()
    finally:
        server.stop()
    return 0
