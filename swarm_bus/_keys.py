"""Key expressions of the swarm.

Every key lives under ``swarm/<swarm_id>/``; processes build keys only through
these functions, so the layout is written down in exactly one place (and in
docs/protocol.md).
"""

from __future__ import annotations

import re

ROOT = "swarm"
CHUNK_PATTERN = r"^[A-Za-z0-9_-]+$"  # also the scenario schema's pattern for ids and names
_CHUNK = re.compile(CHUNK_PATTERN)

# Roles a process can have; the part of a process name before the slash.
ROLES = ("robot", "world", "monitor", "supervisor", "cli", "router", "node", "driver")


def check_chunk(value: str, what: str) -> str:
    """A swarm id or robot id must be one plain key chunk (no '/', '*', '$', '?', '#')."""
    if not isinstance(value, str) or not _CHUNK.match(value):
        raise ValueError(f"{what} {value!r} must match [A-Za-z0-9_-]+")
    return value


def prefix(swarm_id: str) -> str:
    return f"{ROOT}/{check_chunk(swarm_id, 'swarm id')}"


def process_name(role: str, ident: str | None = None) -> str:
    """The name a process has on the bus: 'robot/r3', 'world', 'monitor'."""
    if role not in ROLES:
        raise ValueError(f"role {role!r} is not one of {ROLES}")
    if ident is None:
        return role
    return f"{role}/{check_chunk(ident, 'id')}"


# --- robot topics -----------------------------------------------------------
def sensors(swarm_id: str, robot_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/{check_chunk(robot_id, 'robot id')}/sensors"


def command(swarm_id: str, robot_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/{check_chunk(robot_id, 'robot id')}/command"


def activity(swarm_id: str, robot_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/{check_chunk(robot_id, 'robot id')}/activity"


def body_pose(swarm_id: str, robot_id: str) -> str:
    """An external body's pose, from its driver to the world (robots[].external)."""
    return f"{prefix(swarm_id)}/robot/{check_chunk(robot_id, 'robot id')}/body"


def all_body_poses(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/*/body"


def all_sensors(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/*/sensors"


def all_commands(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/*/command"


def all_activity(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/robot/*/activity"


# --- world ------------------------------------------------------------------
def truth(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/world/truth"


def clock(swarm_id: str) -> str:
    """The world's clocks of a phase other than "tick" (barrier, paused, end; the launcher's relay
    of the end) and every BARRIER_STRIDE-th tick's: all a lockstep robot hears."""
    return f"{prefix(swarm_id)}/world/clock"


def tick_clock(swarm_id: str) -> str:
    """The world's Clock(phase="tick") of the other ticks without a barrier: on a key of its own
    so that a lockstep robot, whose sensors carry the tick, is not woken by it (docs/protocol.md)."""
    return f"{prefix(swarm_id)}/world/clock/tick"


def all_clocks(swarm_id: str) -> str:
    """Both clock keys (`**` matches zero chunks too): for whoever follows every tick."""
    return f"{prefix(swarm_id)}/world/clock/**"


def world_control(swarm_id: str) -> str:
    """Capability faults and other requests to the world (from the monitor)."""
    return f"{prefix(swarm_id)}/world/control"


# --- monitor ----------------------------------------------------------------
def barrier_ack(swarm_id: str) -> str:
    """The monitor's answer to a lockstep barrier: faults for tick t are applied."""
    return f"{prefix(swarm_id)}/monitor/ack"


def fault_request(swarm_id: str) -> str:
    """Run-time fault requests to the monitor (`swarm fault ...`)."""
    return f"{prefix(swarm_id)}/monitor/fault"


def monitor_status(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/monitor/status"


# --- supervisor -------------------------------------------------------------
def supervisor_control(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/supervisor/control"


def supervisor_report(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/supervisor/report"


def node_report(swarm_id: str, host: str) -> str:
    """ProcessReports of the `swarm node` of host `host` (its own key: the ACL lets only that
    node put here, and the monitor takes from it reports on that host's processes only)."""
    return f"{prefix(swarm_id)}/node/{check_chunk(host, 'host')}/report"


def all_node_reports(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/node/*/report"


def parse_node_host(swarm_id: str, key: str) -> str | None:
    """'swarm/s/node/lab-a/report' -> 'lab-a'."""
    head = f"{prefix(swarm_id)}/node/"
    if not key.startswith(head) or not key.endswith("/report"):
        return None
    host = key[len(head):-len("/report")]
    return host if _CHUNK.match(host) else None


# --- bus control and events -------------------------------------------------
def impairment(swarm_id: str) -> str:
    """Impairment control messages; every process listens here."""
    return f"{prefix(swarm_id)}/bus/impairment"


def event(swarm_id: str, role: str, ident: str | None = None) -> str:
    return f"{prefix(swarm_id)}/event/{process_name(role, ident)}"


def all_events(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/event/**"


def event_process(key: str) -> str | None:
    """'swarm/s/event/robot/r3' -> 'robot/r3': the process whose events go on that key (the
    only one the ACL lets put there), for any swarm id; None when it is no event key."""
    parts = key.split("/")
    if len(parts) < 4 or parts[0] != ROOT or parts[2] != "event" or not all(_CHUNK.match(p) for p in parts[3:]):
        return None
    return "/".join(parts[3:])


# --- liveliness -------------------------------------------------------------
def liveliness(swarm_id: str, role: str, ident: str | None = None) -> str:
    return f"{prefix(swarm_id)}/alive/{process_name(role, ident)}"


def all_liveliness(swarm_id: str, role: str | None = None) -> str:
    if role is None:
        return f"{prefix(swarm_id)}/alive/**"
    return f"{prefix(swarm_id)}/alive/{process_name(role)}/**" if role == "robot" else f"{prefix(swarm_id)}/alive/{role}"


def everything(swarm_id: str) -> str:
    return f"{prefix(swarm_id)}/**"


def parse_process_from_liveliness(swarm_id: str, key: str) -> str | None:
    """'swarm/s/alive/robot/r3' -> 'robot/r3'; None when the key is not a liveliness key of this swarm."""
    head = f"{prefix(swarm_id)}/alive/"
    if not key.startswith(head):
        return None
    return key[len(head):]


def parse_robot_id(swarm_id: str, key: str) -> str | None:
    """'swarm/s/robot/r3/command' -> 'r3'."""
    head = f"{prefix(swarm_id)}/robot/"
    if not key.startswith(head):
        return None
    rest = key[len(head):]
    ident, _, _ = rest.partition("/")
    return ident or None
