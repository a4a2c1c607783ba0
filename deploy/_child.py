"""One supervised process, pure: how to start it (ProcessSpec), its incarnations (Child) and
what each exit says (ExitRecord, read from its output by OutputScan). No process is started
here: deploy/supervisor.py starts them, deploy/_specs.py and the launch plan write the specs."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from typing import Callable

CRASH_TICK = re.compile(rb"crashed at tick (\d{1,18})\b")  # what a robot logs before its traceback (robot_agent/_process.py)
# (bounded: int() of thousands of digits raises)


@dataclass
class ProcessSpec:
    """How to start one process. `name` is its bus name ('robot/r3', 'world', 'monitor')."""

    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    # robots take --incarnation K (and --body/--controller on replace); services do not
    incarnation_flag: bool = False
    cwd: str | None = None
    # a process that ends by itself at the end of the run (a robot on Clock(end)): its exit with
    # code 0 is the end, expected, even if the launcher has not heard the end yet
    exits_at_end: bool = False
    first_incarnation: int = 0  # a resumed run's robots go on counting from their last incarnation
    # fork(argv, env, cwd) -> a Popen-like process, or OSError: start it from a pre-imported
    # template instead of a new interpreter (deploy/_forkserver.py); None: subprocess
    fork: Callable | None = None


@dataclass
class ExitRecord:
    incarnation: int
    pid: int
    returncode: int
    expected: bool
    reason: str
    wall_time: float
    error: str = ""  # the exception line of the incarnation's last traceback, else its last output line
    tick: int | None = None  # the tick the process logged it crashed at (CRASH_TICK), if it did


class Child:
    """One supervised process across its incarnations."""

    def __init__(self, spec: ProcessSpec):
        self.spec = spec
        self.popen = None  # a subprocess.Popen, or deploy/_forkserver.ForkedProcess
        self.incarnation = -1
        self.overrides: list[str] = []  # --body/--controller from a replace, kept across restarts
        self.impair: list[str] = []  # --impair RULE for each run-time rule in force at the latest start
        self.expected_exit: str = ""  # why we asked it to go ("" = nobody asked)
        self.exits: list[ExitRecord] = []
        self.paused = False
        self.started_at = 0.0  # time.monotonic() of the latest start
        self.pump = None  # the thread copying its output into its log
        self.last_line = ""  # its latest output line, kept also when its log cannot be written

    @property
    def running(self) -> bool:
        return self.popen is not None and self.popen.poll() is None

    @property
    def pid(self) -> int:
        return self.popen.pid if self.popen else 0

    def argv(self) -> list[str]:
        args = list(self.spec.argv)
        if self.spec.incarnation_flag:
            args += self.overrides + self.impair + ["--incarnation", str(self.incarnation)]
        return args


def log_file_name(name: str) -> str:
    return name.replace("/", "-") + ".log"


class OutputScan:
    """What an incarnation's output says about its end, fed line by line: its last non-blank
    line, the exception line of its last traceback, and the tick it logged it crashed at."""

    def __init__(self) -> None:
        self.last = b""
        self.error = b""
        self.crash_tick: int | None = None
        self._in_traceback = False

    def feed(self, line: bytes) -> None:
        if line.strip():
            self.last = line
        said = CRASH_TICK.search(line)
        if said:
            self.crash_tick = int(said.group(1))
        if line.startswith(b"Traceback (most recent call last)"):
            self._in_traceback = True
        elif self._in_traceback and line[:1] not in (b" ", b"\t", b""):
            self.error, self._in_traceback = line, False  # the first unindented line ends a traceback

    def said(self) -> str:
        """The error to record: the traceback's exception line, else the last line."""
        return (self.error or self.last).decode(errors="replace").strip()[:300]


def exit_reason(asked: str, ending: str, returncode: int, exits_at_end: bool, disk_full_exit: int) -> tuple[bool, str]:
    """(expected, reason) of an exit: asked for (`asked`, a fault or a stop), after the end of the
    run (`ending`), a clean exit of a process that ends at the end, or else by itself."""
    reason = asked or ending or ("exited at the end of the run" if returncode == 0 and exits_at_end else "")
    if reason:
        return True, reason
    return False, "disk full" if returncode == disk_full_exit else "unexpected" if returncode else "exited by itself"


def exit_detail(record: ExitRecord) -> str:
    """The ProcessReport detail of an exit: an unplanned one says its error and crash tick (the
    launcher of a swarm of several hosts has only this; deploy/_run_end.crashes reads it back)."""
    detail = record.reason
    if not record.expected:
        detail += "" if record.tick is None else f" (crashed at tick {record.tick})"
        detail += f": {record.error}" if record.error else ""
    return detail


def impairment_flags(rules) -> list[str]:
    """``--impair RULE_JSON`` for each run-time impairment rule in force (`rules`, oldest first).

    A robot (re)started now must start with them, as the running ones have them (and as
    deploy/sim.py gives them to a restarted robot): no bus history replays the controls to a
    new subscriber. The monitor publishes a control at the barrier of its tick, so the newest
    rule version is the current one; the new process applies it from its first tick, which is
    no earlier than that."""
    flags: list[str] = []
    for rule in rules:
        flags += ["--impair", json.dumps(rule, sort_keys=True, separators=(",", ":"))]
    return flags
