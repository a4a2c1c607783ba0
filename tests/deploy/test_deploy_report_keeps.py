"""`swarm report RUN` replaces report.json with a rebuild from the trace: the report it
replaces (the monitor's, which knew more) is kept as report.json.prev, a second rebuild
keeps that original, and `--out FILE` leaves report.json alone."""

from __future__ import annotations

import json

from deploy.cli import main as swarm_cli
from monitor._record import RecordWriter
from swarm_bus import dump_scenario, parse_scenario


def run_folder(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    dump_scenario(parse_scenario({"name": "kept", "ticks": 5, "robots": [{"name": "r", "count": 2}]}), run / "scenario.json")
    with RecordWriter(run / "trace.rec") as w:
        w.append({"rec": "open", "wall": 1.0, "swarm_id": "kept-1", "scenario": "kept"})
    original = json.dumps({"scenario": "kept", "cmommt": {"A": 0.5}, "outcome": "ok", "problems": [],
                           "launcher": {"exit_code": 0}}, indent=2)
    (run / "report.json").write_text(original)
    return run, original


def test_swarm_report_keeps_the_report_it_replaces(tmp_path, capsys):
    run, original = run_folder(tmp_path)
    assert swarm_cli(["report", str(run)]) == 1  # a trace with no ticks: problems
    assert (run / "report.json.prev").read_text() == original
    rebuilt = json.loads((run / "report.json").read_text())
    assert rebuilt["rebuilt_from_trace"]["records"] == 1 and rebuilt["launcher"] == {"exit_code": 0}
    assert "report.json.prev" in capsys.readouterr().out
    # rebuilding again keeps the original, not the first rebuild
    assert swarm_cli(["report", str(run)]) == 1
    assert (run / "report.json.prev").read_text() == original
    assert sorted(p.name for p in run.iterdir()) == ["report.json", "report.json.prev", "scenario.json", "trace.rec"]


def test_swarm_report_out_leaves_report_json_alone(tmp_path):
    run, original = run_folder(tmp_path)
    elsewhere = tmp_path / "rebuilt.json"
    assert swarm_cli(["report", str(run), "--out", str(elsewhere)]) == 1
    assert (run / "report.json").read_text() == original and not (run / "report.json.prev").exists()
    assert json.loads(elsewhere.read_text())["rebuilt_from_trace"]["records"] == 1
