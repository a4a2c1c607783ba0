"""What tests share: the repository's path, free ports, process spawning that never leaves a
process behind, waiting for a condition, and `swarm up` to its end. Tests import these from
here; tests/conftest.py only turns some of them into fixtures."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]



def _signal_masks(pid: int) -> str:
    """Each thread's pending, blocked and caught signals (Linux /proc): why a signal went unheard."""
    lines = []
    for task in sorted(Path(f"/proc/{pid}/task").glob("*")):
        try:
            fields = dict(line.split(":\t", 1) for line in (task / "status").read_text().splitlines() if ":\t" in line)
        except OSError:
            continue
        lines.append(f"thread {task.name} {fields.get('Name', '').strip()}: " + " ".join(
            f"{k}={fields.get(k, '').strip()}" for k in ("SigPnd", "ShdPnd", "SigBlk", "SigIgn", "SigCgt")))
    return "\n".join(lines) + "\n"


class Spawner:
    """Starts `python -m module args...` children in their own process groups."""

    def __init__(self, log_dir: Path):
        self.log_dir = log_dir
        self.procs: list[subprocess.Popen] = []

    def __call__(self, module: str, *args: str, name: str | None = None, env: dict | None = None) -> subprocess.Popen:
        name = name or module.replace(".", "_")
        log = open(self.log_dir / f"{name}-{len(self.procs)}.log", "wb")
        full_env = dict(os.environ)
        full_env["PYTHONUNBUFFERED"] = "1"
        if env:
            full_env.update(env)
        p = subprocess.Popen([sys.executable, "-m", module, *args], stdout=log, stderr=subprocess.STDOUT,
                             cwd=REPO, env=full_env, start_new_session=True)
        p.log_path = log.name  # type: ignore[attr-defined]
        self.procs.append(p)
        return p

    def log(self, p: subprocess.Popen) -> str:
        return Path(p.log_path).read_text(errors="replace") + getattr(p, "diagnosis", "")  # type: ignore[attr-defined]

    def wait_or_stacks(self, p: subprocess.Popen, timeout: float) -> int | None:
        """p's exit code within `timeout`; else None, after asking it (SIGUSR1, which our
        processes answer with every thread's stack on stderr) where it is stuck, so the log
        a failing test shows says where."""
        try:
            return p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.diagnosis = _signal_masks(p.pid)  # type: ignore[attr-defined]  # log() adds it
            try:
                p.send_signal(signal.SIGUSR1)
                p.wait(timeout=2)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
            return None

    def cleanup(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass



def wait_until(predicate, timeout: float = 10.0, interval: float = 0.02, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = predicate()
        if v:
            return v
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout}s waiting for {what}")


def run_swarm_up(*args: str, timeout: float = 300) -> tuple[int, str]:
    """`python -m deploy.cli up ARGS...` to its end; its whole process group is killed if it
    overruns or the test fails while waiting. Returns (exit code, output)."""
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", *args, "--no-progress"], cwd=REPO,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        text, _ = p.communicate(timeout=timeout)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    return p.returncode, text.decode(errors="replace")


def restore_environ(saved: dict[str, str]) -> list[str]:
    """Put os.environ back as `saved` had it (pytest's own PYTEST_* aside); the names that differed."""
    changed = sorted(k for k in saved.keys() | os.environ.keys()
                     if not k.startswith("PYTEST_") and saved.get(k) != os.environ.get(k))
    for k in changed:
        if k in saved:
            os.environ[k] = saved[k]
        else:
            os.environ.pop(k, None)
    return changed


def bench_module(name: str):
    """bench/NAME.py loaded as a module (bench/ is scripts, not a package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, REPO / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def stopping_bus_stats(logs: Path, process: str) -> dict:
    """The bus counters (Bus.stats) that `process` (its log's name: robot-r0, world) logged as it
    stopped, its last incarnation's: robot_agent's "stopping; bus {...}" line."""
    import ast

    lines = [ln for ln in (Path(logs) / f"{process}.log").read_text().splitlines() if "stopping; bus " in ln]
    return ast.literal_eval(lines[-1].split("stopping; bus ", 1)[1])


def kill_detached_run(out) -> None:
    """SIGKILL a `swarm up -d` run's launcher (from its run.json) and every descendant, if it
    still runs: a detached launcher is no child of the test, so kill_tree cannot reach it."""
    import psutil

    from deploy import _runs

    info = _runs.read_json(out / _runs.RUN_FILE) or {}
    pid = info.get("launcher_pid")
    if not (isinstance(pid, int) and _runs.launcher_alive(info)):
        return
    try:
        kids = psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        kids = []
    for k in kids:
        try:
            k.kill()
        except psutil.NoSuchProcess:
            pass
    try:
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def kill_tree(p: subprocess.Popen) -> None:
    """SIGKILL a launcher's process group and every descendant (the supervisor gives its
    children groups of their own; they would die by PR_SET_PDEATHSIG anyway, this does not
    rely on it), then reap it."""
    import psutil

    if p.poll() is None:
        try:
            kids = psutil.Process(p.pid).children(recursive=True)
        except psutil.NoSuchProcess:
            kids = []
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        for c in kids:
            try:
                c.kill()
            except psutil.NoSuchProcess:
                pass
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        pass
