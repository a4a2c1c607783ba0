"""deploy/_actions.py: what each ProcessControl action means, on a fake set of processes (none
started), and that both runners (the supervisor, swarm sim) carry controls out through it."""

import msgspec
import pytest

import swarm_bus
from deploy import _actions
from deploy._actions import CONTROLS, MootControl, carry_out


class FakeProcesses:
    def __init__(self, running=()):
        self.running = set(running)
        self.calls = []

    def is_running(self, name):
        return name in self.running

    def start(self, name):
        self.calls.append(("start", name))

    def signal(self, name, action):
        self.calls.append(("signal", name, action))

    def restart(self, name):
        self.calls.append(("restart", name))

    def replace(self, name, overrides):
        self.calls.append(("replace", name, overrides))


def test_every_process_control_action_has_its_meaning():
    """Every action a ProcessControl may carry is one entry of CONTROLS: an action added to the
    wire without one fails here, not as a refused control in somebody's run."""
    field = {f.name: f for f in msgspec.inspect.type_info(swarm_bus.ProcessControl).fields}["action"]
    wire = set(field.type.values)
    assert sorted(wire - set(CONTROLS)) == [], "actions without a meaning"
    assert sorted(set(CONTROLS) - wire) == [], "meanings of no action"


@pytest.mark.parametrize("action", ["kill", "stop", "pause", "resume"])
def test_a_signal_goes_to_a_running_process_and_is_moot_to_one_not_running(action):
    procs = FakeProcesses(running={"robot/r1"})
    carry_out(procs, action, "robot/r1", {})
    assert procs.calls == [("signal", "robot/r1", action)]
    idle = FakeProcesses()
    with pytest.raises(MootControl, match="robot/r1 is not running"):
        carry_out(idle, action, "robot/r1")
    assert idle.calls == []


def test_start_is_moot_for_a_running_process():
    procs = FakeProcesses()
    carry_out(procs, "start", "robot/r1")
    assert procs.calls == [("start", "robot/r1")]
    running = FakeProcesses(running={"robot/r1"})
    with pytest.raises(MootControl, match="robot/r1 is already running"):
        carry_out(running, "start", "robot/r1")
    assert running.calls == []


@pytest.mark.parametrize("running", [set(), {"robot/r1"}])
def test_restart_and_replace_are_never_moot(running):
    procs = FakeProcesses(running)
    carry_out(procs, "restart", "robot/r1", {"body": "ignored"})
    carry_out(procs, "replace", "robot/r1", {"body": "genghis", "policy": "not the process's"})
    carry_out(procs, "replace", "robot/r1", {"controller": "local"})
    assert procs.calls == [("restart", "robot/r1"), ("replace", "robot/r1", {"body": "genghis"}),
                           ("replace", "robot/r1", {"controller": "local"})]


def test_bad_controls_change_nothing():
    procs = FakeProcesses(running={"robot/r1"})
    with pytest.raises(ValueError, match="replace needs params body and/or controller"):
        carry_out(procs, "replace", "robot/r1", {"policy": "x"})
    with pytest.raises(ValueError, match="action 'reboot': allowed are kill, stop, pause, resume, restart, replace, start"):
        carry_out(procs, "reboot", "robot/r1")
    assert procs.calls == []


def _trace(monkeypatch, carry_on: bool) -> list:
    """Every entry of CONTROLS records (action, name, the runner's class), then does its work if `carry_on`."""
    calls = []
    for action, control in list(CONTROLS.items()):
        def apply(processes, name, params, _apply=control.apply, _action=action):
            calls.append((_action, name, type(processes).__name__))
            if carry_on:
                _apply(processes, name, params)
        monkeypatch.setitem(CONTROLS, action, _actions.Control(control.moot_when, apply))
    return calls


def test_the_supervisor_carries_controls_out_through_the_table(monkeypatch, tmp_path):
    """No process started (the entries only record): the supervisor's ProcessControl handling is
    seen to go through the table, and a moot control not to reach it nor count as done."""
    from deploy._child import ProcessSpec
    from deploy.supervisor import Supervisor

    calls = _trace(monkeypatch, carry_on=False)
    sup = Supervisor(tmp_path / "logs")
    try:
        sup.add(ProcessSpec(name="robot/r1", argv=["true"], incarnation_flag=True))
        for action, params in [("start", {}), ("restart", {}), ("replace", {"body": "genghis"}), ("kill", {})]:
            sup._handle_control(swarm_bus.ProcessControl(action=action, target="robot/r1", params=params, request=1))
    finally:
        sup.close()
    assert [c[:2] for c in calls] == [("start", "robot/r1"), ("restart", "robot/r1"), ("replace", "robot/r1")]
    assert [c["action"] for c in sup.controls_done] == ["start", "restart", "replace"]


def test_simulate_carries_process_faults_out_through_the_table(monkeypatch):
    from deploy.sim import simulate

    traced = _trace(monkeypatch, carry_on=True)

    scenario = swarm_bus.parse_scenario({
        "name": "actions", "ticks": 12, "seed": 3, "world": {"arena_radius": 2500.0, "targets": 5},
        "robots": [{"name": "r", "count": 3, "controller": "a-cmommt"}],
        "faults": [{"at": 2, "kind": "kill", "target": "r1", "duration": 3},
                   {"at": 3, "kind": "kill", "target": "r1"},
                   {"at": 4, "kind": "pause", "target": "r2", "duration": 2},
                   {"at": 7, "kind": "replace", "target": "r0", "params": {"controller": "a-cmommt"}}],
    })
    run = simulate(scenario, seed=2)
    assert traced == [("kill", "robot/r1", "_Sim"), ("pause", "robot/r2", "_Sim"), ("restart", "robot/r1", "_Sim"),
                      ("resume", "robot/r2", "_Sim"), ("replace", "robot/r0", "_Sim")]
    assert [(f["kind"], f["detail"]) for f in run.failed] == [("kill", "kill: robot/r1 is not running")]
