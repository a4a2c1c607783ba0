"""A reader that goes away early (`swarm trace RUN --json | head`) ends the command quietly:
no BrokenPipeError traceback, exit 0."""

import subprocess
import sys

from monitor import RecordWriter
from tests.helpers import REPO


def test_a_pipe_closed_early_gives_no_traceback(tmp_path):
    path = tmp_path / "trace.rec"
    with RecordWriter(path) as w:
        for t in range(20_000):  # far more than a pipe's buffer holds
            w.append({"rec": "event", "wall": float(t), "m": {"k": "event", "src": "world", "seq": t + 1,
                                                             "name": "note", "source": "world", "fields": {"t": t}}})
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "trace", str(path), "--json"], cwd=REPO,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert p.stdout.readline()  # as `head -1` does: one line, then it stops reading
        p.stdout.close()
        err = p.stderr.read().decode()
        assert p.wait(60) == 0, err
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert "Traceback" not in err and "BrokenPipe" not in err, err
