"""What a user sees when the driver cannot start: one line, exit 2, nothing started (no
pybullet needed)."""

from __future__ import annotations

import subprocess
import sys


def run(*args: str, code: str = "pass") -> subprocess.CompletedProcess:
    prog = f"import sys; {code}; from husky_driver.driver import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", prog, *args], capture_output=True, text=True, timeout=60)


def test_bad_arguments_exit_2_with_one_line():
    for args, words in ((["--robot", "r/0"], "robot id"), (["--robot", "r0", "--rate", "0"], "--rate"),
                        (["--robot", "r0", "--start", "1,2"], "--start"),
                        (["--robot", "r0", "--metres-per-unit", "-1"], "--metres-per-unit"),
                        (["--robot", "r0", "--command-timeout", "0"], "--command-timeout")):
        p = run(*args)
        assert p.returncode == 2 and words in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)


def test_without_pybullet_it_says_how_to_install_it():
    p = run("--robot", "r0", code="sys.modules['pybullet'] = None")  # as if it were not installed
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip() == "husky-driver: pybullet is not installed (pip install 'husky-driver[sim]')"
