"""What each ProcessControl action does to a process, written once for both runners: `swarm up`'s
supervisor (deploy/supervisor.py, OS processes) and `swarm sim` (deploy/sim.py, in-process brains).

A runner implements ``Processes``; ``carry_out`` looks the action up in ``CONTROLS`` and either
raises ``MootControl`` (the target is not in the state the action acts on: nothing changed),
``ValueError`` (a control no runner can carry out), or asks the runner for what the action means.
What a runner adds is its own: the supervisor's "done once the new process is live", the router's
outage, a service kill's ``params.restart_after`` (in-process there is no service process).
Pure: no processes, no bus.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

REPLACEABLE = ("body", "controller")  # what a replace may give the next incarnation


class MootControl(RuntimeError):
    """A control whose target is not in the state it acts on (a signal to a process that is not
    running, a start of one that is): nothing changed. Reported failed with moot=True, which
    the verdict notes (fault_moot) instead of failing the run (fault_failed)."""


class Processes(Protocol):
    """The processes of a run, by process name ('robot/r3'), as a runner carries controls out."""

    def is_running(self, name: str) -> bool: ...

    def start(self, name: str) -> None:
        """The next incarnation of a process that is not running (incarnation 0 if it never ran)."""

    def signal(self, name: str, action: str) -> None:
        """kill (SIGKILL), stop (SIGTERM), pause (SIGSTOP) or resume (SIGCONT) a running process."""

    def restart(self, name: str) -> None:
        """The process ended if it runs, then its next incarnation started."""

    def replace(self, name: str, overrides: dict) -> None:
        """A restart whose next incarnation has these REPLACEABLE overrides (they stay after)."""


@dataclass(frozen=True)
class Control:
    """One action: the state it is moot in ('not running', 'running' or '': never) and what it does."""

    moot_when: str
    apply: Callable[[Processes, str, dict], None]


def _signal(action: str) -> Control:
    return Control("not running", lambda processes, name, params: processes.signal(name, action))


def _restart(processes: Processes, name: str, params: dict) -> None:
    processes.restart(name)


def _replace(processes: Processes, name: str, params: dict) -> None:
    overrides = {k: params[k] for k in REPLACEABLE if k in params}
    if not overrides:
        raise ValueError("replace needs params body and/or controller")
    processes.replace(name, overrides)


def _start(processes: Processes, name: str, params: dict) -> None:
    processes.start(name)


# keyed by every ProcessControl action (swarm_bus's PROCESS_ACTIONS: a test says so)
CONTROLS: dict[str, Control] = {
    "kill": _signal("kill"), "stop": _signal("stop"), "pause": _signal("pause"), "resume": _signal("resume"),
    "restart": Control("", _restart), "replace": Control("", _replace), "start": Control("running", _start),
}


def carry_out(processes: Processes, action: str, name: str, params: dict | None = None) -> None:
    """Carry out one control on `processes`, or raise MootControl / ValueError having changed nothing."""
    control = CONTROLS.get(action)
    if control is None:
        raise ValueError(f"action {action!r}: allowed are {', '.join(CONTROLS)}")
    running = processes.is_running(name)
    if control.moot_when == "not running" and not running:
        raise MootControl(f"{name} is not running")
    if control.moot_when == "running" and running:
        raise MootControl(f"{name} is already running")
    control.apply(processes, name, dict(params or {}))
