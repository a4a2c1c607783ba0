"""Each robot's sensors and commands in the trace, and `swarm replay-robot`: a robot's
recorded decisions replayed offline through its brain reproduce the recorded commands
and broadcasts exactly (lockstep), and MCAP carries the new channels with the trace's
counts. One real run (`swarm up`, real processes over real Zenoh) under a kill and
restart, a partition, loss and latency; a second, short one samples every 3rd tick."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

import swarm_bus
from deploy._replay_robot import ReplayError, replay_robot
from monitor._record import frame, scan
from tests.helpers import REPO, run_swarm_up

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("porting-replay")]  # the module's run made once
SCENARIO = Path(__file__).with_name("replay.toml")
# docs/usage.md ("The trace") says about 0.6 kB of sensors and 0.2 kB of command per robot
# and recorded tick for CMOMMT; this is the bound a test holds it to
BYTES_PER_ROBOT_TICK = 1000


def swarm_up(scenario: Path, out: Path, timeout: float = 400) -> str:
    code, text = run_swarm_up(str(scenario), "--out", str(out), timeout=timeout)
    assert code == 0, text[-3000:]
    return text


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "run"
    swarm_up(SCENARIO, out)
    return out


def records(run: Path) -> list[dict]:
    return scan(run / "trace.rec").records


def test_every_robots_sensors_and_commands_are_in_the_trace(run):
    recs = records(run)
    sc = swarm_bus.load_scenario(run / "scenario.json")
    truth_ticks = {r["m"]["tick"] for r in recs if r["rec"] == "truth"}
    for rid in sc.robot_ids:
        ticks = {r["m"]["tick"] for r in recs if r["rec"] == "sensors" and r["m"]["robot"] == rid}
        assert ticks == truth_ticks - (set(range(30, 60)) if rid == "r1" else set()), rid  # r1 was dead 30..59
        assert any(r["rec"] == "command" and r["m"]["robot"] == rid for r in recs)
    # the bound the docs state
    size = sum(len(frame(r)) for r in recs if r["rec"] in ("sensors", "command"))
    n = sum(1 for r in recs if r["rec"] == "sensors")
    assert size / n < BYTES_PER_ROBOT_TICK, size / n


def test_each_robots_brain_reproduces_its_recorded_decisions(run):
    sc = swarm_bus.load_scenario(run / "scenario.json")
    recs = records(run)
    for rid in sc.robot_ids:
        rep = replay_robot(sc, recs, rid)
        assert rep.ok, (rid, rep.divergence and rep.divergence.text())
        assert rep.commands_equal == rep.ticks > 90 and rep.broadcasts_equal == rep.broadcasts_recorded > 5
    r1 = replay_robot(sc, recs, "r1")
    assert [i["incarnation"] for i in r1.incarnations] == [0, 1] and r1.incarnations[1]["first_tick"] == 60
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "replay-robot", str(run), "--robot", "r1", "--json"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["ok"] is True


def test_ablation_without_the_link_rules_the_replay_diverges(run):
    """The delivery rule is what makes the replay exact: hand the brain every broadcast as
    sent (no partition, no loss, no latency) and some robot's decisions differ."""
    sc = swarm_bus.load_scenario(run / "scenario.json")
    recs = records(run)
    reps = [replay_robot(sc, recs, rid, impairments=False) for rid in sc.robot_ids]
    diverged = [r for r in reps if r.divergence is not None]
    assert diverged and all(r.divergence.tick >= 50 for r in diverged)  # not before the partition


def test_a_changed_command_is_the_first_divergence(run, tmp_path):
    sc = swarm_bus.load_scenario(run / "scenario.json")
    recs = records(run)
    target = next(r for r in recs if r["rec"] == "command" and r["m"]["robot"] == "r3" and r["m"]["tick"] == 42)
    target["m"]["speed"] = float(target["m"]["speed"]) + 1.0
    rep = replay_robot(sc, recs, "r3")
    assert rep.divergence is not None and rep.divergence.tick == 42 and rep.divergence.what == "command"
    assert set(rep.divergence.fields) == {"speed"} and rep.commands_equal == 42
    # the CLI says it and exits 1
    from monitor._record import RecordWriter

    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "scenario.json").write_text((run / "scenario.json").read_text())
    with RecordWriter(bad / "trace.rec") as w:
        for r in recs:
            w.append(r)
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "replay-robot", str(bad), "--robot", "r3"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 1 and "first divergence: tick 42" in p.stdout and "speed recorded" in p.stdout


def test_mcap_has_the_sensors_and_command_channels_with_the_traces_counts(run, tmp_path):
    pytest.importorskip("mcap")
    from mcap.reader import make_reader

    from monitor._trace import trace_main

    out = tmp_path / "run.mcap"
    assert trace_main([str(run), "--mcap", str(out)]) == 0
    counts = Counter(r["rec"] for r in records(run))
    with open(out, "rb") as f:
        reader = make_reader(f)
        got = Counter(ch.topic for _, ch, _ in reader.iter_messages())
    assert got["/sensors"] == counts["sensors"] > 0 and got["/command"] == counts["command"] > 0
    live = {t: got.pop(t) for t in ("/scene", "/observed_fraction", "/motivation")}  # the live view's, beside
    assert got == Counter({f"/{k}": n for k, n in counts.items()})
    assert live == {"/scene": counts["truth"], "/observed_fraction": counts["truth"], "/motivation": counts["activity"]}


def test_sampled_recording_and_a_replay_that_cannot_be_exact(tmp_path):
    """record_io_every = 3 for r0 only: every 3rd tick of r0, nothing of r1; the replay
    refuses (exit 2) and says why, as it does for a run that recorded nothing."""
    sc = tmp_path / "sampled.toml"
    text = SCENARIO.read_text().split("[[faults]]")[0]
    sc.write_text(text.replace("ticks = 130", "ticks = 30").replace("record_io_every = 1",
                                                                 'record_io_every = 3\nrecord_io_robots = ["r0"]'))
    out = tmp_path / "run"
    swarm_up(sc, out)
    recs = records(out)
    io = [r for r in recs if r["rec"] in ("sensors", "command")]
    assert {r["m"]["robot"] for r in io} == {"r0"}
    assert {r["m"]["tick"] for r in io if r["rec"] == "sensors"} == set(range(0, 30, 3))
    scen = swarm_bus.load_scenario(out / "scenario.json")
    with pytest.raises(ReplayError, match="every 3th tick only"):
        replay_robot(scen, recs, "r0")
    p = subprocess.run([sys.executable, "-m", "deploy.cli", "replay-robot", str(out), "--robot", "r1"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "record_io_every = 1" in p.stderr


def test_a_run_without_recording_and_bad_input_exit_2(tmp_path):
    from deploy.cli import main

    assert main(["replay-robot", str(tmp_path), "--robot", "r0"]) == 2  # not a run folder
    sc = swarm_bus.load_scenario(REPO / "deploy" / "scenarios" / "cmommt-paper.toml")
    with pytest.raises(ReplayError, match="did not record"):
        replay_robot(sc, [], "r0")
    with pytest.raises(ReplayError, match="not in the run's scenario"):
        replay_robot(sc, [], "r99")
    with pytest.raises(swarm_bus.ScenarioError, match="record_io_robots"):
        swarm_bus.parse_scenario({"name": "x", "robots": [{"name": "r", "count": 2}],
                                  "monitor": {"record_io_robots": ["r7"]}})
