"""Commands that cannot work say so before they start (issue 26): `swarm fault` refuses a
fault the run's topology cannot carry out, `swarm up --live` without foxglove-sdk exits 2
before anything runs, `swarm compose -o` makes its folder, and the compose build context
(the repository minus .dockerignore, as Docker sends it) holds none of the swarm's secrets."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from deploy import _runs
from deploy.cli import main
from monitor import read_records
from tests.helpers import REPO, kill_detached_run, wait_until


def test_compose_makes_the_folder_of_its_output(tmp_path, capsys):
    out = tmp_path / "missing" / "dir" / "compose.json"
    assert main(["compose", "cmommt-paper", "--scale", "r=2", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["services"]["robot-r1"]
    assert (out.parent / "credentials" / "ca.pem").is_file()


# --- the build context, as Docker computes it ------------------------------------------
def _dockerignore_patterns(context: Path) -> list[str]:
    """The .dockerignore lines as Docker reads them: comments and blanks dropped, each
    pattern cleaned (no leading '/' or './', no trailing '/')."""
    f = context / ".dockerignore"
    if not f.exists():
        return []
    out = []
    for line in f.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        assert not line.startswith("!"), "exceptions are not modelled here: keep .dockerignore a plain deny list"
        out.append(os.path.normpath(line.lstrip("/")).replace(os.sep, "/"))
    return out


def _pattern_regex(pattern: str) -> re.Pattern:
    """Docker's pattern language: Go's filepath.Match per path element ('*' and '?' never
    cross '/'), and a '**' element any number of folders (zero included)."""
    elements = pattern.split("/")
    rx = ""
    for k, element in enumerate(elements):
        last = k == len(elements) - 1
        if element == "**":
            rx += ".*" if last else "(?:[^/]*/)*"
            continue
        rx += "".join("[^/]*" if c == "*" else "[^/]" if c == "?" else re.escape(c) for c in element)
        rx += "" if last else "/"
    return re.compile(rx + r"\Z", re.S)


def build_context(context: Path) -> list[str]:
    """Every file Docker sends as the build context: a path is left out when a pattern
    matches it or one of its parent folders (moby's MatchesOrParentMatches)."""
    rxs = [_pattern_regex(p) for p in _dockerignore_patterns(context)]

    def ignored(rel: str) -> bool:
        pieces = rel.split("/")
        return any(rx.match("/".join(pieces[:k])) for rx in rxs for k in range(1, len(pieces) + 1))

    files = []
    for root, dirs, names in os.walk(context):
        base = Path(root).relative_to(context).as_posix()
        prefix = "" if base == "." else base + "/"
        dirs[:] = [d for d in dirs if not ignored(prefix + d)]
        files += [prefix + n for n in names if not ignored(prefix + n)]
    return files


def test_the_pattern_matcher_reads_docker_patterns():
    assert _pattern_regex("**/credentials").match("deploy/x/credentials")
    assert _pattern_regex("**/credentials").match("credentials")
    assert not _pattern_regex("**/credentials").match("deploy/credentials.py")
    assert _pattern_regex("runs").match("runs") and not _pattern_regex("runs").match("deploy/runs")
    assert _pattern_regex("*.egg-info").match("a.egg-info") and not _pattern_regex("*.egg-info").match("x/a.egg-info")
    assert _pattern_regex("**/__pycache__").match("monitor/__pycache__")


def test_compose_writes_no_secret_into_the_image_build_context(capsys):
    """`swarm compose S -o deploy/compose.json`, as docs/compose.md says: the credentials land
    next to the file, inside the repository that is the build context; Docker must not send
    them (and so no COPY can bake them into the image)."""
    folder = REPO / "deploy" / f"compose-test-{uuid.uuid4().hex[:8]}"  # never a user's deploy/credentials
    try:
        out = folder / "compose.json"
        assert main(["compose", "cmommt-paper", "--scale", "r=2", "-o", str(out)]) == 0
        doc = json.loads(out.read_text())
        context = (out.parent / doc["services"]["world"]["build"]["context"]).resolve()
        assert context == REPO.resolve()
        secrets = sorted((out.parent / s["file"]).resolve() for s in doc["secrets"].values())
        assert secrets and all(p.is_file() for p in secrets)  # written, inside the context's folder
        assert all(context in p.parents for p in secrets)
        sent = set(build_context(context))
        leaked = [p for p in secrets if p.relative_to(context).as_posix() in sent]
        assert not leaked, f"the build context holds the swarm's secrets: {leaked[:3]}"
        for needed in ("pyproject.toml", "README.md", "deploy/Dockerfile", "deploy/cli.py", "swarm_bus/__init__.py",
                       "monitor/__init__.py", "robot_agent/__init__.py", "world_service/__init__.py"):
            assert needed in sent, f"{needed}: the Dockerfile copies it, .dockerignore must not leave it out"
        # the Dockerfile copies folders of the context, none of them a credential folder
        copies = [ln.split()[1:-1] for ln in (REPO / "deploy" / "Dockerfile").read_text().splitlines()
                  if ln.startswith("COPY ")]
        assert not [src for srcs in copies for src in srcs if "credential" in src]
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# --- swarm up --live without its extra ----------------------------------------------------
def test_live_without_foxglove_exits_2_before_anything_starts(tmp_path):
    """foxglove-sdk is installed here: the child hides it (None in sys.modules makes its import
    fail), as on a machine without the [live] extra."""
    out = tmp_path / "run"
    code = ("import sys; sys.modules['foxglove'] = None; from deploy.cli import main; "
            f"sys.exit(main(['up', 'cmommt-paper', '--scale', 'r=2', '--ticks', '5', '--live', '0', '--out', {str(out)!r}, "
            "'--no-progress']))")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        stdout, stderr = p.communicate(timeout=180)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(10)
    assert p.returncode == 2, stdout + stderr
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "foxglove-sdk" in lines[0] and "[live]" in lines[0], stderr
    assert "ws://" not in stdout and not out.exists()  # nothing started, no run folder


# --- swarm fault on a run whose topology cannot carry the fault out ---------------------------
LONG = """
name = "star"
ticks = 200000
seed = 4
[world]
targets = 2
[monitor]
plots = false
[[robots]]
name = "r"
count = 2
"""


@pytest.fixture
def detached(tmp_path):
    """A run started with `swarm up -d` (a star: the launcher's hub), killed whatever happens."""
    out = tmp_path / "runs" / "star"
    try:
        yield out
    finally:
        kill_detached_run(out)


@pytest.mark.integration
def test_a_router_fault_on_a_star_run_is_refused_up_front(tmp_path, detached, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    sc = tmp_path / "star.toml"
    sc.write_text(LONG)

    def swarm(*args):
        capsys.readouterr()
        code = main(list(args))
        got = capsys.readouterr()
        return code, got.out, got.err

    code, out, err = swarm("up", str(sc), "-d", "--out", "runs/star")
    assert code == 0, out + err
    run_id = out.splitlines()[0]
    wait_until(lambda: (_runs.read_json(detached / _runs.RUN_FILE) or {}).get("state") == "running", 120,
               interval=0.2, what="every process live")
    hand = (detached / "launcher.log").read_text().split()
    i = hand.index("fault")
    fault_args = hand[i + 1:hand.index("KIND", i)]
    code, out, err = swarm("fault", "router", *fault_args, "--wait", "20")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and "no router process" in lines[0], out + err
    assert "accepted" not in out
    code, out, err = swarm("fault", "kill", "r1", *fault_args, "--wait", "20")  # the supervisor carries this one
    assert code == 0 and "accepted: kill r1" in out, out + err
    wait_until(lambda: any(r["rec"] == "fault" for r in read_records(detached / "trace.rec")), 60, interval=0.1,
               what="the kill applied at the next barrier")
    code, out, err = swarm("down", run_id)
    assert code == 0, out + err
    rep = json.loads((detached / "report.json").read_text())
    assert [f["kind"] for f in rep["faults"]] == ["kill"] and rep["faults"][0]["result"] == "ok", rep["faults"]
    assert not [p for p in rep["problems"] if p["code"] == "fault_failed"], rep["problems"]


def test_the_monitor_takes_the_router_faults_carrier_from_the_launchers_topology(tmp_path):
    """run.json's topology (written by `swarm up` before the monitor starts) says whether the
    supervisor runs a router it can kill: only `--router` (or router faults in the scenario) does."""
    from monitor._service import ROUTER_PROCESS_TOPOLOGY, MonitorService
    from swarm_bus import parse_scenario

    sc = parse_scenario({"name": "t", "ticks": 10, "robots": [{"name": "r", "count": 1}], "monitor": {"plots": False}})
    svc = MonitorService(sc, "t", tmp_path)
    try:
        svc.note_alive("supervisor", True)
        router = {"kind": "router", "target": "router", "params": {}}
        assert svc._no_carrier(router) == ""  # no run.json: not `swarm up`'s run, the supervisor answers
        for topology, refused in ((ROUTER_PROCESS_TOPOLOGY, False), ("star (hub is a router)", True),
                                  ("peer mesh", True), ("joined router", True)):
            (tmp_path / "run.json").write_text(json.dumps({"topology": topology}))
            why = svc._no_carrier(router)
            assert bool(why) == refused and (not why or f"topology: {topology}" in why), (topology, why)
        assert svc._no_carrier({"kind": "kill", "target": "r0", "params": {}}) == ""  # the supervisor's, as before
    finally:
        svc.writer.close()
    # the launcher's own words for the topology in which the router is its supervisor's child
    from deploy._launch_plan import ROUTER_PROCESS

    assert ROUTER_PROCESS == ROUTER_PROCESS_TOPOLOGY


def test_up_connect_refuses_a_scenario_with_router_faults(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(LONG.replace("ticks = 200000", "ticks = 100") + '[[faults]]\nat = 10\nkind = "router"\n')
    assert main(["up", str(f), "--connect", "tcp/127.0.0.1:1", "--insecure", "--out", str(tmp_path / "r")]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "router faults" in err[0], err
    assert not (tmp_path / "r").exists()  # nothing started
