"""`swarm trace RUN --mcap FILE`: the mcap reader opens what we write, every recorded
kind is a channel with a JSON schema, and the counts equal the trace's. And `swarm
plot RUN`, which redraws the plots from the same trace."""

from __future__ import annotations

import io
import json
from collections import Counter

import pytest

pytest.importorskip("mcap")
from mcap.reader import make_reader  # noqa: E402

from monitor._mcap import SchemaInferrer, run_times  # noqa: E402
from monitor._record import RecordWriter, scan  # noqa: E402
from monitor._replot import observer_from_run, plot_main  # noqa: E402
from monitor._trace import trace_main  # noqa: E402
from swarm_bus import Activity, Command, Event, Sensors, Truth  # noqa: E402


def msg_record(msg, key: str, wall: float) -> dict:
    m = msg.to_fields()
    m["k"], m["src"], m["seq"] = msg.KIND, msg.src or "world", msg.seq
    return {"rec": msg.KIND, "wall": wall, "key": key, "m": m}


def write_trace(path):
    wall = 1000.0
    with RecordWriter(path) as w:
        w.append({"rec": "open", "wall": wall, "pid": 1, "swarm_id": "s"})
        for t in range(5):
            wall += 0.1
            w.append({"rec": "barrier", "wall": wall, "tick": t})
            w.append(msg_record(Sensors(robot="r0", tick=t, time=t * 0.1, pose=[t, 0.0, 0.5], sensing_range=1000.0,
                                        target_ring=[1000.0] * 16), "swarm/s/robot/r0/sensors", wall))
            w.append(msg_record(Truth(tick=t, time=t * 0.1, robot_ids=["r0"], poses=[[t, 0.0, 0.5]], alive=[True],
                                      targets=[[5.0, 5.0]], observing=[[0]]), "swarm/s/world/truth", wall))
            w.append(msg_record(Command(robot="r0", tick=t, speed=1.0, turn_rate=0.1), "swarm/s/robot/r0/command", wall))
            if t % 2 == 0:
                w.append(msg_record(Activity(robot="r0", tick=t, time=t * 0.1, motivation={"track": 0.1 * t}),
                                    "swarm/s/robot/r0/activity", wall))
        w.append({"rec": "fault", "wall": wall, "tick": 3, "fault": {"kind": "kill", "target": "r0", "at": 3}})
        w.append(msg_record(Event(source="world", name="run_ended", tick=5, time=0.5), "swarm/s/event/world", wall))
        w.append({"rec": "alive", "wall": wall, "process": "robot/r0", "alive": False, "tick": -1})
        w.append({"rec": "close", "wall": wall + 0.1, "reason": "end", "tick": 4})


def read_mcap(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = {s.id: s for s in summary.schemas.values()}
        msgs = [(ch.topic, m.log_time, json.loads(m.data)) for _, ch, m in reader.iter_messages(log_time_order=False)
                if ch.topic not in LIVE_TOPICS]  # the raw channels (the live view's: their own test)
    return channels, schemas, msgs


def test_every_kind_is_a_channel_with_the_traces_counts(tmp_path):
    trace = tmp_path / "trace.rec"
    write_trace(trace)
    out = tmp_path / "run.mcap"
    buf = io.StringIO()
    assert trace_main([str(trace), "--mcap", str(out)], out=buf) == 0
    channels, schemas, msgs = read_mcap(out)
    want = Counter(r["rec"] for r in scan(trace).records)
    assert set(channels) - set(LIVE_TOPICS) == {f"/{k}" for k in want}
    assert Counter(t[1:] for t, _, _ in msgs) == want
    for c in (c for t, c in channels.items() if t not in LIVE_TOPICS):
        s = schemas[c.schema_id]
        assert c.message_encoding == "json" and s.encoding == "jsonschema"
        assert json.loads(s.data)["type"] == "object"
    # a viewer can plot truth.poses[0][0] and activity.motivation.track: the schema says they are numbers
    truth_schema = json.loads(schemas[channels["/truth"].schema_id].data)
    assert truth_schema["properties"]["poses"]["items"]["items"]["type"] == "number"
    act_schema = json.loads(schemas[channels["/activity"].schema_id].data)
    assert act_schema["properties"]["motivation"]["properties"]["track"]["type"] == "number"
    # log times are the run clock: truth of tick t at t x 0.1 s
    assert sorted(lt for t, lt, _ in msgs if t == "/truth") == [int(round(t * 0.1 * 1e9)) for t in range(5)]
    assert [m["tick"] for t, _, m in msgs if t == "/command"] == list(range(5))
    assert "/truth 5" in buf.getvalue()


def test_run_times_use_time_then_tick_then_the_latest_before():
    recs = [{"rec": "open", "wall": 1.0}, {"rec": "barrier", "wall": 2.0, "tick": 3},
            {"rec": "truth", "wall": 2.1, "m": {"tick": 3, "time": 0.3}},
            {"rec": "process_report", "wall": 2.2, "m": {"target": "x"}}]
    assert run_times(recs) == pytest.approx([0.0, 0.3, 0.3, 0.3])


def test_inferred_schema_unites_types():
    inf = SchemaInferrer()
    for v in ({"a": 1, "b": None}, {"a": 2.5, "b": "x", "c": [True]}):
        inf.add(v)
    s = inf.schema()
    assert s["properties"]["a"]["type"] == "number"
    assert s["properties"]["b"]["type"] == ["null", "string"]
    assert s["properties"]["c"]["items"]["type"] == "boolean"


def test_a_file_that_is_not_a_trace_exits_non_zero(tmp_path, capsys):
    bad = tmp_path / "notes.txt"
    bad.write_text("hello, not a trace\n" * 10)
    assert trace_main([str(bad)], out=io.StringIO()) == 2
    assert "not a trace" in capsys.readouterr().err


def test_swarm_trace_prints_times_relative_to_the_run_and_ticks(tmp_path):
    trace = tmp_path / "trace.rec"
    write_trace(trace)
    buf = io.StringIO()
    assert trace_main([str(trace), "--kind", "truth"], out=buf) == 0
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("+0.100s truth") and "tick=0" in lines[0] and "tick=4" in lines[-1]


def test_swarm_plot_from_a_trace_alone(tmp_path, capsys):
    trace = tmp_path / "trace.rec"
    write_trace(trace)
    observer = observer_from_run(tmp_path)
    assert observer.cmommt.ticks == 5 and observer.cmommt.A == 1.0  # the one target seen at every tick
    assert plot_main([str(tmp_path)]) == 0
    assert (tmp_path / "plots" / "observed_fraction.png").stat().st_size > 0
    (tmp_path / "junk").write_bytes(b"junk" * 10)
    assert plot_main([str(tmp_path / "junk")]) == 2 and "not a trace" in capsys.readouterr().err


LIVE_TOPICS = ("/scene", "/observed_fraction", "/motivation")


def protobuf_strings(data: bytes, depth: int = 0) -> list[str]:
    """Every length-delimited field of a protobuf message that is text, nested messages walked:
    a check that the bytes are well-formed protobuf (it raises on a malformed one)."""
    out, i = [], 0

    def varint():
        nonlocal i
        shift = value = 0
        while True:
            b = data[i]
            i += 1
            value |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80:
                return value

    while i < len(data):
        wire = varint() & 7
        if wire == 0:
            varint()
        elif wire == 1:
            i += 8
        elif wire == 5:
            i += 4
        elif wire == 2:
            n = varint()
            chunk, i = data[i:i + n], i + n
            try:
                out.extend(protobuf_strings(chunk, depth + 1) if depth < 8 else [])
            except (IndexError, ValueError):
                pass  # not a message: text or packed numbers
            try:
                text = chunk.decode()
                if text.isprintable() and text:
                    out.append(text)
            except UnicodeDecodeError:
                pass
        else:
            raise ValueError(f"wire type {wire}")
        if i > len(data):
            raise IndexError("past the end")
    return out


def test_the_live_views_topics_are_recorded_with_its_schemas_and_its_messages(tmp_path):
    """`swarm trace --mcap` writes /scene, /observed_fraction and /motivation beside the raw
    channels: the schemas the live view advertises (name, encoding, bytes) and, for the same
    truths and activity, the very messages the live view logs (its output recorded by
    foxglove-sdk's own MCAP sink), so a layout made on a live run opens the recording."""
    foxglove = pytest.importorskip("foxglove")
    from deploy._live import LiveView
    from monitor import message_from_record

    trace = tmp_path / "trace.rec"
    write_trace(trace)
    out = tmp_path / "run.mcap"
    assert trace_main([str(trace), "--mcap", str(out)], out=io.StringIO()) == 0

    # the live view fed the same messages, its channels written by the SDK's own MCAP sink
    ctx = foxglove.Context()
    live_file = tmp_path / "live.mcap"
    writer = foxglove.open_mcap(str(live_file), context=ctx)
    view = LiveView(0.001, 5000.0, context=ctx)
    for rec in scan(trace).records:
        msg = message_from_record(rec)
        if isinstance(msg, Truth):
            view.on_truth(msg, "swarm/s/world/truth")
        elif isinstance(msg, Activity):
            view.on_activity(msg, "swarm/s/robot/r0/activity")
    writer.close()

    def topics_of(path):
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
            encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
            msgs: dict = {}
            for _, ch, m in reader.iter_messages(log_time_order=False):
                msgs.setdefault(ch.topic, []).append(m.data)
        return schemas, encodings, msgs

    ours, our_enc, our_msgs = topics_of(out)
    theirs, their_enc, their_msgs = topics_of(live_file)
    assert {"/truth", "/activity"} <= set(ours)  # the raw channels stay
    for topic in LIVE_TOPICS:
        assert (ours[topic].name, ours[topic].encoding, ours[topic].data) == \
            (theirs[topic].name, theirs[topic].encoding, theirs[topic].data), topic
        assert our_enc[topic] == their_enc[topic]
        assert our_msgs[topic] == their_msgs[topic], topic  # byte for byte what the live view sent
    assert ours["/scene"].name == "foxglove.SceneUpdate" and ours["/scene"].encoding == "protobuf"
    fractions = [json.loads(d) for d in our_msgs["/observed_fraction"]]
    assert [f["tick"] for f in fractions] == list(range(5)) and {f["fraction"] for f in fractions} == {1.0}
    motivations = [json.loads(d) for d in our_msgs["/motivation"]]
    assert [m["motivation"]["track"] for m in motivations] == pytest.approx([0.0, 0.2, 0.4])
    assert {"robot/r0", "target/0", "arena"} <= set(protobuf_strings(our_msgs["/scene"][0]))


def test_the_shipped_foxglove_layout_reads_only_what_live_and_recorded_share():
    """docs/foxglove-layout.json (Foxglove: Layouts -> Import from file): every panel it
    places is configured, and every topic and field it reads is one of the three topics
    the live view serves and the MCAP export writes, with that field in their schema."""
    import re

    from monitor.foxglove import JSON_TOPICS
    from tests.helpers import REPO

    layout = json.loads((REPO / "docs" / "foxglove-layout.json").read_text())
    placed = []

    def walk(node):
        if isinstance(node, str):
            placed.append(node)
        else:
            walk(node["first"])
            walk(node["second"])

    walk(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"])
    read = set()
    for cfg in layout["configById"].values():
        read |= {(t, None) for t in cfg.get("topics", {})}
        for p in cfg.get("paths", []):
            m = re.fullmatch(r"(/\w+)(\{[^}]*\})?\.(\w+)(\.\w+)?", p["value"])
            assert m, p["value"]
            read.add((m.group(1), m.group(3)))
    assert {t for t, _ in read} == set(LIVE_TOPICS)
    for topic, field in read:
        if field is not None:
            assert field in JSON_TOPICS[topic]["properties"], (topic, field)
    assert all("robot" in f for f in [p["value"] for p in layout["configById"]["Plot!motivation"]["paths"]])
    assert layout["globalVariables"]["robot"]
