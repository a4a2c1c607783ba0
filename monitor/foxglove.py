"""The Foxglove topics of a run, one definition for the live view (`swarm live`) and the
recording (`swarm trace --mcap`), so that a layout made on one opens the other:

| topic | what | schema |
|---|---|---|
| `/scene` | robots (spheres, grey when dead) and targets (red) at their true poses, the arena's rim | foxglove.SceneUpdate (protobuf) |
| `/observed_fraction` | per tick: `tick`, `time`, `fraction` observed, `running_mean` (A/n so far), `robots_alive` | JSON |
| `/motivation` | per activity broadcast: `robot`, `tick`, `time`, `behaviour`, `threshold`, `motivation` (set -> level) | JSON |

The JSON topics need nothing; `/scene` needs foxglove-sdk (its protobuf SceneUpdate).
"""

from __future__ import annotations

import json
import math

from swarm_bus import Activity, Truth

SCENE_TOPIC = "/scene"
OBSERVED_FRACTION_SCHEMA = {"type": "object", "properties": {
    "tick": {"type": "integer"}, "time": {"type": "number"}, "fraction": {"type": "number"},
    "running_mean": {"type": "number"}, "robots_alive": {"type": "integer"}}}
MOTIVATION_SCHEMA = {"type": "object", "properties": {
    "robot": {"type": "string"}, "tick": {"type": "integer"}, "time": {"type": "number"},
    "behaviour": {"type": "string"}, "threshold": {"type": "number"},
    "motivation": {"type": "object", "additionalProperties": {"type": "number"}}}}
JSON_TOPICS = {"/observed_fraction": OBSERVED_FRACTION_SCHEMA, "/motivation": MOTIVATION_SCHEMA}
# the schema names both advertise (the SDK would otherwise make up a new one per channel)
SCHEMA_NAMES = {"/observed_fraction": "alliance_swarm.ObservedFraction", "/motivation": "alliance_swarm.Motivation"}


def json_schema(topic: str) -> tuple[str, str, bytes]:
    """(name, encoding, data) of a JSON topic's schema, the same live and recorded."""
    return SCHEMA_NAMES[topic], "jsonschema", json.dumps(JSON_TOPICS[topic]).encode()
DEFAULT_SCALE = 0.001  # scene metres per arena unit: the CMOMMT disc of radius 5000 is 10 m across


def observed_fraction(truth: Truth) -> float:
    """Fraction of targets inside some alive robot's sensing range (a row of B(t) per robot)."""
    if not truth.targets:
        return 0.0
    seen = set()
    for alive, row in zip(truth.alive, truth.observing):
        if alive:
            seen.update(row)
    return len(seen) / len(truth.targets)


class FractionTopic:
    """/observed_fraction messages, the running mean kept across them."""

    def __init__(self) -> None:
        self.total = 0.0
        self.n = 0

    def message(self, truth: Truth) -> dict:
        frac = observed_fraction(truth)
        self.total += frac
        self.n += 1
        return {"tick": truth.tick, "time": truth.time, "fraction": frac, "running_mean": self.total / self.n,
                "robots_alive": sum(truth.alive)}


def motivation_message(act: Activity) -> dict:
    return {"robot": act.robot, "tick": act.tick, "time": act.time, "behaviour": act.behaviour,
            "threshold": act.threshold, "motivation": dict(act.motivation)}


def scene_spheres(truth: Truth, scale: float) -> list[tuple[str, float, float, tuple[float, float, float, float], float]]:
    """(id, x m, y m, rgba, diameter m) of every robot and target: the pure part of /scene."""
    out = []
    for rid, pose, alive in zip(truth.robot_ids, truth.poses, truth.alive):
        colour = (0.1, 0.5, 1.0, 1.0) if alive else (0.5, 0.5, 0.5, 0.6)
        out.append((f"robot/{rid}", pose[0] * scale, pose[1] * scale, colour, 150 * scale))
    for j, (x, y) in enumerate(truth.targets):
        out.append((f"target/{j}", x * scale, y * scale, (0.9, 0.1, 0.1, 1.0), 100 * scale))
    return out


def scene_update(truth: Truth, scale: float, arena_radius: float | None):
    """The /scene message of one truth (a foxglove.messages.SceneUpdate; needs foxglove-sdk)."""
    from foxglove import messages as m

    def sphere(x, y, rgba, d):
        return m.SpherePrimitive(pose=m.Pose(position=m.Vector3(x=x, y=y, z=0.0),
                                             orientation=m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
                                 size=m.Vector3(x=d, y=d, z=d), color=m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]))

    entities = [m.SceneEntity(frame_id="arena", id=ident, spheres=[sphere(x, y, rgba, d)])
                for ident, x, y, rgba, d in scene_spheres(truth, scale)]
    if arena_radius:
        r = arena_radius * scale
        rim = [m.Point3(x=r * math.cos(2 * math.pi * k / 64), y=r * math.sin(2 * math.pi * k / 64), z=0.0)
               for k in range(65)]
        entities.append(m.SceneEntity(frame_id="arena", id="arena", lines=[m.LinePrimitive(
            type=m.LinePrimitiveLineType.LineStrip, points=rim, thickness=0.02,
            color=m.Color(r=0.6, g=0.6, b=0.6, a=1.0))]))
    return m.SceneUpdate(entities=entities)


def scene_schema():
    """(name, encoding, data) of /scene's schema, exactly what the live channel advertises."""
    from foxglove import messages as m

    s = m.SceneUpdate.get_schema()
    return s.name, s.encoding, bytes(s.data)
