"""The supervisor: owns the OS processes of a run, as `docker compose` owns containers.

* Children are started with ``subprocess`` (never a bare fork: the launcher has a
  Zenoh session open), each in its own session/process group, with
  ``PR_SET_PDEATHSIG = SIGKILL`` so that a child dies even if the launcher itself is
  SIGKILLed. The death signal fires when the *thread* that forked the child ends, so
  every spawn happens on one worker thread that lives as long as the supervisor.
* Each child's stdout and stderr go, line by line with a time and name prefix, to
  ``LOG_DIR/<name>.log`` (``robot/r3`` -> ``robot-r3.log``).
* Process faults arrive as ``ProcessControl`` on ``supervisor/control``: kill
  (SIGKILL), stop (SIGTERM), pause (SIGSTOP), resume (SIGCONT), restart (the same id,
  ``--incarnation k+1``), replace (restart with ``params.body`` / ``params.controller``),
  start (what each does to a process: deploy/_actions.CONTROLS, as `swarm sim` carries them out
  too); a kill/stop with ``params.restart_after`` (seconds; world-kill, monitor-kill)
  is followed by a restart of the same process that long after it is gone. Each is answered with ``ProcessReport(done|failed, request)``; for restart,
  replace and start "done" is sent only once the new process's liveliness token is seen.
* A robot started with its bus attached (restart, replace, start) gets ``--impair RULE``
  for every run-time impairment rule in force (``impairment_flags``): a new subscriber
  never hears the ImpairmentControls sent before it existed.
* Every exit is reported (``ProcessReport(exited)``, ``expected`` false when nobody asked).
* Several hosts: each host's ``swarm node`` (deploy/_node.py) is this same supervisor with
  ``owns`` (the processes placed on its host: controls for any other are left to their
  own supervisor, not refused) and ``report_key`` (its own key, ``node/HOST/report``,
  which only its principal may put on).
* ``close()`` (also run by ``atexit`` and by the launcher's signal handlers) leaves no
  child behind: SIGTERM to each process group, then SIGKILL.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Callable

from swarm_bus import runtime

from ._actions import MootControl, carry_out
from ._child import (Child, ExitRecord, OutputScan, ProcessSpec, exit_detail, exit_reason, impairment_flags,
                     log_file_name)

RESUME_LIVE_TIMEOUT = 5.0  # wall seconds a resumed process may take to show its liveliness token again
ROUTER = "router"  # the process name of the run's Zenoh router (`swarm up` with a router process)
# A router fault waits this long before the kill, so that what the router has already taken
# (the last broadcasts and truth before the barrier) leaves it first.
ROUTER_SETTLE = 0.5
_SIGNALS = {"kill": signal.SIGKILL, "stop": signal.SIGTERM, "pause": signal.SIGSTOP, "resume": signal.SIGCONT}


# Die with the parent: setpriv where it exists, else runtime's prctl as the child's pre-exec hook.
_SETPRIV = shutil.which("setpriv")


def dying_with_parent(argv: list[str]) -> tuple[list[str], dict]:
    """The argv and Popen keywords of a child that gets SIGKILL when its parent thread ends."""
    if _SETPRIV:
        return [_SETPRIV, "--pdeathsig", "KILL", "--", *argv], {}
    return argv, ({"preexec_fn": runtime.die_with_parent} if runtime.CAN_DIE_WITH_PARENT else {})




class Supervisor:
    """Starts, signals, restarts and reaps child processes; optionally driven over a Bus.

    `on_exit(child, record)` is called (on a pump thread) after every exit.
    `bus` (a swarm_bus.Bus) enables ProcessControl handling, ProcessReport publishing
    and liveliness waits; without it the supervisor is a plain process manager."""

    def __init__(self, log_dir: str | Path, bus=None, *, swarm_id: str = "", live_timeout: float = 30.0,
                 stop_timeout: float = 5.0, on_exit: Callable[[Child, ExitRecord], None] | None = None,
                 owns: Callable[[str], bool] | None = None, report_key: Callable[[str], str] | None = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.bus = bus
        self.swarm_id = swarm_id
        self.live_timeout = live_timeout
        self.stop_timeout = stop_timeout
        self.on_exit = on_exit
        # which control targets are this supervisor's (None: all); the others' supervisor answers them
        self.owns = owns
        self.report_key = report_key  # swarm id -> the key reports go on (default supervisor/report)
        self.children: dict[str, Child] = {}
        self._lock = threading.RLock()
        self._live_cond = threading.Condition(self._lock)
        self.alive: dict[str, bool] = {}
        self._puts: dict[str, int] = {}  # liveliness PUTs seen per process name
        self._publish_lock = threading.Lock()
        self._jobs: queue.Queue = queue.Queue()
        self._closed = False
        self.cancelled = False  # set by cancel_waits(): every wait_live gives up
        self.ending_reason = ""  # set when the run is over: from then on every exit is expected
        self.pending_restarts: set[str] = set()  # restart_after timers still running
        # every ProcessControl carried out: the launcher checks each against the monitor's applied
        # faults (a control nobody asked for is a forged one that only the transport's ACL stops)
        self.controls_done: list[dict] = []
        self.started_at = time.time()
        self.log_error: tuple[str, OSError] | None = None  # (process, error): the first log write that failed
        self._worker = threading.Thread(target=self._work, name="supervisor", daemon=True)
        self._worker.start()
        atexit.register(self.close)
        if bus is not None:
            self.attach(bus, swarm_id)

    def attach(self, bus, swarm_id: str) -> None:
        """Start taking ProcessControl and watching liveliness on `bus` (the launcher opens
        its session after starting a router, so this can come after the first spawn)."""
        from swarm_bus import ProcessControl, keys

        self.bus = bus
        self.swarm_id = swarm_id
        bus.watch_alive(self._on_alive)
        bus.subscribe(keys.supervisor_control(swarm_id), self._on_control, expect=ProcessControl,
                      check=lambda m, k: None if m.src == "monitor" else "not from the monitor")
        own = self._report_key()
        bus.watch_forgeries(own, (own,))

    def _report_key(self) -> str:
        from swarm_bus import keys

        return self.report_key(self.swarm_id) if self.report_key else keys.supervisor_report(self.swarm_id)

    # --- the worker thread: every spawn and every request runs here ---------
    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            fn, args, done = job
            try:
                done.result = fn(*args)
            except BaseException as e:  # handed back to the caller
                done.error = e
            done.set()

    def _call(self, fn, *args, timeout: float | None = None):
        """Run fn on the worker thread and wait for its result."""
        if threading.current_thread() is self._worker:
            return fn(*args)
        done = threading.Event()
        done.result, done.error = None, None  # type: ignore[attr-defined]
        self._jobs.put((fn, args, done))
        if not done.wait(timeout):
            raise TimeoutError(f"supervisor did not finish {fn.__name__} within {timeout}s")
        if done.error is not None:  # type: ignore[attr-defined]
            raise done.error  # type: ignore[attr-defined]
        return done.result  # type: ignore[attr-defined]

    # --- public API ---------------------------------------------------------
    def add(self, spec: ProcessSpec) -> Child:
        with self._lock:
            if spec.name in self.children:
                raise ValueError(f"process {spec.name!r} is already supervised")
            child = self.children[spec.name] = Child(spec)
            child.incarnation = spec.first_incarnation - 1
            return child

    def start(self, spec_or_name: ProcessSpec | str) -> Child:
        """Start a process (adding it first when given a spec). Returns at once; see wait_live."""
        if isinstance(spec_or_name, ProcessSpec):
            child = self.add(spec_or_name)
        else:
            child = self.children[spec_or_name]
        self._call(self._spawn, child)
        return child

    def signal(self, name: str, action: str) -> None:
        """kill / stop / pause / resume a running process (MootControl if it is not running)."""
        if action not in _SIGNALS:
            raise ValueError(f"action {action!r}: allowed are {', '.join(_SIGNALS)}")
        carry_out(_Processes(self, live=False), action, name)

    def restart(self, name: str, params: dict | None = None, wait_live: bool = True) -> Child:
        """Kill if running, then start again with incarnation + 1 (params body/controller: replace)."""
        child = self._child(name)
        before = self._call(self._restart, child, params or {})
        if wait_live and self.bus is not None:
            self.wait_live(name, after=before)
        return child

    def wait_live(self, name: str, timeout: float | None = None, after: int | None = None) -> None:
        """Block until `name`'s liveliness token is seen (a new one if `after` PUTs were counted before)."""
        timeout = self.live_timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        with self._live_cond:
            while True:
                seen = self._puts.get(name, 0) > (after or 0) and self.alive.get(name, False)
                if seen:
                    return
                if self.cancelled:
                    raise InterruptedError(f"gave up waiting for {name}: interrupted")
                child = self.children.get(name)
                if child is not None and child.popen is not None and not child.running:
                    raise RuntimeError(f"{name} exited (code {child.popen.returncode}) before it was live; "
                                       f"see {self.log_dir / log_file_name(name)}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"{name} was not live within {timeout:.0f}s; see {self.log_dir / log_file_name(name)}")
                self._live_cond.wait(min(left, 0.2))

    def cancel_waits(self) -> None:
        """Make every current and future wait_live raise InterruptedError (Ctrl-C during start-up)."""
        self.cancelled = True
        with self._live_cond:
            self._live_cond.notify_all()

    def start_many(self, specs: list[ProcessSpec], max_starting: int = 8, timeout: float | None = None,
                   progress: Callable[[int], None] | None = None) -> None:
        """Start processes with at most `max_starting` not yet live at once, so that a
        hundred Python interpreters do not all import zenoh on two cores at the same moment."""
        pending: list[str] = []
        started = 0
        for spec in specs:
            while len(pending) >= max_starting:
                self.wait_live(pending.pop(0), timeout)
                started += 1
                if progress:
                    progress(started)
            self.start(spec)
            pending.append(spec.name)
        for name in pending:
            self.wait_live(name, timeout)
            started += 1
            if progress:
                progress(started)

    def running(self) -> list[str]:
        with self._lock:
            return [n for n, c in self.children.items() if c.running]

    def exits(self) -> dict[str, list[dict]]:
        with self._lock:
            return {n: [r.__dict__.copy() for r in c.exits] for n, c in self.children.items()}

    def stop_process(self, name: str, timeout: float | None = None, reason: str = "stopped by the launcher") -> None:
        """SIGTERM the process group, SIGKILL after `timeout`."""
        child = self._child(name)
        self._terminate(child, self.stop_timeout if timeout is None else timeout, reason)

    def close(self, timeout: float | None = None) -> None:
        """Stop every child (SIGTERM, then SIGKILL after `timeout`); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            children = list(self.children.values())
        timeout = self.stop_timeout if timeout is None else timeout
        for c in children:
            if c.running:
                c.expected_exit = c.expected_exit or "stopped at shutdown"
                self._killpg(c, signal.SIGCONT)  # a paused process cannot handle SIGTERM
                self._killpg(c, signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for c in children:
            if c.popen is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    c.popen.wait(max(0.0, deadline - time.monotonic()))
        for c in children:
            # the group too: a grandchild must not survive its parent
            self._killpg(c, signal.SIGKILL)
            if c.popen is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    c.popen.wait(5)
        for c in children:
            if c.pump is not None:
                c.pump.join(2)
        self._jobs.put(None)
        self._worker.join(2)
        with contextlib.suppress(Exception):
            atexit.unregister(self.close)

    # --- internals (worker thread) ------------------------------------------
    def _child(self, name: str) -> Child:
        with self._lock:
            if name not in self.children:
                known = ", ".join(sorted(self.children)) or "none"
                raise KeyError(f"no process named {name!r} (supervised: {known})")
            return self.children[name]

    def _spawn(self, child: Child) -> None:
        if self._closed:
            raise RuntimeError("supervisor is closed")
        if child.running:
            raise RuntimeError(f"{child.spec.name} is already running (pid {child.pid})")
        if child.pump is not None:
            child.pump.join(5)  # the previous incarnation's output is fully written first
        child.incarnation += 1
        child.started_at = time.monotonic()
        child.expected_exit = ""
        child.paused = False
        if child.spec.incarnation_flag:
            child.impair = self.impairment_flags()
        argv = child.argv()
        env = dict(os.environ)
        env["PYTHONUNBUFFERED"] = "1"
        env.update(child.spec.env)
        argv, kwargs = dying_with_parent(argv)
        log = open(self.log_dir / log_file_name(child.spec.name), "ab", buffering=0)  # a line per write(), no buffer to lose
        self._log(child, log, f"{_stamp()} {child.spec.name} | --- start incarnation {child.incarnation}: {' '.join(child.argv())}\n".encode())
        try:
            child.popen = self._forked(child, env, log)
            if child.popen is None:
                child.popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                               stderr=subprocess.STDOUT, env=env, cwd=child.spec.cwd,
                                               start_new_session=True, close_fds=True, **kwargs)
        except OSError as e:
            self._log(child, log, f"{_stamp()} {child.spec.name} | --- could not start: {e}\n".encode())
            log.close()
            raise RuntimeError(f"could not start {child.spec.name}: {e}") from None
        child.pump = threading.Thread(target=self._pump, args=(child, child.popen, child.incarnation, log),
                                      name=f"log-{child.spec.name}", daemon=True)
        child.pump.start()
        self._report(child.spec.name, "started", pid=child.pid, incarnation=child.incarnation)

    def _forked(self, child: Child, env: dict, log):
        """The process from the spec's fork server, or None (none, or unreachable: spawn instead)."""
        if child.spec.fork is None:
            return None
        try:
            return child.spec.fork(child.argv(), env, child.spec.cwd)
        except OSError as e:
            self._log(child, log, f"{_stamp()} {child.spec.name} | --- fork server unavailable ({e}): spawning\n".encode())
            return None

    def _pump(self, child: Child, popen: subprocess.Popen, incarnation: int, log) -> None:
        """Copy the child's output into its log with a prefix; then reap it and report the exit."""
        prefix = f" {child.spec.name}"
        scan = OutputScan()
        try:
            assert popen.stdout is not None
            for line in iter(popen.stdout.readline, b""):
                line = line.rstrip(b"\n")
                child.last_line = line.decode(errors="replace")[-500:]
                # a log that cannot be written (a full disk) still drains the pipe: the child must not block on it
                self._log(child, log, f"{_stamp()}{prefix} | ".encode() + line + b"\n")
                scan.feed(line)
        except (OSError, ValueError):
            pass
        rc = popen.wait()
        from swarm_bus.disk import DISK_FULL_EXIT

        with self._lock:
            expected, reason = exit_reason(child.expected_exit, self.ending_reason, rc, child.spec.exits_at_end,
                                           DISK_FULL_EXIT)
            record = ExitRecord(incarnation, popen.pid, rc, expected, reason, round(time.time() - self.started_at, 3),
                                scan.said(), scan.crash_tick)
            child.exits.append(record)
        with contextlib.suppress(Exception):
            log.write(f"{_stamp()}{prefix} | --- exited with code {rc} ({record.reason})\n".encode())
            log.close()
        self._report(child.spec.name, "exited", pid=popen.pid, returncode=rc, incarnation=incarnation,
                     expected=record.expected, detail=exit_detail(record))
        if self.on_exit is not None:
            with contextlib.suppress(Exception):
                self.on_exit(child, record)

    def _log(self, child: Child, log, data: bytes) -> None:
        try:
            log.write(data)
        except OSError as e:
            if self.log_error is None:
                self.log_error = (child.spec.name, e)

    def _killpg(self, child: Child, sig: int) -> bool:
        if child.popen is None:
            return False
        try:
            os.killpg(child.popen.pid, sig)
            return True
        except (ProcessLookupError, PermissionError):
            return False

    def _signal(self, child: Child, action: str) -> None:
        if action in ("kill", "stop"):
            child.expected_exit = f"{action} requested"
            if child.paused:
                self._killpg(child, signal.SIGCONT)  # SIGTERM waits on a stopped process otherwise
        self._killpg(child, _SIGNALS[action])
        child.paused = action == "pause" or (child.paused and action not in ("resume",))
        if action in ("kill", "stop"):
            # "done" once it is gone: a second kill at the same barrier then finds it not running
            # and fails, every time, as deploy/sim.py has it (not depending on how fast it was reaped)
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.popen.wait(self.stop_timeout)  # type: ignore[union-attr]

    def _terminate(self, child: Child, timeout: float, reason: str) -> None:
        if not child.running:
            return
        child.expected_exit = reason
        self._killpg(child, signal.SIGCONT)
        self._killpg(child, signal.SIGTERM)
        try:
            child.popen.wait(timeout)  # type: ignore[union-attr]
        except subprocess.TimeoutExpired:
            self._killpg(child, signal.SIGKILL)
            child.popen.wait(5)  # type: ignore[union-attr]
        self._killpg(child, signal.SIGKILL)  # leftovers in its group

    def _restart(self, child: Child, params: dict) -> int:
        """Returns the count of liveliness PUTs seen before the new process was started."""
        if child.running:
            child.expected_exit = "restart requested"
            self._killpg(child, signal.SIGKILL)
            child.popen.wait(5)  # type: ignore[union-attr]
        if params:
            if not child.spec.incarnation_flag:
                raise ValueError(f"{child.spec.name} cannot be replaced (only robots take body/controller)")
            over: list[str] = []
            for key in ("body", "controller"):
                if key in params:
                    over += [f"--{key}", str(params[key])]
            child.overrides = over
        name = child.spec.name
        if self.bus is not None:
            # the old token must be gone first, so the PUT we wait for is the new process's
            deadline = time.monotonic() + self.live_timeout
            with self._live_cond:
                while self.alive.get(name, False) and time.monotonic() < deadline:
                    self._live_cond.wait(0.05)
        with self._lock:
            before = self._puts.get(name, 0)
        self._spawn(child)
        return before

    def impairment_flags(self) -> list[str]:
        """``--impair RULE_JSON`` for every rule set at run time and still in force: the
        supervisor's bus takes every ImpairmentControl like any process's (deploy/_child.py)."""
        engine = getattr(self.bus, "impairment", None)
        return [] if engine is None else impairment_flags(engine.rules)

    # --- bus side -----------------------------------------------------------
    def _on_alive(self, name: str, alive: bool) -> None:  # zenoh thread: bookkeeping only
        with self._live_cond:
            self.alive[name] = alive
            if alive:
                self._puts[name] = self._puts.get(name, 0) + 1
            self._live_cond.notify_all()

    def _on_control(self, msg, key: str) -> None:  # zenoh thread: hand over at once
        if self.owns is not None and not self.owns(msg.target):
            return  # placed on another host: its node carries it out and answers
        threading.Thread(target=self._handle_control, args=(msg,), name="supervisor-request", daemon=True).start()

    def _handle_control(self, msg) -> None:
        """Carry out one ProcessControl; the spawn itself runs on the worker thread."""
        wall_time = round(time.time() - self.started_at, 3)
        try:
            child = self._child(msg.target)
            if msg.target == ROUTER and msg.action in ("kill", "stop", "restart"):
                self._router_outage(child, msg)
            else:
                carry_out(_Processes(self, live=True), msg.action, msg.target, msg.params)
                after = (msg.params or {}).get("restart_after")
                if msg.action in ("kill", "stop") and isinstance(after, (int, float)) and not isinstance(after, bool):
                    # world-kill / monitor-kill: nobody else is left to ask for the restart
                    self.restart_later(msg.target, float(after))
        except Exception as e:
            self._report(msg.target, "failed", request=msg.request, detail=f"{msg.action}: {e}",
                         moot=isinstance(e, MootControl))
            return
        # Only what was carried out: a control that failed (a second kill of a robot already
        # gone) changed nothing, and the monitor records it as failed, not as applied.
        with self._lock:
            self.controls_done.append({"action": msg.action, "target": msg.target, "request": msg.request,
                                       "src": msg.src, "wall_time": wall_time})
        c = self.children[msg.target]
        self._report(msg.target, "done", request=msg.request, pid=c.pid, incarnation=c.incarnation, detail=msg.action)

    def _router_outage(self, child: Child, msg) -> None:
        """Kill the router, start it again on the same endpoint after params.restart_after
        seconds, and return once every process that was live before is live again (a paused
        one reconnects when it is resumed, and its resume waits for that).

        The supervisor's own session is a client of that router: whatever it publishes while
        the router is down is lost, so the report goes out only after the reconnection, when
        the monitor (which waits for it, holding the lockstep barrier) can hear it."""
        after = (msg.params or {}).get("restart_after") or 0.0
        if not isinstance(after, (int, float)) or isinstance(after, bool) or after < 0:
            raise ValueError(f"restart_after {after!r}: expected a number of seconds >= 0")
        if not child.running:
            raise RuntimeError(f"{child.spec.name} is not running")
        with self._lock:
            # the processes this supervisor runs (not itself, not a passing `swarm fault`)
            live = {n for n, a in self.alive.items() if a and n != ROUTER and n in self.children}
            puts = {n: self._puts.get(n, 0) for n in live}
        time.sleep(ROUTER_SETTLE)
        child.expected_exit = f"router fault ({msg.action})"
        self._call(self._signal, child, "kill", timeout=30)
        time.sleep(float(after))
        before = self._call(self._restart, child, {}, timeout=60)
        if self.bus is None:
            return
        self.wait_live(ROUTER, after=before)
        deadline = time.monotonic() + self.live_timeout
        with self._live_cond:
            while True:
                missing = sorted(n for n in live if not (self.alive.get(n) and self._puts.get(n, 0) > puts[n])
                                 and self.children[n].running and not self.children[n].paused)
                if not missing:
                    return
                if self.cancelled:
                    raise InterruptedError("gave up waiting for the reconnection: interrupted")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"not live again {self.live_timeout:.0f}s after the router came back: "
                                       f"{', '.join(missing)}")
                self._live_cond.wait(min(left, 0.2))

    def restart_later(self, name: str, delay: float) -> None:
        """Start `name` again (same spec, next incarnation) once it has exited and `delay` s passed."""
        with self._lock:
            self.pending_restarts.add(name)
        threading.Thread(target=self._restart_later, args=(name, max(0.0, delay)),
                         name="supervisor-restart-after", daemon=True).start()

    def _restart_later(self, name: str, delay: float) -> None:
        try:
            child = self._child(name)
            if child.popen is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.popen.wait(10)
            time.sleep(delay)
            if self._closed or child.running:
                return
            before = self._call(self._restart, child, {}, timeout=60)
            self.wait_live(name, after=before)
        except Exception as e:
            self._report(name, "failed", detail=f"restart_after: {e}")
        finally:
            with self._lock:
                self.pending_restarts.discard(name)

    def _report(self, target: str, event: str, *, request: int = 0, pid: int = 0, returncode: int | None = None,
                detail: str = "", incarnation: int = 0, expected: bool = False, moot: bool = False) -> None:
        if self.bus is None:
            return
        from swarm_bus import ProcessReport, keys

        fields = dict(target=target, event=event, request=request, pid=pid, detail=detail[:4000],
                      returncode=None if returncode is None else max(-1024, min(1024, returncode)),
                      incarnation=max(0, incarnation), expected=expected, moot=moot)
        try:
            with self._publish_lock:  # not self._lock: zenoh's thread takes that one in _on_alive
                self.bus.publish(self._report_key(), ProcessReport(**fields))
        except Exception as e:  # closed session at shutdown
            print(f"supervisor: could not publish report for {target}: {e}", file=sys.stderr)


class _Processes:
    """deploy/_actions.Processes over a supervisor's OS processes. `live` (a ProcessControl's):
    a control that leaves a process running is done once its liveliness token is seen."""

    def __init__(self, sup: Supervisor, live: bool):
        self.sup, self.live = sup, live

    def is_running(self, name: str) -> bool:
        child = self.sup._child(name)
        # asked on the worker thread, after every signal and start queued before (a kill waits for the exit)
        return self.sup._call(lambda: child.running, timeout=30)

    def signal(self, name: str, action: str) -> None:
        sup = self.sup
        with sup._lock:
            puts_before = sup._puts.get(name, 0)
        sup._call(sup._signal, sup._child(name), action, timeout=30)
        if self.live and action == "resume" and sup.bus is not None and not sup.alive.get(name, False):
            # paused past its lease: "done" once its liveliness token is back, so that the
            # barrier the resume is applied at does not race the process's reconnection
            sup.wait_live(name, timeout=min(sup.live_timeout, RESUME_LIVE_TIMEOUT), after=puts_before)

    def replace(self, name: str, overrides: dict) -> None:
        before = self.sup._call(self.sup._restart, self.sup._child(name), overrides, timeout=60)
        if self.live:
            self.sup.wait_live(name, after=before)

    def restart(self, name: str) -> None:
        self.replace(name, {})

    start = restart  # not running (the table says): the next incarnation, nothing to end first


def _stamp() -> str:
    t = time.time()
    return time.strftime("%H:%M:%S", time.localtime(t)) + f".{int(t * 1000) % 1000:03d}"
