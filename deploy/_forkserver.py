"""A fork server for robots: one pre-imported template process forks every robot.

A robot process spends almost all of its start-up importing (numpy, msgspec, zenoh's
module, the agent's code): a hundred of them on two cores took minutes. The template
(``python -m deploy._forkserver --socket PATH``) imports all of that once and then only
forks; a forked robot runs ``robot_agent._process.main`` with its own command line.

Zenoh must not be *initialised* in the parent of a fork (ZENOH_NOTES: a child of a
process with an open session hangs in ``zenoh.open``): the template imports the module
and never opens a session; each robot opens its own after the fork.

The robot is the supervisor's child as a spawned one is: the supervisor makes itself a
child subreaper (PR_SET_CHILD_SUBREAPER) and the template forks twice (the middle process
exits at once), so the robot is reparented to the supervisor, which waits for it by pid
(``ForkedProcess``: the part of ``subprocess.Popen`` the supervisor uses). The robot then
does what ``Popen(start_new_session=True)`` and ``setpriv --pdeathsig KILL`` did: its own
session and process group, SIGKILL when the supervisor dies, stdout and stderr into the
pipe the supervisor passed along (SCM_RIGHTS), stdin from /dev/null, the environment and
working directory of the request. Signals (kill, SIGSTOP pauses, SIGTERM) reach it as
they reached a spawned robot.

Restarts go through the same template, so a restarted robot runs the same code from the
same imports: replay stays exact (its randomness comes from the run's seed, never from
the process).
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
from pathlib import Path

from swarm_bus.runtime import die_with_parent, wait_until

PR_SET_CHILD_SUBREAPER = 36
MAX_REQUEST = 1 << 20


def _prctl():
    try:
        return ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):
        return None


def become_subreaper() -> bool:
    """Make this process the reaper of its orphaned descendants (Linux only)."""
    prctl = _prctl()
    return prctl is not None and prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) == 0


# --- the template process ----------------------------------------------------------
def _read_exact(conn: socket.socket, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        part = conn.recv(n - len(buf))
        if not part:
            raise EOFError("connection closed")
        buf += part
    return buf


def _robot_child(request: dict, out_fd: int, conn: socket.socket, reaper: int) -> None:
    """In the forked robot: become what a spawned robot was, then run it. Never returns."""
    code = 1
    try:
        _close_listener()
        # until the middle process is gone and the supervisor has us (1: the supervisor is gone)
        wait_until(lambda: os.getppid() in (reaper, 1), 5.0, poll=0.001)
        # Only now: the death signal follows the parent of the moment (the middle one would fire it).
        die_with_parent(reaper)  # never run orphaned: exits unless the supervisor is the parent now
        os.setsid()
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGCHLD, signal.SIGPIPE):
            signal.signal(sig, signal.SIG_DFL)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(out_fd, 1)
        os.dup2(out_fd, 2)
        os.close(null)
        os.close(out_fd)
        conn.sendall(struct.pack("!q", os.getpid()))
        conn.close()
        os.environ.clear()
        os.environ.update(request["env"])
        if request.get("cwd"):
            os.chdir(request["cwd"])
        argv = list(request["argv"])
        sys.argv = ["robot_agent", *argv]
        # stdout/stderr are the pipe now; line buffering as PYTHONUNBUFFERED gave the spawned robot
        sys.stdout = os.fdopen(1, "w", buffering=1)
        sys.stderr = os.fdopen(2, "w", buffering=1)
        from robot_agent import main

        code = main(argv)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)


_LISTENER: list = []  # the template's listening socket: a robot closes its copy


def _close_listener() -> None:
    for s in _LISTENER:
        with contextlib.suppress(OSError):
            s.close()


def _serve_one(conn: socket.socket, reaper: int) -> None:
    size = struct.unpack("!I", _read_exact(conn, 4))[0]
    if size == 0:
        return  # wait_ready's probe
    if size > MAX_REQUEST:
        raise ValueError("request too large")
    msg, fds, _, _ = socket.recv_fds(conn, size, 1)
    while len(msg) < size:
        msg += _read_exact(conn, size - len(msg))
    if len(fds) != 1:
        raise ValueError("expected the output pipe")
    request = json.loads(msg)
    middle = os.fork()
    if middle == 0:  # the middle process: fork the robot and leave, so the robot is reparented
        try:
            if os.fork() == 0:
                _robot_child(request, fds[0], conn, reaper)
        finally:
            os._exit(0)
    os.close(fds[0])
    os.waitpid(middle, 0)


def serve(path: str, reaper: int) -> int:
    # Everything a robot imports, once, here (none of it opens a session).
    import numpy  # noqa: F401
    import zenoh  # noqa: F401  (the module only: no session may exist in a parent of a fork)

    import robot_agent  # noqa: F401  (its process module too)
    import robot_agent.controllers  # noqa: F401
    import swarm_bus  # noqa: F401

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
    srv = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    srv.bind(path)
    srv.listen(64)
    _LISTENER.append(srv)
    srv.settimeout(0.2)
    print(f"fork server ready on {path}", flush=True)
    while not stop.is_set() and os.getppid() == reaper:
        try:
            conn, _ = srv.accept()
        except socket.timeout:
            continue
        with conn:
            conn.settimeout(10)
            try:
                _serve_one(conn, reaper)
            except Exception as e:  # a bad request never ends the server
                print(f"fork server: request failed: {type(e).__name__}: {e}", flush=True)
    srv.close()
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
    return 0


# --- the supervisor's side ----------------------------------------------------------
class ForkedProcess:
    """A robot forked by the template and reparented to this process: the part of
    subprocess.Popen that the supervisor uses (pid, poll, wait, returncode, stdout)."""

    def __init__(self, pid: int, stdout) -> None:
        self.pid = pid
        self.stdout = stdout
        self.returncode: int | None = None
        self._done = threading.Event()
        self._reaper = threading.Thread(target=self._reap, name=f"reap-{pid}", daemon=True)
        self._reaper.start()

    def _reap(self) -> None:
        while True:
            try:
                _, status = os.waitpid(self.pid, 0)
            except ChildProcessError:
                status = None
            except InterruptedError:
                continue
            break
        self.returncode = os.waitstatus_to_exitcode(status) if status is not None else -1
        self._done.set()

    def poll(self) -> int | None:
        return self.returncode if self._done.is_set() else None

    def wait(self, timeout: float | None = None) -> int:
        if not self._done.wait(timeout):
            raise subprocess.TimeoutExpired(f"pid {self.pid}", timeout or 0)
        return self.returncode  # type: ignore[return-value]


def fork_robot(path: str, argv: list[str], env: dict[str, str], cwd: str | None, timeout: float = 10.0) -> ForkedProcess:
    """Ask the template at `path` for a robot running `argv` (the arguments after
    ``python -m robot_agent``). Raises OSError if the template cannot be reached."""
    read_fd, write_fd = os.pipe()
    try:
        payload = json.dumps({"argv": argv, "env": env, "cwd": cwd}).encode()
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(timeout)
            s.connect(path)
            s.sendall(struct.pack("!I", len(payload)))
            socket.send_fds(s, [payload], [write_fd])
            os.close(write_fd)
            write_fd = -1
            pid = struct.unpack("!q", _read_exact(s, 8))[0]
    except BaseException:
        os.close(read_fd)
        if write_fd >= 0:
            os.close(write_fd)
        raise
    return ForkedProcess(pid, os.fdopen(read_fd, "rb"))


def wait_ready(path: str, popen, timeout: float = 60.0) -> bool:
    """True once the template listens at `path` (False if it exited or timed out)."""
    def answered() -> str | None:
        if popen.poll() is not None:
            return "exited"
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            try:
                s.connect(path)
                s.sendall(struct.pack("!I", 0))  # an empty request: refused, but proves it listens
                return "listening"
            except OSError:
                return None

    return wait_until(answered, timeout, poll=0.05) == "listening"


class Template:
    """The robots' template as the launcher runs it: started once, every robot forked from it
    (restarts included), stopped at the end."""

    def __init__(self, popen, path: str, folder: str) -> None:
        self.popen, self.path, self.folder = popen, path, folder

    @classmethod
    def start(cls, log_path, timeout: float) -> Template | None:
        """The template, listening; None where the launcher cannot be the robots' reaper (not
        Linux) or the template does not come up (the robots are then spawned as before)."""
        import tempfile

        from .supervisor import dying_with_parent

        if not become_subreaper():
            return None
        folder = tempfile.mkdtemp(prefix="swarm-fork-")  # short: a unix socket path has at most 107 bytes
        path = os.path.join(folder, "template.sock")
        argv, kwargs = dying_with_parent([sys.executable, "-m", "deploy._forkserver", "--socket", path,
                                          "--reaper", str(os.getpid())])
        log = open(log_path, "ab")
        try:
            popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                     cwd=str(Path(__file__).resolve().parent.parent),
                                     start_new_session=True, env=dict(os.environ, PYTHONUNBUFFERED="1"), **kwargs)
        finally:
            log.close()
        template = cls(popen, path, folder)
        if not wait_ready(path, popen, timeout):
            template.stop()
            return None
        return template

    def forker(self, skip: int):
        """A ProcessSpec.fork: the robot's argv after its first `skip` words (`python -m robot_agent`)."""
        def fork(argv: list[str], env: dict, cwd):
            # the launcher's own folder, as a spawned child would inherit it: the template runs in
            # the repository, and a relative --out (runs/x) names a folder from where `swarm up` ran
            return fork_robot(self.path, argv[skip:], env, cwd or os.getcwd())

        return fork

    def stop(self) -> None:
        import shutil

        self.popen.terminate()
        try:
            self.popen.wait(5)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait(5)
        shutil.rmtree(self.folder, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m deploy._forkserver", description="pre-imported template that forks robots")
    ap.add_argument("--socket", required=True)
    ap.add_argument("--reaper", type=int, default=None, help="pid the robots are reparented to (default: our parent)")
    args = ap.parse_args(argv)
    return serve(args.socket, args.reaper or os.getppid())


if __name__ == "__main__":
    sys.exit(main())
