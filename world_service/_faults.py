"""What each fault kind means to the world: the body's side of a fault (alive, dead, replaced,
degraded, paused), applied at the barrier that names it in its BarrierAck (lockstep) or from a
WorldControl (realtime). The process's side (signals, a new process) is the supervisor's; link
faults are every receiver's impairment engine's.

One function per kind, in WORLD_FAULTS keyed by kind; NOT_THE_WORLDS names the kinds the world
has no part in, so that every kind the scenario allows is in exactly one of them (a test says so).
A function raises KeyError/ValueError/TypeError on a target or params the world cannot take.
"""

from __future__ import annotations

from typing import Callable


def _end(svc, target: str, params: dict, cause: str) -> None:
    """kill, stop: the body dead; a new process (or none) is not the paused one."""
    svc.paused_robots.discard(target)
    svc.set_alive(target, False, cause)


def _restart(svc, target: str, params: dict, cause: str) -> None:
    """restart: the body alive for the new process (nothing of a pause is left)."""
    svc.paused_robots.discard(target)
    svc.set_alive(target, True, cause)


def _join(svc, target: str, params: dict, cause: str) -> None:
    """join: the body of a robot that did not run from tick 0 alive."""
    svc.set_alive(target, True, cause)


def _replace(svc, target: str, params: dict, cause: str) -> None:
    """replace: a new body (if params name one) for a new process."""
    svc.paused_robots.discard(target)
    if params.get("body"):
        svc.world.replace_body(target, params["body"])
        svc.body_event("replaced", target, cause, {"body": params["body"]})
    svc.set_alive(target, True, cause)


def _degrade(svc, target: str, params: dict, cause: str) -> None:
    svc.world.degrade(target, params)
    svc.body_event("degraded", target, cause, params)


def _restore(svc, target: str, params: dict, cause: str) -> None:
    svc.world.restore(target)
    svc.body_event("restored", target, cause)


def _pause(svc, target: str, params: dict, cause: str) -> None:
    """pause: the robot is not waited for, nor sent sensors; its body holds its last command."""
    svc.paused_robots.add(target)


def _resume(svc, target: str, params: dict, cause: str) -> None:
    svc.paused_robots.discard(target)


WORLD_FAULTS: dict[str, Callable[..., None]] = {
    "kill": _end, "stop": _end, "restart": _restart, "join": _join, "replace": _replace,
    "degrade": _degrade, "restore": _restore, "pause": _pause, "resume": _resume,
}
# links: the receivers' impairment engines; a service kill or a router fault: the supervisor's
NOT_THE_WORLDS = frozenset({"loss", "latency", "partition", "heal", "world-kill", "monitor-kill", "router"})
