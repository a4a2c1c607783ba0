"""The robots' fork server (deploy/_forkserver.py): a forked robot is what a spawned one was.

The checks run in a helper process (it makes itself a child subreaper, which the test
process must not become: orphans of other tests would be reparented to it). Exact replay
through the fork server (restart, replace and join included) is tests/chaos's: `swarm up`
forks every robot by default.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

HELPER = textwrap.dedent(r"""
    import json, os, signal, subprocess, sys, tempfile, time
    from deploy import _forkserver as fs

    out = {"subreaper": fs.become_subreaper(), "me": os.getpid()}
    folder = tempfile.mkdtemp(prefix="fs-test-")
    path = os.path.join(folder, "t.sock")
    template = subprocess.Popen([sys.executable, "-m", "deploy._forkserver", "--socket", path,
                                 "--reaper", str(os.getpid())], stdout=subprocess.DEVNULL)
    try:
        out["ready"] = fs.wait_ready(path, template, 60)
        env = dict(os.environ, PROBE="from-the-request")
        # --help: prints and exits 0; its output comes through the pipe we passed
        p = fs.fork_robot(path, ["--help"], env, None)
        out["killable_ppid"] = None
        out["help_ppid"] = int(open(f"/proc/{p.pid}/stat").read().rsplit(")", 1)[1].split()[1]) if os.path.exists(f"/proc/{p.pid}/stat") else None
        text = p.stdout.read().decode()
        out["help_rc"] = p.wait(20)
        out["help_text"] = "usage: python -m robot_agent" in text
        # a bad scenario: the robot's own error and exit code 2, as a spawned one gives
        p = fs.fork_robot(path, ["--id", "r0", "--scenario", "/nonexistent.toml", "--swarm-id", "x"], env, None)
        text = p.stdout.read().decode()
        out["bad_rc"] = p.wait(20)
        out["bad_text"] = "robot_agent:" in text
        # a robot that waits for a hub that is not there: its own session and group; signals reach it
        p = fs.fork_robot(path, ["--id", "r0", "--scenario", "cmommt-paper", "--swarm-id", "x", "--zenoh-mode", "client",
                                 "--connect", "tcp/127.0.0.1:9", "--connect-timeout-ms", "-1"], env, None)
        time.sleep(0.5)
        out["killable_ppid"] = int(open(f"/proc/{p.pid}/stat").read().rsplit(")", 1)[1].split()[1])
        out["own_session"] = os.getsid(p.pid) == p.pid and os.getpgid(p.pid) == p.pid
        out["not_ours_session"] = os.getsid(p.pid) != os.getsid(0)
        os.killpg(p.pid, signal.SIGSTOP)
        time.sleep(0.2)
        out["stopped"] = open(f"/proc/{p.pid}/stat").read().rsplit(")", 1)[1].split()[0] == "T"
        os.killpg(p.pid, signal.SIGCONT)
        os.killpg(p.pid, signal.SIGKILL)
        out["killed_rc"] = p.wait(20)
        # without its template: an OSError, so that the supervisor spawns instead
        template.terminate()
        template.wait(10)
        try:
            fs.fork_robot(path, ["--help"], env, None)
            out["no_template"] = "forked"
        except OSError:
            out["no_template"] = "OSError"
    finally:
        template.kill()
        template.wait()
    print(json.dumps(out))
""")


def test_forked_robot_is_the_supervisors_child_in_its_own_session_and_takes_signals():
    done = subprocess.run([sys.executable, "-c", HELPER], cwd=REPO, capture_output=True, text=True, timeout=180,
                          env=dict(os.environ, PYTHONPATH=str(REPO)))
    assert done.returncode == 0, done.stdout + done.stderr
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["subreaper"] and out["ready"], out
    assert out["help_rc"] == 0 and out["help_text"], out
    assert out["bad_rc"] == 2 and out["bad_text"], out
    assert out["killable_ppid"] == out["me"], out  # reparented to the subreaper: it can wait for it
    assert out["own_session"] and out["not_ours_session"], out
    assert out["stopped"] and out["killed_rc"] == -9, out
    assert out["no_template"] == "OSError", out
