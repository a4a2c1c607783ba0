"""A run's trace as MCAP, the recording format Foxglove and the ROS 2 tools read.

One channel per record kind (``/truth``, ``/activity``, ``/command``, ``/fault``,
``/event``, ...), JSON messages with a JSON Schema per channel (the ``jsonschema``
encoding, so a viewer knows every field's type and can plot any of them). The
schema is inferred from the records of that kind themselves, not from the message
classes: it then describes what was recorded, bookkeeping records (barrier,
alive, gap, open, close) included, whichever schema version wrote the trace.

Times: ``log_time`` is the run clock (the record's own ``time`` where it has one,
else its tick x tick seconds, else the run time of the latest record before it
in wall time), so the viewer's timeline is the run's; ``publish_time`` is the
wall clock at which the monitor recorded it.

Beside those raw channels, the topics the live view serves (monitor/foxglove.py): ``/scene``
(foxglove.SceneUpdate), ``/observed_fraction`` and ``/motivation``, built from the recorded
truths and activity by the same code and with the same schemas, so that one Foxglove layout
(docs/foxglove-layout.json) opens a live run and its recording.

Needs the optional ``mcap`` package (``pip install 'alliance-swarm[mcap]'``); ``/scene`` also
needs foxglove-sdk (in that extra too), without which it is left out and said so.
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any, Iterable

MAX_SCHEMA_DEPTH = 6  # deeper values are described as "any value"


class McapMissing(RuntimeError):
    pass


def _json_type(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "boolean"
    if isinstance(v, int):
        return "integer"
    if isinstance(v, float):
        return "number"
    if isinstance(v, str):
        return "string"
    if isinstance(v, (list, tuple)):
        return "array"
    if isinstance(v, dict):
        return "object"
    return "string"  # anything else is written as its text


class SchemaInferrer:
    """A JSON Schema that every value added so far satisfies (types united per field)."""

    def __init__(self, depth: int = 0):
        self.depth = depth
        self.types: set[str] = set()
        self.props: dict[str, SchemaInferrer] = {}
        self.items: SchemaInferrer | None = None

    def add(self, v: Any) -> None:
        t = _json_type(v)
        self.types.add(t)
        if self.depth >= MAX_SCHEMA_DEPTH:
            return
        if t == "object":
            for k, x in v.items():
                self.props.setdefault(str(k), SchemaInferrer(self.depth + 1)).add(x)
        elif t == "array":
            for x in v:
                if self.items is None:
                    self.items = SchemaInferrer(self.depth + 1)
                self.items.add(x)

    def schema(self) -> dict:
        types = set(self.types)
        if {"integer", "number"} <= types:
            types.discard("integer")  # an int is a valid number
        out: dict[str, Any] = {}
        if types and self.depth < MAX_SCHEMA_DEPTH:
            out["type"] = sorted(types)[0] if len(types) == 1 else sorted(types)
        if "object" in types and self.props:
            out["properties"] = {k: p.schema() for k, p in sorted(self.props.items())}
        if "array" in types and self.items is not None:
            out["items"] = self.items.schema()
        return out


def record_payload(rec: dict) -> dict:
    """What a record carries as an MCAP message: a recorded message's own fields (plus
    the key it came on), or the record's fields for the monitor's bookkeeping records."""
    m = rec.get("m")
    if isinstance(m, dict):
        out = dict(m)
        if rec.get("key"):
            out["key"] = rec["key"]
        return out
    return {k: v for k, v in rec.items() if k not in ("rec", "wall")}


def _tick_seconds(records: list[dict], default: float) -> float:
    for rec in records:
        m = rec.get("m")
        if isinstance(m, dict) and rec.get("rec") == "truth":
            tick, t = m.get("tick"), m.get("time")
            if isinstance(tick, int) and tick > 0 and isinstance(t, (int, float)):
                return float(t) / tick
    return default


def run_times(records: list[dict], tick_seconds: float | None = None) -> list[float]:
    """Run-clock seconds of each record (see the module docstring), never below 0."""
    ts = _tick_seconds(records, 0.1) if tick_seconds is None else tick_seconds
    out: list[float] = []
    last_run = 0.0
    for rec in records:
        m = rec.get("m") if isinstance(rec.get("m"), dict) else rec
        own = m.get("time") if isinstance(m, dict) else None
        tick = m.get("tick") if isinstance(m, dict) else None
        if isinstance(own, (int, float)) and not isinstance(own, bool) and (own > 0 or tick == 0):
            run = float(own)
        elif isinstance(tick, int) and not isinstance(tick, bool) and tick >= 0:
            run = tick * ts
        else:
            run = last_run  # an untimed record: at the run time of the latest timed one
        out.append(max(0.0, run))
        last_run = out[-1]
    return out


def scene_available() -> bool:
    try:
        import foxglove.messages  # noqa: F401
    except ImportError:
        return False
    return True


class _LiveTopics:
    """The live view's topics from recorded records: (topic, JSON or protobuf bytes) per record."""

    def __init__(self, writer, scale: float, arena_radius: float | None, scene: bool):
        from .foxglove import JSON_TOPICS, SCENE_TOPIC, FractionTopic, json_schema, scene_schema

        self.scale, self.arena_radius = scale, arena_radius
        self.fraction = FractionTopic()
        self.channels = {}
        for topic in JSON_TOPICS:
            name, encoding, data = json_schema(topic)
            sid = writer.register_schema(name=name, encoding=encoding, data=data)
            self.channels[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        if scene:
            name, encoding, data = scene_schema()
            sid = writer.register_schema(name=name, encoding=encoding, data=data)
            self.channels[SCENE_TOPIC] = writer.register_channel(topic=SCENE_TOPIC, message_encoding="protobuf",
                                                                 schema_id=sid)

    def messages(self, rec: dict) -> list[tuple[str, bytes]]:
        from swarm_bus import Activity, Truth

        from .foxglove import SCENE_TOPIC, motivation_message, scene_update
        from ._replay import message_from_record

        if rec.get("rec") not in ("truth", "activity"):
            return []
        msg = message_from_record(rec)
        if isinstance(msg, Truth):
            out = [("/observed_fraction", json.dumps(self.fraction.message(msg)).encode())]
            if SCENE_TOPIC in self.channels:
                out.append((SCENE_TOPIC, scene_update(msg, self.scale, self.arena_radius).encode()))
            return out
        if isinstance(msg, Activity):
            return [("/motivation", json.dumps(motivation_message(msg)).encode())]
        return []


def to_mcap(records: Iterable[dict], path: str | Path, *, tick_seconds: float | None = None,
            metadata: dict[str, str] | None = None, arena_radius: float | None = None,
            scale: float | None = None) -> Counter:
    """Write `records` (a trace's, in file order) to an MCAP file; returns messages per kind
    (the live view's topics under their names: scene, observed_fraction, motivation).
    `arena_radius`, `scale`: /scene's rim and metres per arena unit, as `swarm live` takes them."""
    from .foxglove import DEFAULT_SCALE

    try:
        from mcap.writer import Writer
    except ImportError:
        raise McapMissing("MCAP export needs the mcap package: pip install 'alliance-swarm[mcap]'") from None
    records = list(records)
    times = run_times(records, tick_seconds)
    kinds: dict[str, SchemaInferrer] = {}
    for rec in records:
        kinds.setdefault(str(rec.get("rec", "?")), SchemaInferrer()).add(record_payload(rec))
    counts: Counter = Counter()
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="alliance-swarm")
        channels = {}
        for kind, inf in sorted(kinds.items()):
            schema = dict(inf.schema(), title=kind)
            schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
            sid = w.register_schema(name=kind, encoding="jsonschema", data=json.dumps(schema).encode())
            channels[kind] = w.register_channel(topic=f"/{kind}", message_encoding="json", schema_id=sid)
        live = _LiveTopics(w, DEFAULT_SCALE if scale is None else scale, arena_radius, scene_available())
        derived = 0
        for i, (rec, run) in enumerate(zip(records, times)):
            kind = str(rec.get("rec", "?"))
            wall = rec.get("wall")
            wall_ns = int(wall * 1e9) if isinstance(wall, (int, float)) and wall > 0 else int(run * 1e9)
            data = json.dumps(record_payload(rec), sort_keys=True, default=str).encode()
            w.add_message(channel_id=channels[kind], log_time=int(run * 1e9), publish_time=wall_ns, data=data,
                          sequence=i)
            counts[kind] += 1
            for topic, payload in live.messages(rec):  # at the run time of the record they come from
                w.add_message(channel_id=live.channels[topic], log_time=int(run * 1e9), publish_time=wall_ns,
                              data=payload, sequence=derived)
                derived += 1
                counts[topic[1:]] += 1
        if metadata:
            w.add_metadata("run", {str(k): str(v) for k, v in metadata.items()})
        w.finish()
    return counts
