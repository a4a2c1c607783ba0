"""Exact replay under random fault schedules: `swarm up` (real processes, lockstep) and
`swarm sim` (deploy/sim.py) give the same cmommt.A, detections, suspicions and every truth
tick, for every fault kind alone and combined (tests/chaos/replay_tools.py draws them).

Short here (a fixed handful of examples, 120 ticks: about a minute); ``make chaos`` runs the
long form (SWARM_CHAOS=long: random examples, 300 ticks). A kind added later (``join``) is
drawn once it is registered in replay_tools.EXTRA_KINDS.
"""

from __future__ import annotations

import json
import os

import pytest
from hypothesis import HealthCheck, Phase, example, given, settings

from tests.chaos.replay_tools import differences, fault_schedules, scenario_raw

pytestmark = pytest.mark.integration

LONG = os.environ.get("SWARM_CHAOS") == "long"
TICKS = 300 if LONG else 120
EXAMPLES = int(os.environ.get("SWARM_CHAOS_EXAMPLES", "30" if LONG else "3"))

# Every kind at once: the combination the issue saw diverge (A 6.370 vs 6.358).
EVERYTHING = [
    {"at": 10, "kind": "kill", "target": "r3", "duration": 30},
    {"at": 15, "kind": "restart", "target": "r1"},
    {"at": 20, "kind": "replace", "target": "r2", "params": {"controller": "local"}},
    {"at": 25, "kind": "pause", "target": "r4", "duration": 40},
    {"at": 30, "kind": "partition", "duration": 30, "params": {"groups": [["r0", "r1"], ["r2", "r3", "r4"]], "oneway": True}},
    {"at": 35, "kind": "loss", "target": "r0,r1,r2", "params": {"burst": {"p_enter": 0.2, "p_exit": 0.3, "loss_bad": 0.9, "loss_good": 0.0},
                                                                 "dst": ["r0", "r1", "r2", "r3", "r4"]}},
    {"at": 40, "kind": "latency", "target": "r3", "duration": 40, "params": {"latency": 3, "jitter": 2, "dst": ["r0", "r4"]}},
    {"at": 50, "kind": "restart", "target": "r4"},  # a paused robot restarted: the new process is not paused
    {"at": 45, "kind": "degrade", "target": "r0", "duration": 20, "params": {"max_speed": 10.0}},
    {"at": 70, "kind": "stop", "target": "r1"},
    {"at": 80, "kind": "restart", "target": "r1"},
    {"at": 90, "kind": "kill", "target": "r1"},
    {"at": 90, "kind": "kill", "target": "r1"},  # the second one fails: nothing to signal
    {"at": 100, "kind": "heal"},
]


@settings(max_examples=EXAMPLES, deadline=None, database=None, derandomize=not LONG,
          phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck), print_blob=True)
@example(faults=EVERYTHING)
# make chaos found it: r0 restarted (twice) at tick 1 under latency 1 on every link, so its new
# process had no sensors due and sent no command there; the world service had dropped the old
# process's last command with its liveliness token, sim's body still held it (truths apart at 2)
@example(faults=[{"at": 1, "kind": "restart", "target": "r0"}, {"at": 1, "kind": "restart", "target": "r0"},
                 {"at": 1, "kind": "latency", "target": "", "params": {"latency": 1, "jitter": 0}}])
@given(faults=fault_schedules(TICKS, max_faults=6 if LONG else 4))
@pytest.mark.slow
def test_up_and_sim_replay_the_same_run(faults, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("replay")
    diffs = differences(scenario_raw(faults, TICKS), tmp)
    assert not diffs, f"schedule {faults}:\n" + "\n".join(diffs)


def test_sim_numbers_a_restart_before_a_join_as_the_supervisor_does():
    """A robot whose join is not due yet has no process: a restart of it is the supervisor's first
    start (incarnation 0), and sim's brain must take the same incarnation (its seed), or the runs
    part when a random choice comes (make chaos's property test found them apart at tick 262)."""
    from tests.chaos.replay_tools import run_sim

    faults = [{"at": 2, "kind": "restart", "target": "r0"}, {"at": 104, "kind": "join", "target": "r0"}]
    sim, _ = run_sim(scenario_raw(faults, TICKS))
    assert sim["broadcasts"]["r0"]["incarnations"] == [0]
    assert [f["kind"] for f in sim["faults"]] == ["restart"]  # the join finds it running and fails


@pytest.mark.parametrize("pause,ticks,past_lease", [(150, 250, False), (1500, 1600, True)], ids=["backlog", "past-the-lease"])
def test_a_robot_paused_across_link_faults_replays(pause, ticks, past_lease, tmp_path):
    """r1 is SIGSTOPped while a loss and a latency rule aimed at it come in. Back within its
    session (backlog), it got the monitor's controls after the world's later clocks and
    refused them as "outside the window" (make chaos's failing schedule; the run exited 1).
    Stopped past its lease (1 s here; the pause is over a second of wall time), it lost them
    with its session and heard r0 that the in-process run's r1 did not (first truth
    difference at tick 562). The resume's resync (monitor/_faults.py) and late controls
    taken make both replay. Past the lease it also failed now and then (6 of 54 runs) with a
    deadline miss at the resume tick: its old session's queued clocks, handed over after it
    woke, refused the resume tick's sensors (ReceiverChecks.reference); and (3 of 100) with
    false suspicions: the resync, handled on a thread of its own, came after its teammates'
    broadcasts of the resume tick (Bus: a control is applied on Zenoh's network thread)."""
    faults = [{"at": 20, "kind": "pause", "target": "r1", "duration": pause},
              {"at": 50, "kind": "loss", "target": "r0,r2,r3,r4", "params": {"probability": 1.0, "dst": ["r1"]}},
              {"at": 60, "kind": "latency", "target": "r0", "params": {"latency": 3, "dst": ["r1"]}}]
    diffs = differences(scenario_raw(faults, ticks), tmp_path)
    assert not diffs, "\n".join(diffs)
    if past_lease:  # the case is only what its name says while the pause outlasts the lease in wall time
        applied = {f["kind"]: f["wall_time"] for f in json.loads((tmp_path / "up" / "report.json").read_text())["faults"]}
        lease = json.loads((tmp_path / "up" / "scenario.json").read_text())["bus"]["lease_ms"] / 1000
        paused = applied["resume"] - applied["pause"]
        assert paused > lease, (f"r1 was stopped {paused:.2f} s, within its {lease:g} s lease: on this machine "
                                f"{pause} ticks are too quick to test a pause past the lease; lengthen it")


def test_impairments_on_every_link_replay_without_waiting(tmp_path):
    """Latency 3 ticks and then 30 % loss on every link (an empty target: the world's sensors,
    every command and every broadcast). Each sensors and command message is decided at its
    arrival by the seeded draw of its tick (swarm_bus.TickLink), so the world never waits out
    its deadline: before, every delayed or lost sensors or command message cost it the whole
    lockstep_deadline, the run failed lockstep_diverged and scored apart from `swarm sim`."""
    from deploy.sim import simulate
    from swarm_bus import parse_scenario

    faults = [{"at": 20, "kind": "latency", "target": "", "duration": 40, "params": {"latency": 3}},
              {"at": 60, "kind": "loss", "target": "", "duration": 40, "params": {"probability": 0.3}}]
    raw = scenario_raw(faults, 120)
    diffs = differences(raw, tmp_path)
    assert not diffs, "\n".join(diffs)
    world = json.loads((tmp_path / "up" / "world.json").read_text())
    assert world["deadline_misses"] == 0
    skipped = world["ticks_without_sensors_per_robot"]
    # robots went without sensors (lost, or held up at the start of the latency) exactly as in sim
    assert sum(skipped.values()) > 20 and skipped == simulate(parse_scenario(raw)).ticks_without_sensors
    assert world["bus"]["dropped_by_impairment"] > 0 and world["bus"]["delayed_by_impairment"] > 0
