"""The robot process's Zenoh runtime (robot_agent._process.ROBOT_ZENOH_RUNTIME): one receive
worker for its one link, with the application and network tasks on it, asked for through its
session options (SessionOptions.runtime: set only while the session opens), so that a robot
run in-process leaves no ZENOH_RUNTIME behind; a ZENOH_RUNTIME of the user's own is kept
(tests/bus/test_session_runtime.py)."""

import os

import pytest

import robot_agent._process as process
import swarm_bus
from tests.chaos.fuzz_tools import SID, scenario


class _Opened(Exception):
    pass


def _options_at_open(tmp_path, monkeypatch):
    path = tmp_path / "scenario.json"
    swarm_bus.dump_scenario(scenario(tmp_path), path)
    seen = []

    def open_bus(options, *args, **kwargs):
        seen.append(options)
        raise _Opened

    monkeypatch.setattr(swarm_bus, "open_bus", open_bus)
    monkeypatch.setattr(process, "install_stop_signals", lambda handler: None)
    monkeypatch.setattr(process, "stacks_on_signal", lambda: None)
    with pytest.raises(_Opened):
        process.main(["--id", "r0", "--scenario", str(path), "--swarm-id", SID])
    return seen[0]


def test_the_robot_opens_its_session_on_one_receive_worker(tmp_path, monkeypatch):
    monkeypatch.delenv("ZENOH_RUNTIME", raising=False)
    options = _options_at_open(tmp_path, monkeypatch)
    assert options.runtime == "(rx: (worker_threads: 1), app: (handover: rx), net: (handover: rx))"
    assert "ZENOH_RUNTIME" not in os.environ  # nothing left for the launches after it
