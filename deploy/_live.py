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

The first three are monitor/foxglove.py's, which `swarm trace --mcap` writes too: one
Foxglove layout (docs/foxglove-layout.json) opens a live run and a recording alike.

Scene units: metres in Foxglove's 3D panel; `--scale` metres per arena unit
(default 0.001: the CMOMMT disc of radius 5000 is 10 m across). Needs the
optional `foxglove-sdk` (`pip install 'alliance-swarm[live]'`).
"""

from __future__ import annotations

import sys
import threading

import swarm_bus
from monitor.foxglove import JSON_TOPICS, FractionTopic, json_schema, motivation_message, scene_update
from monitor.foxglove import observed_fraction, scene_spheres  # noqa: F401  (the live view's pure parts)
from swarm_bus import Activity, Event, Truth, keys
from swarm_bus.runtime import install_stop_signals

JSON_OBJECT = {"type": "object"}
# /scene, /observed_fraction and /motivation are monitor.foxglove's, which the MCAP export writes too
SCHEMAS = {**JSON_TOPICS, "/faults": JSON_OBJECT, "/events": JSON_OBJECT}


class LiveView:
    def __init__(self, scale: float, arena_radius: float | None, context=None):
        import foxglove
        from foxglove.channels import SceneUpdateChannel

        self.fg = foxglove
        self.scale, self.arena_radius = scale, arena_radius
        self.scene = SceneUpdateChannel("/scene", context=context)
        def schema(topic: str):
            if topic not in JSON_TOPICS:
                return SCHEMAS[topic]
            name, encoding, data = json_schema(topic)  # named as the recording names it
            return foxglove.Schema(name=name, encoding=encoding, data=data)

        self.json = {t: foxglove.Channel(t, schema=schema(t), message_encoding="json", context=context) for t in SCHEMAS}
        self.lock = threading.Lock()
        self.fraction = FractionTopic()

    def on_truth(self, truth: Truth, key: str) -> None:
        with self.lock:
            msg = self.fraction.message(truth)
        self.json["/observed_fraction"].log(msg)
        self.scene.log(scene_update(truth, self.scale, self.arena_radius))

    def on_activity(self, act: Activity, key: str) -> None:
        self.json["/motivation"].log(motivation_message(act))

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
    install_stop_signals(lambda _signum: stop.set())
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
