"""Record framing: a torn tail is detected and skipped at every cut, never misread."""

import io
import json

from monitor._record import HEADER_SIZE, RecordWriter, frame, scan, scan_bytes
from monitor._trace import trace_main


def records(n):
    return [{"rec": "truth", "wall": 1.5 + i, "m": {"tick": i, "poses": [[i, 2.0, 0.1]], "s": "x" * i}} for i in range(n)]


def test_roundtrip_and_fsync(tmp_path):
    path = tmp_path / "t.rec"
    now = [0.0]
    w = RecordWriter(path, fsync_interval=1.0, clock=lambda: now[0])
    recs = records(5)
    for r in recs[:3]:
        w.append(r)
    assert w.fsyncs == 0
    now[0] = 1.0
    w.append(recs[3])  # the interval has passed: synced at this append
    assert w.fsyncs == 1
    w.append(recs[4])
    w.close()
    assert w.fsyncs == 2  # and at the end
    res = scan(path)
    assert res.records == recs and res.clean


def test_cut_at_every_byte_offset_of_the_last_record():
    recs = records(4)
    whole = b"".join(frame(r) for r in recs)
    start_last = len(whole) - len(frame(recs[-1]))
    for cut in range(start_last, len(whole)):
        res = scan_bytes(whole[:cut])
        assert res.records == recs[:-1], cut
        assert res.torn_tail_bytes == cut - start_last
        assert res.corrupt_skipped == 0
    assert scan_bytes(whole).records == recs


def test_flipped_byte_in_middle_is_skipped_not_misread():
    recs = records(3)
    frames = [frame(r) for r in recs]
    data = bytearray(b"".join(frames))
    data[len(frames[0]) + HEADER_SIZE + 3] ^= 0xFF  # corrupt the payload of record 1
    res = scan_bytes(bytes(data))
    assert res.records == [recs[0], recs[2]] and res.corrupt_skipped == 1


def test_reopen_cuts_torn_tail_and_appends(tmp_path):
    path = tmp_path / "t.rec"
    recs = records(3)
    with RecordWriter(path) as w:
        for r in recs:
            w.append(r)
    data = path.read_bytes()
    path.write_bytes(data[:-5])  # a crash in the middle of the last write
    w2 = RecordWriter(path)
    assert w2.previous.torn_tail_bytes > 0 and len(w2.previous.records) == 2
    w2.append({"rec": "gap", "wall": 9.0})
    w2.close()
    res = scan(path)
    assert res.clean and [r["rec"] for r in res.records] == ["truth", "truth", "gap"]


def test_trace_main_filters_and_formats(tmp_path, capsys):
    path = tmp_path / "trace.rec"
    with RecordWriter(path) as w:
        for r in records(3):
            w.append(r)
        w.append({"rec": "fault", "wall": 3.0, "tick": 2, "fault": {"kind": "kill", "target": "r1"}})
    buf = io.StringIO()
    assert trace_main([str(tmp_path), "--kind", "truth", "--json", "--tail", "2"], out=buf) == 0
    lines = [json.loads(x) for x in buf.getvalue().splitlines()]
    assert [x["m"]["tick"] for x in lines] == [1, 2]
    buf = io.StringIO()
    trace_main([str(path), "--csv"], out=buf)
    rows = buf.getvalue().splitlines()
    assert rows[0].startswith("rec,wall,tick") and len(rows) == 5
    buf = io.StringIO()
    trace_main([str(path), "--kind", "fault"], out=buf)
    assert "kill" in buf.getvalue()
    assert trace_main([str(tmp_path / "nope.rec")], out=io.StringIO()) == 2


def test_trace_main_refuses_an_unknown_kind_and_shows_a_record_whole(tmp_path, capsys):
    path = tmp_path / "trace.rec"
    fault = {"kind": "latency", "target": "r1", "at": 300.0, "duration": 50.0, "params": {"latency": 3},
             "ident": 2000001, "tick": 300, "wall_time": 1766500000.123, "result": "ok", "detail": ""}
    with RecordWriter(path) as w:
        for r in records(2):
            w.append(r)
        w.append({"rec": "fault", "wall": 3.0, "tick": 300, "fault": fault})
    assert trace_main([str(path), "--kind", "nonsense"], out=io.StringIO()) == 2
    err = capsys.readouterr().err
    assert "--kind 'nonsense': no such record kind" in err and "fault" in err and "truth" in err
    buf = io.StringIO()
    assert trace_main([str(path), "--kind", "fault"], out=buf) == 0
    (line,) = buf.getvalue().splitlines()
    shown = json.loads(line.split("fault=", 1)[1])  # the whole record, not cut mid-JSON
    assert shown["target"] == "r1" and shown["result"] == "ok"
