"""ZENOH_RUNTIME while a session opens (swarm_bus._session._runtime_while_opening): routers and
peers get FORWARDING_ZENOH_RUNTIME, a session that asks for a runtime (SessionOptions.runtime)
gets it, a client nothing; a ZENOH_RUNTIME of the user's own is kept. Either way the variable is
as it was once the session is open: Zenoh has read it, and a process started later (a robot
run in-process by a test, then `swarm up`) must not inherit a runtime meant for one robot."""

import os

import pytest
import zenoh

from swarm_bus import SessionOptions, open_session
from swarm_bus._session import FORWARDING_ZENOH_RUNTIME

ROBOT_LIKE = "(rx: (worker_threads: 1))"


class _Opened(Exception):
    pass


def _runtime_at_open(monkeypatch, opts: SessionOptions) -> str | None:
    seen = []

    def fake_open(config):
        seen.append(os.environ.get("ZENOH_RUNTIME"))
        raise _Opened

    monkeypatch.setattr(zenoh, "open", fake_open)
    with pytest.raises(_Opened):
        with open_session(opts):
            pass
    return seen[0]


@pytest.mark.parametrize("mode,runtime,expected", [
    ("router", None, FORWARDING_ZENOH_RUNTIME),
    ("peer", None, FORWARDING_ZENOH_RUNTIME),
    ("client", None, None),
    ("client", ROBOT_LIKE, ROBOT_LIKE),
    ("router", ROBOT_LIKE, ROBOT_LIKE),
])
def test_the_runtime_is_set_only_while_the_session_opens(monkeypatch, mode, runtime, expected):
    monkeypatch.delenv("ZENOH_RUNTIME", raising=False)
    assert _runtime_at_open(monkeypatch, SessionOptions(mode=mode, runtime=runtime)) == expected
    assert "ZENOH_RUNTIME" not in os.environ


@pytest.mark.parametrize("mode,runtime", [("router", None), ("client", ROBOT_LIKE)])
def test_a_zenoh_runtime_of_the_users_own_is_kept(monkeypatch, mode, runtime):
    monkeypatch.setenv("ZENOH_RUNTIME", "(rx: (worker_threads: 3))")
    assert _runtime_at_open(monkeypatch, SessionOptions(mode=mode, runtime=runtime)) == "(rx: (worker_threads: 3))"
    assert os.environ["ZENOH_RUNTIME"] == "(rx: (worker_threads: 3))"


def test_the_runtime_is_not_a_flag_a_child_inherits():
    assert SessionOptions(mode="client", runtime=ROBOT_LIKE).to_args() == ["--zenoh-mode", "client"]
