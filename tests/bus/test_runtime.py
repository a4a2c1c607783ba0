"""swarm_bus.runtime: die_with_parent, write_json_atomic, wait_until and process_pool.

wait_until and write_json_atomic are pure (no process started); die_with_parent and the pool
start real processes (a parent killed by SIGKILL, spawned workers that report what they run with)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import psutil
import pytest

from swarm_bus import ManualClock, WallClock, runtime
from swarm_bus.runtime import die_with_parent, process_pool, wait_until, write_json_atomic

REPO = Path(__file__).resolve().parents[2]


# --- wait_until -------------------------------------------------------------------
def test_wait_until_on_a_manual_clock_times_out_in_clock_seconds_and_no_wall_time():
    clock = ManualClock(100.0)
    calls = []
    t0 = time.monotonic()
    assert wait_until(lambda: calls.append(clock.now()), 3600.0, clock=clock, poll=0.5) is False
    # a wall-clock wait of an hour: would not return within the test's life
    assert time.monotonic() - t0 < 60
    assert clock.now() == 3700.0
    assert calls[0] == 100.0 and calls[-1] == 3700.0  # asked once more at the timeout
    assert len(calls) == 7201


def test_wait_until_returns_the_predicates_first_true_value_and_stops_asking():
    clock = ManualClock()
    seen = []

    def ready():
        seen.append(clock.now())
        return "yes" if clock.now() >= 2.0 else None

    assert wait_until(ready, 10.0, clock=clock, poll=1.0) == "yes"
    assert seen == [0.0, 1.0, 2.0]


def test_wait_until_never_sleeps_past_the_timeout_and_backs_off_to_max_poll():
    clock = ManualClock()
    times = []
    assert not wait_until(lambda: times.append(clock.now()), 1.0, clock=clock, poll=0.1, max_poll=0.4)
    gaps = [round(b - a, 6) for a, b in zip(times, times[1:])]
    assert gaps == [0.1, 0.2, 0.4, 0.3]  # doubled to max_poll, the last cut to the timeout


def test_wait_until_with_a_zero_poll_on_a_manual_clock_is_refused():
    with pytest.raises(ValueError, match="poll"):
        wait_until(lambda: False, 1.0, clock=ManualClock(), poll=0)
    with pytest.raises(ValueError, match="poll"):
        wait_until(lambda: False, 1.0, poll=-1)


def test_wait_until_on_the_wall_clock_sees_another_thread_make_it_true():
    flag = threading.Event()
    threading.Timer(0.05, flag.set).start()
    assert wait_until(flag.is_set, 30.0, clock=WallClock(), poll=0.01) is True


def test_manual_clock_sleep_moves_it_at_once():
    clock = ManualClock(1.0)
    clock.sleep(2.5)
    assert clock.now() == 3.5
    with pytest.raises(ValueError):
        clock.sleep(-1)


# --- write_json_atomic ------------------------------------------------------------
def test_write_json_atomic_writes_the_text_json_dumps_would(tmp_path):
    obj = {"b": 1, "a": [1.5, None], "c": Path("x")}
    p = tmp_path / "r.json"
    write_json_atomic(p, obj, default=str)
    assert p.read_text() == json.dumps(obj, indent=2, sort_keys=True, default=str)
    write_json_atomic(p, {"z": 1, "y": 2}, indent=1, sort_keys=False)
    assert p.read_text() == '{\n "z": 1,\n "y": 2\n}'
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r.json"]


def test_write_json_atomic_that_cannot_encode_leaves_the_old_file_and_no_temporary(tmp_path):
    p = tmp_path / "r.json"
    p.write_text('{"old": 1}')
    with pytest.raises(TypeError):
        write_json_atomic(p, {"x": object()})
    assert p.read_text() == '{"old": 1}'
    assert sorted(x.name for x in tmp_path.iterdir()) == ["r.json"]


def test_write_json_atomic_runs_before_replace_after_the_new_text_is_safe(tmp_path):
    p = tmp_path / "r.json"
    p.write_text("old")
    seen = []
    write_json_atomic(p, [1], before_replace=lambda: seen.append((p.read_text(), (tmp_path / "r.json.tmp").read_text())))
    assert seen == [("old", json.dumps([1], indent=2, sort_keys=True))]
    assert p.read_text() == "[\n  1\n]"


# --- die_with_parent --------------------------------------------------------------
def gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


MIDDLE = """
import subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", sys.argv[1]])
print(child.pid, flush=True)
time.sleep(600)
"""
CHILD = """
import sys, time
sys.path.insert(0, {repo!r})
from swarm_bus.runtime import die_with_parent
die_with_parent()
print("armed", flush=True)
time.sleep(600)
"""


def line_within(stream, timeout: float) -> str:
    """One line from a child's pipe, or an AssertionError after `timeout` s (a bare readline
    would hang the test if the child never printed)."""
    line: list[str] = []
    threading.Thread(target=lambda: line.append(stream.readline()), daemon=True).start()
    assert wait_until(lambda: line, timeout, poll=0.01), f"no line from the child in {timeout} s"
    return line[0]


@pytest.mark.integration
def test_a_child_that_asked_to_die_with_its_parent_dies_when_the_parent_is_sigkilled():
    middle = subprocess.Popen([sys.executable, "-c", MIDDLE, CHILD.format(repo=str(REPO))], stdout=subprocess.PIPE,
                              text=True, start_new_session=True)
    pid = None
    try:
        pid = int(line_within(middle.stdout, 60))
        assert line_within(middle.stdout, 60).strip() == "armed"
        assert not gone(pid)
        middle.kill()
        middle.wait(30)
        assert wait_until(lambda: gone(pid), 30, poll=0.02), f"pid {pid} outlived its parent"
    finally:
        for p in (middle.pid, pid):
            if p is not None:
                try:
                    os.kill(p, signal.SIGKILL)
                except OSError:
                    pass
        middle.wait(30)


@pytest.mark.integration
def test_die_with_parent_exits_at_once_when_the_parent_is_already_gone():
    code = (f"import sys; sys.path.insert(0, {str(REPO)!r}); from swarm_bus.runtime import die_with_parent; "
            "die_with_parent(int(sys.argv[1])); print('ran')")
    gone_parent = subprocess.run([sys.executable, "-c", code, "1"], capture_output=True, text=True, timeout=120)
    assert gone_parent.returncode == 1 and "ran" not in gone_parent.stdout
    here = subprocess.run([sys.executable, "-c", code, str(os.getpid())], capture_output=True, text=True, timeout=120)
    assert here.returncode == 0 and "ran" in here.stdout, here.stderr


# --- process_pool -----------------------------------------------------------------
def test_a_pool_of_one_runs_in_this_process_in_order_as_each_is_asked_for():
    ran = []
    before = os.environ.get("OPENBLAS_NUM_THREADS")  # as this test finds it (another may have set it)

    def job(x):
        ran.append(x)
        return x * x

    with process_pool(1) as pool:
        results = pool.map(job, [1, 2, 3], chunksize=1)
        assert ran == []  # lazy, as a pool's map: the caller records each result as it comes
        assert next(results) == 1 and ran == [1]
        assert list(results) == [4, 9]
        assert pool.submit(job, 5).result() == 25
    assert os.environ.get("OPENBLAS_NUM_THREADS") == before


def test_a_pool_of_one_raises_a_jobs_error_where_its_result_is_read():
    def job(x):
        raise KeyError(x)

    with process_pool(1) as pool:
        with pytest.raises(KeyError):
            list(pool.map(job, [1]))
        assert isinstance(pool.submit(job, 2).exception(), KeyError)



POOL_SCRIPT = """
import ctypes, json, os, sys
sys.path.insert(0, {repo!r})
import numpy  # the parent has numpy (and its BLAS threads) before the pool starts


def blas_threads(_):
    libs = sorted({{line.split()[-1] for line in open("/proc/self/maps") if "openblas" in line.lower()}})
    lib = ctypes.CDLL(libs[0])
    for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads64_", "openblas_get_num_threads"):
        if hasattr(lib, name):
            return [getattr(lib, name)(), os.getppid(), os.environ.get("OPENBLAS_NUM_THREADS")]
    raise RuntimeError("no openblas thread count in " + libs[0])


if __name__ == "__main__":
{body}
"""


def run_pool_script(tmp_path: Path, body: str) -> list:
    script = tmp_path / "pool.py"
    script.write_text(POOL_SCRIPT.format(repo=str(REPO), body=textwrap.indent(textwrap.dedent(body), "    ")))
    env = {k: v for k, v in os.environ.items() if not k.endswith("_NUM_THREADS")}
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.integration
@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: BLAS runs one thread whatever the pool does")
def test_pool_workers_run_one_blas_thread_though_the_parent_imported_numpy_first(tmp_path):
    out = run_pool_script(tmp_path, """
        from swarm_bus.runtime import process_pool
        here = blas_threads(0)
        with process_pool(2) as pool:
            workers = list(pool.map(blas_threads, range(4), chunksize=1))
        print(json.dumps([here, workers, os.environ.get("OPENBLAS_NUM_THREADS")]))
    """)
    here, workers, after = out
    assert here[0] > 1  # the parent's own BLAS keeps its threads: the limit is the workers'
    assert [w[0] for w in workers] == [1, 1, 1, 1], workers
    assert all(w[2] == "1" for w in workers)
    assert after is None  # the parent's environment as it was once the pool is closed


@pytest.mark.integration
def test_pool_workers_die_with_their_parent_and_run_the_initializer(tmp_path):
    marks = tmp_path / "marks"
    marks.mkdir()
    out = run_pool_script(tmp_path, f"""
        from swarm_bus.runtime import process_pool
        from pathlib import Path
        with process_pool(2, initializer=Path.touch, initargs=(Path({str(marks)!r}) / "init",)) as pool:
            print(json.dumps([list(pool.map(blas_threads, range(2))), os.getpid()]))
    """)
    workers, parent = out
    assert all(w[1] == parent for w in workers)
    assert (marks / "init").exists()


@pytest.mark.integration
def test_pool_workers_are_killed_when_their_parent_is_sigkilled(tmp_path):
    script = tmp_path / "hold.py"
    script.write_text(textwrap.dedent(f"""
        import os, sys, time
        sys.path.insert(0, {str(REPO)!r})
        from swarm_bus.runtime import process_pool

        def hold(_):
            # one write: print's two (the pid, the newline) interleave between the two workers
            # where stdout is unbuffered (PYTHONUNBUFFERED=1): two pids on one line, then an empty one
            os.write(1, f"{{os.getpid()}}\\n".encode())
            time.sleep(600)

        if __name__ == "__main__":
            with process_pool(2) as pool:
                list(pool.map(hold, range(2)))
    """))
    # stderr: the killed pool's resource tracker says it cleaned up the pool's semaphores
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                              start_new_session=True, cwd=tmp_path)
    pids: list[int] = []
    try:
        pids = [int(line_within(parent.stdout, 60)) for _ in range(2)]
        assert not any(gone(p) for p in pids)
        parent.kill()
        parent.wait(30)
        assert wait_until(lambda: all(gone(p) for p in pids), 30, poll=0.02), f"workers {pids} outlived the pool's parent"
    finally:
        for p in (parent.pid, *pids):
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass
        parent.wait(30)


def test_runtime_is_a_public_module_of_swarm_bus():
    import swarm_bus

    assert swarm_bus.runtime is runtime and "runtime" in swarm_bus.__all__


SIGNAL_CHILD = Path(__file__).resolve().parent / "stop_signal_child.py"


def _signal_child(mode: str) -> str:
    done = subprocess.run([sys.executable, str(SIGNAL_CHILD), mode], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_stop_signal_taken_by_another_thread_reaches_the_handler_at_once():
    assert _signal_child("stop_signals") == f"True [{int(signal.SIGTERM)}]"


def test_ablation_a_plain_python_handler_misses_that_signal():
    # CPython runs it only when the main thread sees the flag, which the busy thread clears: not
    # within the 3 s (it runs later, once the main thread checks again, so the list may hold it)
    assert _signal_child("plain").startswith("False ")


def test_stop_signals_as_a_block_puts_the_old_handler_and_wakeup_fd_back():
    assert _signal_child("context") == f"True [{int(signal.SIGTERM)}] True -1"


QUEUE_CHILD = Path(__file__).resolve().parent / "simplequeue_child.py"


def _queue_child(*args: str) -> str:
    done = subprocess.run([sys.executable, str(QUEUE_CHILD), *args], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_a_simplequeue_get_a_signal_interrupted_past_its_timeout_waits_for_the_next_put():
    # why MonitorService.wake exists (a stop handler puts, so the main loop's get returns)
    out = _queue_child()
    if out.startswith("Empty"):
        pytest.skip(f"this Python's SimpleQueue.get keeps its timeout through a signal ({out})")
    assert out == "still waiting"


def test_a_put_wakes_that_get():
    got, waited = _queue_child("put").split()
    assert got == "item" and float(waited) >= 1.4, (got, waited)
