"""The small runtime kit every process of ours shares, written once.

- die_with_parent: the kernel kills this process when its parent dies (PR_SET_PDEATHSIG),
  and a parent already gone before that is seen (the signal would never come).
- write_json_atomic: a JSON file replaced at once (swarm_bus.disk.write_atomic underneath).
- wait_until: a predicate polled until true or a timeout, on an injectable clock (a
  ManualClock's timeout takes no wall time).
- stop_signals / install_stop_signals: SIGTERM and SIGINT to a handler promptly, whichever thread
  the kernel gave them to (a plain Python handler can wait for good: see stop_signals).
- stacks_on_signal: every thread's Python stack to stderr on SIGUSR1, so a process that
  hangs can say where (`kill -USR1 <pid>`; the launcher's logs keep stderr).
- process_pool: spawned workers that die with their parent and run one BLAS thread each,
  or this process itself when workers <= 1.
- calm_gc: what a long-lived process built at start-up out of the collector's sight, and
  young-generation passes rarer (a world's and a robot's per-tick messages die by refcount).

No Zenoh, and nothing of ours above swarm_bus.
"""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import gc
import json
import os
import signal
import threading
import time
from concurrent.futures import Executor, Future
from pathlib import Path
from typing import Any, Callable, Iterator

from ._clock import Clock, ManualClock
from .disk import write_atomic

PR_SET_PDEATHSIG = 1
# The BLAS/OpenMP pools numpy may start: read once, when the library loads (so at numpy's import).
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

# Looked up once here: a pre-exec hook (between fork and exec) may call prctl and nothing else.
try:
    _prctl = ctypes.CDLL(None, use_errno=True).prctl
except (OSError, AttributeError):  # not Linux
    _prctl = None

CAN_DIE_WITH_PARENT = _prctl is not None


def die_with_parent(parent: int | None = None) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies, even by SIGKILL (Linux;
    elsewhere nothing). With `parent` (the pid the caller expects as its parent): a parent
    that died before the request was made never sends the signal, so exit(1) at once
    instead of running orphaned. Safe as a subprocess pre-exec hook when `parent` is None."""
    if _prctl is not None:
        _prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if parent is not None and os.getppid() != parent:
        os._exit(1)


STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def _ignore(signum, frame) -> None:
    pass  # installed only so that the C-level handler runs and writes to the wakeup fd


def install_stop_signals(handler: Callable[[int], Any], signals: tuple[int, ...] = STOP_SIGNALS) -> Callable[[], None]:
    """stop_signals without the block: returns what undoes it (a process's main may drop it)."""
    wanted = set(signals)
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)  # set_wakeup_fd's demand: a signal handler must never block
    old_fd = signal.set_wakeup_fd(write_fd, warn_on_full_buffer=False)
    old = {s: signal.signal(s, _ignore) for s in signals}

    def read() -> None:
        while True:
            try:
                data = os.read(read_fd, 64)
            except OSError:
                return
            if not data:
                return
            for signum in data:
                if signum == 0:
                    return  # undo()'s own byte (0 is no signal)
                if signum in wanted:
                    handler(signum)

    reader = threading.Thread(target=read, name="stop-signals", daemon=True)
    reader.start()

    def undo() -> None:
        for s, h in old.items():
            signal.signal(s, h)
        signal.set_wakeup_fd(old_fd)
        try:
            os.write(write_fd, b"\0")
        except OSError:
            pass
        reader.join(1.0)
        os.close(write_fd)
        os.close(read_fd)

    return undo


@contextlib.contextmanager
def stop_signals(handler: Callable[[int], Any], signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """Call `handler(signum)` once per delivery of each of `signals`, on a thread of its own,
    until the block ends (then the old handlers are back). Main thread only.

    Why not signal.signal alone: CPython (3.11) runs a Python handler only once the main thread
    sees its eval-breaker flag, and a signal the kernel hands to another thread (one of Zenoh's)
    may never set that flag for the main thread, so the handler waits for good in an idle
    process. The C-level handler always writes the signal's number to the wakeup fd, whatever
    thread it runs on; this reads it."""
    undo = install_stop_signals(handler, signals)
    try:
        yield
    finally:
        undo()


def calm_gc() -> None:
    """Everything built so far (modules, scenario, world or brain) lives as long as the process:
    out of the collector's sight (gc.freeze), and a young-generation pass every 50,000 container
    allocations instead of 700. The messages a tick builds are freed by reference counting; the
    collector only walked them (callgrind, world at 100 robots: 7 percent of the step)."""
    gc.freeze()
    gc.set_threshold(50_000, 20, 100)


def stacks_on_signal(signum: int = signal.SIGUSR1) -> None:
    """On `signum`, write every thread's stack to stderr and go on (faulthandler: it works even
    while the main thread is stuck inside a C call, where a Python handler would never run)."""
    faulthandler.register(signum, all_threads=True, chain=False)


def write_json_atomic(path: str | Path, obj: Any, *, indent: int | None = 2, sort_keys: bool = True,
                      default: Callable[[Any], Any] | None = None,
                      before_replace: Callable[[], None] | None = None) -> None:
    """`path` replaced at once by ``json.dumps(obj, indent=, sort_keys=, default=)``: a crash
    never leaves half a file; an object that cannot be encoded or a full disk leaves the old
    file and no temporary. `before_replace`: see swarm_bus.disk.write_atomic."""
    text = json.dumps(obj, indent=indent, sort_keys=sort_keys, default=default)
    write_atomic(path, text, before_replace=before_replace)


def wait_until(predicate: Callable[[], Any], timeout: float, *, clock: Clock | None = None, poll: float = 0.01,
               max_poll: float | None = None) -> Any:
    """Call `predicate` until it returns a true value (returned), at most `timeout` seconds of
    `clock` (default: wall seconds); False once they have passed, after one last call at the
    end. Between calls it sleeps `poll` seconds (doubled each time up to `max_poll`, if
    given) on the clock: a clock's own ``sleep`` when it has one (a ManualClock moves on at
    once: a test's timeout takes no wall time), else time.sleep."""
    if poll < 0 or (poll == 0 and isinstance(clock, ManualClock)):
        raise ValueError(f"poll must be > 0 on a clock that only moves when slept on, >= 0 otherwise (got {poll})")
    now = clock.now if clock is not None else time.monotonic
    sleep = getattr(clock, "sleep", time.sleep)
    end = now() + timeout
    pause = poll
    while True:
        value = predicate()
        if value:
            return value
        left = end - now()
        if left <= 0:
            return False
        sleep(min(pause, left))
        if max_poll is not None:
            pause = min(2 * pause, max_poll)


# --- one process pool -----------------------------------------------------------
class SerialExecutor(Executor):
    """The pool of one worker: every job in this process, when its result is asked for (map is
    lazy, as a pool's: a caller that records each result as it comes loses little to a kill)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as e:  # as a worker's: the error is the future's, raised where it is read
            future.set_exception(e)
        return future

    def map(self, fn, *iterables, timeout=None, chunksize=1) -> Iterator:
        return (fn(*args) for args in zip(*iterables))


def _start_worker(parent: int, initializer: Callable | None, initargs: tuple) -> None:
    die_with_parent(parent)
    if initializer is not None:
        initializer(*initargs)


@contextlib.contextmanager
def _one_blas_thread_for_children() -> Iterator[None]:
    """THREAD_VARS = 1 (those not set already) in this process's environment while the pool
    starts workers: a spawned worker has them before it imports numpy, which is the only time
    they count. This process's own BLAS, loaded already, keeps its threads."""
    ours = [v for v in THREAD_VARS if v not in os.environ]
    for v in ours:
        os.environ[v] = "1"
    try:
        yield
    finally:
        for v in ours:
            if os.environ.get(v) == "1":
                del os.environ[v]


@contextlib.contextmanager
def process_pool(workers: int, initializer: Callable | None = None, initargs: tuple = ()) -> Iterator[Executor]:
    """An Executor of `workers` processes (map, submit, as concurrent.futures'). Each worker is
    spawned (a fresh interpreter: forking a process that holds threads is unsafe), dies with
    this process (die_with_parent) and runs one BLAS/OpenMP thread (the jobs are many and
    small: more threads only fight over the cores); then `initializer(*initargs)`.
    workers <= 1: a SerialExecutor in this process, and no initializer (this is no worker)."""
    if workers <= 1:
        with SerialExecutor() as serial:
            yield serial
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with _one_blas_thread_for_children():
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_start_worker, initargs=(os.getpid(), initializer, initargs)) as pool:
            yield pool
