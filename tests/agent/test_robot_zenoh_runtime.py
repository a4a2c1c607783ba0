"""The robot process's Zenoh runtime (robot_agent._process.ROBOT_ZENOH_RUNTIME): one receive
worker for its one link, with the application and network tasks on it, set before its session
opens; a ZENOH_RUNTIME of the user's own is kept."""

import pytest

import robot_agent._process as process
import swarm_bus
from tests.chaos.fuzz_tools import SID, scenario


class _Opened(Exception):
    pass


def _env_at_open(tmp_path, monkeypatch) -> str | None:
    path = tmp_path / "scenario.json"
    swarm_bus.dump_scenario(scenario(tmp_path), path)
    seen = []

    def open_bus(*args, **kwargs):
        import os

        seen.append(os.environ.get("ZENOH_RUNTIME"))
        raise _Opened

    monkeypatch.setattr(swarm_bus, "open_bus", open_bus)
    monkeypatch.setattr(process, "install_stop_signals", lambda handler: None)
    monkeypatch.setattr(process, "stacks_on_signal", lambda: None)
    with pytest.raises(_Opened):
        process.main(["--id", "r0", "--scenario", str(path), "--swarm-id", SID])
    return seen[0]


def test_the_robot_opens_its_session_on_one_receive_worker(tmp_path, monkeypatch):
    monkeypatch.delenv("ZENOH_RUNTIME", raising=False)
    assert _env_at_open(tmp_path, monkeypatch) == "(rx: (worker_threads: 1), app: (handover: rx), net: (handover: rx))"


def test_a_zenoh_runtime_of_the_users_own_is_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("ZENOH_RUNTIME", "(rx: (worker_threads: 3))")
    assert _env_at_open(tmp_path, monkeypatch) == "(rx: (worker_threads: 3))"
