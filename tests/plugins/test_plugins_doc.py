"""docs/plugins.md opens with an example that must work when pasted: its two files and
its command, taken from the page as they stand, in an empty folder, real processes."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "plugins.md"


def _blocks(text: str) -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in re.finditer(r"```(\w+)\n(.*?)```", text, re.S)]


def test_the_opening_example_is_short():
    blocks = _blocks(DOC.read_text())
    (_, py), (_, toml), (_, sh) = blocks[:3]
    assert len(py.splitlines()) + len(toml.splitlines()) <= 22


@pytest.mark.integration
def test_the_opening_example_runs_when_pasted(tmp_path):
    blocks = _blocks(DOC.read_text())
    (lang_py, py), (lang_toml, toml), (lang_sh, sh) = blocks[:3]
    assert (lang_py, lang_toml, lang_sh) == ("python", "toml", "sh")
    for body in (py, toml):
        name = body.splitlines()[0].removeprefix("# ").strip()  # each file says its own name
        (tmp_path / name).write_text(body)
    (command,) = [line for line in sh.splitlines() if line.strip()]
    argv = shlex.split(command)
    assert argv[0] == "swarm"
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env.pop("PYTHONPATH", None)  # found as the page says: from the current directory
    p = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
                       start_new_session=True)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    (run,) = (tmp_path / "runs").iterdir()
    report = json.loads((run / "report.json").read_text())
    assert report["outcome"] == "ok" and report["robots"] == ["robot0", "robot1", "robot2", "robot3"]
    assert "controller spin:Spin" in (run / "logs" / "robot-robot0.log").read_text()
    scenario = json.loads((run / "scenario.json").read_text())
    assert scenario["robots"][0]["controller_params"] == {"turn_rate": 0.2}
