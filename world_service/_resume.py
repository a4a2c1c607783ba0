"""The world service's checkpoints as a policy: when one is written and fsynced, what it holds
(the world's state and the service's run accounts, ServiceState), what went wrong writing it,
and which checkpoint a start resumes (the file format is _checkpoint's).

A checkpoint of another swarm or scenario in the run folder is refused (ResumeRefused):
resuming it would mix two runs, starting afresh would overwrite it. One that cannot be used
(another format, a run that completed, a world state that does not load) is passed over with
a note saying why, and the world starts at tick 0.

Pure of Zenoh.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Callable

import msgspec

from swarm_bus.disk import is_disk_full

from ._checkpoint import FILE_NAME, CheckpointError, CheckpointWriter, read_checkpoint

log = logging.getLogger("world_service")
FORMAT = 1  # of the checkpoint's payload map (the record around it is _checkpoint.FORMAT)


class ResumeRefused(Exception):
    """A checkpoint in the run folder belongs to another swarm or scenario."""


class ServiceState(msgspec.Struct, forbid_unknown_fields=False):
    """The world service's own accounts of a run, kept in each checkpoint so that a resumed
    world reports the whole run (decoded with validation: a checkpoint is input). Fields an
    older checkpoint lacks take their defaults."""

    deadline_misses: dict[str, int] = {}
    late_commands: dict[str, int] = {}
    robot_ticks: int = 0
    miss_totals: dict[str, int] = {}
    foreign_commands: int = 0
    barrier_timeouts: int = 0
    faults_applied: int = 0
    control_errors: int = 0
    paused_robots: list[str] = []
    run_paused: bool = False
    activity_seqs: dict[str, int] = {}
    resumed_from: list[int] = []
    sensors_resent: int = 0
    miss_ticks: list[int] = []
    ticks_without_sensors: dict[str, int] = {}


def state_from_checkpoint(raw) -> ServiceState:
    """ServiceState of a checkpoint's "service" map; ValueError naming the field if it does not fit."""
    try:
        return msgspec.convert(raw, ServiceState)
    except msgspec.ValidationError as e:
        raise ValueError(f"service state: {e}") from None


class CheckpointKeeper:
    def __init__(self, out: Path | None, *, swarm_id: str, digest: str, every: int = 1, sync_interval: float = 1.0,
                 resume_allowed: bool = True, wall: Callable[[], float] = time.monotonic):
        if every < 1:
            raise ValueError("checkpoint_every must be >= 1")
        self.out = out
        self.path = out / FILE_NAME if out is not None else None  # the slots are .0 and .1
        self.swarm_id, self.digest = swarm_id, digest
        self.every = every
        self.sync_interval = sync_interval  # wall seconds between fsynced checkpoints (0: every one)
        self.resume_allowed = resume_allowed
        self.wall = wall
        self.writer: CheckpointWriter | None = None
        self.last_sync: float | None = None
        self.written = self.synced = self.bytes = self.errors = 0
        self.seconds = 0.0
        self.disk_full = False  # a write failed for a full disk: the world exits DISK_FULL_EXIT at the end
        self.resume_note = ""  # why a checkpoint found was not resumed
        self.already_ended = False

    def due(self, tick: int) -> bool:
        return self.path is not None and tick % self.every == 0

    def save(self, payload: dict, ended: bool = False) -> OSError | None:
        """Write `payload`; fsync it when `ended` or sync_interval has passed. A failure never
        stops the world (it only loses the ability to resume): returned when it is the first
        full disk, for the caller to say on the bus, else logged once."""
        if self.path is None:
            return None
        t0 = time.perf_counter()
        now = self.wall()
        sync = ended or self.last_sync is None or now - self.last_sync >= self.sync_interval
        first_full = None
        try:
            if self.writer is None:
                self.writer = CheckpointWriter(self.out)  # type: ignore[arg-type]
            self.bytes = self.writer.write(payload, sync=sync)
            self.written += 1
            if sync:
                self.last_sync = now
                self.synced += 1
        except OSError as e:
            self.errors += 1
            if self.errors == 1:
                log.error("world: cannot write checkpoint %s: %s", self.path, e)
            if not self.disk_full and is_disk_full(e):  # a full disk after another error is one too
                self.disk_full = True
                first_full = e
        self.seconds += time.perf_counter() - t0
        return first_full

    def find(self, load_world: Callable[[dict], None]) -> dict | None:
        """The checkpoint to resume from, or None (a fresh run; resume_note says why, if a file
        was there). `load_world(snapshot)` raises on a world state that cannot be read."""
        if self.path is None or not self.resume_allowed:
            return None
        try:
            ck = read_checkpoint(self.out)  # type: ignore[arg-type]
        except CheckpointError as e:
            self.resume_note = str(e)
            log.warning("world: not resuming: %s", e)
            return None
        if ck is None:
            return None
        if ck.get("swarm_id") != self.swarm_id or ck.get("digest") != self.digest:
            other = (f"swarm {ck.get('swarm_id')!r}" if ck.get("swarm_id") != self.swarm_id
                     else f"another scenario ({ck.get('scenario')!r}, seed {ck.get('seed')})")
            raise ResumeRefused(f"{self.out} holds the checkpoint of {other}, not of swarm {self.swarm_id!r} with this "
                                f"scenario: use another --out, or --no-resume to start afresh over it")
        why = ""
        if ck.get("format") != FORMAT:
            why = f"checkpoint format {ck.get('format')!r}, this world writes {FORMAT}"
        elif ck.get("ended"):
            self.already_ended = True
            why = f"the run completed (tick {ck.get('tick')})"
        if not why:
            try:
                load_world(ck["world"])  # again when the run starts from it; a bad one is refused here
                state_from_checkpoint(ck.get("service", {}))
            except (ValueError, KeyError, TypeError) as e:
                why = f"the world state in it cannot be read: {e}"
        if why:
            self.resume_note = why
            log.warning("world: not resuming from %s: %s", self.path, why)
            return None
        return ck

    def summary(self, wall_seconds: float) -> dict:
        """world.json's "checkpoint" map."""
        return {
            "slots": [f"{self.path}.{i}" for i in (0, 1)] if self.path else None,
            "every_ticks": self.every, "written": self.written,
            "sync_interval_s": self.sync_interval, "synced": self.synced,
            "bytes": self.bytes, "errors": self.errors,
            "mean_ms": round(1000 * self.seconds / self.written, 3) if self.written else None,
            "share_of_wall": round(self.seconds / wall_seconds, 4) if wall_seconds > 0 else None,
        }

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
