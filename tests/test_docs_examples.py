"""Every example of README.md and docs/*.md runs as written, and the README's sample output
is what the demo prints today.

Each page's fenced blocks are read in order and carried out in a scratch folder of the
page's own, as a reader would: a `sh` block runs in bash (`-e -o pipefail`, the project's
venv first on PATH, so `swarm`, `pip` and `pytest` are its), a `python` block in the venv's
Python, and a `python`/`toml` block whose first line is `# NAME.py` / `# NAME.toml` is that
file, written into the folder for the blocks after it. `text` blocks (usage synopses, sample
output) and other `toml` blocks (fragments) are not run. Every block must say its language,
so no command hides in an untagged block. A runnable block that cannot run here is listed in
SKIP with the reason; the test prints how many ran and were skipped, and why.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUNNABLE = ("sh", "python")
LANGUAGES = ("sh", "python", "toml", "text", "json")
FILE_HEADER = re.compile(r"^# ([A-Za-z0-9_.-]+\.(?:py|toml))$")
BLOCK_TIMEOUT = 180.0  # seconds; a hung example fails rather than hanging the suite

# (page, the block's first line) -> why it is not run here. Each entry must match a block.
SKIP = {
    ("README.md", "make demo   # creates .venv, installs, runs the embedded default swarm (10 robots, one killed "
                  "and restarted)"):
        "make test and make chaos run for many minutes; the demo itself is run by "
        "test_the_readme_sample_is_what_the_demo_prints",
    ("docs/usage.md", "make demo          # or: swarm demo"):
        "the demo: run by test_the_readme_sample_is_what_the_demo_prints",
    ("docs/usage.md", "scp lab-a.tgz lab-a: && ssh lab-a 'mkdir -m 700 -p creds && tar xzf lab-a.tgz -C creds'"):
        "needs the hosts lab-a and lab-b",
    ("docs/usage.md", "swarm router --credentials creds --listen tls/0.0.0.0:7447 --swarm-id cmommt-hosts"):
        "runs until Ctrl-C (tests/deploy/test_multihost.py runs the walk-through on network namespaces)",
    ("docs/usage.md", "swarm node cmommt-hosts --host lab-a --connect tls/10.0.0.1:7447 --credentials creds    "
                      "# on lab-a"):
        "needs several hosts and a router (tests/deploy/test_multihost.py)",
    ("docs/usage.md", "swarm up cmommt-hosts --connect tls/127.0.0.1:7447 --credentials creds --out runs/hosts"):
        "needs the router and both nodes of the steps before (tests/deploy/test_multihost.py)",
    ("docs/usage.md", "python -m robot_agent --id r4 --scenario scenario.json --swarm-id demo \\"):
        "needs a router on another host (ROUTER_HOST) and that robot's credential",
    ("docs/compose.md", "SWARM_RUN=first docker compose -f deploy/compose.json up --build"):
        "needs docker (not on the project's machines: docs/compose.md, 'What was not run')",
    ("docs/compose.md", "# on each host, in a clone of this repository: deploy/hosts/compose.HOST.yaml and the "
                        "credential files it names"):
        "needs docker and the hosts",
    ("docs/usage.md", "SWARM_RUN=first docker compose -f deploy/compose.json up --build"):
        "needs docker (not on the project's machines: docs/compose.md, 'What was not run')",
    ("docs/porting.md", "swarm router --credentials DIR --listen tls/0.0.0.0:7447          # on the router host"):
        "needs a robot host with its driver (DIR, ROUTER and the driver are the reader's)",
    ("docs/porting.md", "swarm ros2-bridge --robot r3 --namespace /robot3 --swarm-id field \\"):
        "needs a ROS 2 robot on a router (tests/porting runs the bridge against a fake)",
    ("docs/plugins.md", "swarm up spin.toml"):
        "tests/plugins/test_plugins_doc.py runs exactly this and checks its report (spin.py and spin.toml are "
        "written here all the same, for the pytest example after it)",
    ("docs/porting.md", "pip install './examples/husky-driver[sim]'      # from the repository root; [sim] is "
                        "pybullet (a 100 MB wheel)"):
        "starts a router and a driver in the background; examples/husky-driver/tests run the driver, check-driver "
        "and the agent exactly so",
    ("docs/porting.md", "swarm up examples/husky-driver/mixed.toml --out runs/mixed &"):
        "SID and ENDPOINT are the run's; examples/husky-driver/tests/test_mixed.py runs exactly this",
    ("docs/rl.md", "import numpy as np"):
        "trains for about a minute (55 s measured); tests/world/test_world_rl.py runs the env and the policy",
}


@dataclass
class Block:
    page: str  # relative to the repository
    line: int  # of the opening fence
    lang: str
    text: str

    @property
    def first(self) -> str:
        return self.text.splitlines()[0].strip() if self.text.strip() else ""

    @property
    def file_name(self) -> str | None:
        m = FILE_HEADER.match(self.first)
        return m.group(1) if m and self.lang in ("python", "toml") else None


def blocks_of(path: Path) -> list[Block]:
    page = path.relative_to(REPO).as_posix() if path.is_relative_to(REPO) else path.name
    lines = path.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = re.match(r"^\s*```(\S*)\s*$", lines[i])
        if m:
            start, body = i + 1, []
            i += 1
            while i < len(lines) and not re.match(r"^\s*```\s*$", lines[i]):
                body.append(lines[i])
                i += 1
            out.append(Block(page, start, m.group(1), "\n".join(body) + "\n"))
        i += 1
    return out


@dataclass
class Outcome:
    block: Block
    done: str  # "ran", "wrote", "skipped", "not run"
    code: int = 0
    output: str = ""
    why: str = ""


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.pop("PYTHONPATH", None)  # as a reader's shell: the installed project, nothing of the tests
    return env


def run_page(blocks: list[Block], folder: Path, skip: dict | None = None) -> list[Outcome]:
    """Carry out a page's blocks in order in `folder`; one Outcome per block."""
    skip = SKIP if skip is None else skip
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for b in blocks:
        if b.file_name:
            (folder / b.file_name).write_text(b.text, encoding="utf-8")
            out.append(Outcome(b, "wrote"))
            continue
        if b.lang not in RUNNABLE:
            out.append(Outcome(b, "not run"))
            continue
        why = skip.get((b.page, b.first))
        if why:
            out.append(Outcome(b, "skipped", why=why))
            continue
        cmd = ["bash", "-e", "-o", "pipefail", "-c", b.text] if b.lang == "sh" else [sys.executable, "-c", b.text]
        code, output = _run(cmd, folder)
        out.append(Outcome(b, "ran", code, output))
    return out


def _run(cmd: list[str], folder: Path, **env) -> tuple[int, str]:
    """Run in a session of its own: whatever an example leaves behind (a hung run) is killed with it."""
    p = subprocess.Popen(cmd, cwd=folder, env={**_env(), **env}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        output, _ = p.communicate(timeout=BLOCK_TIMEOUT)
        code = p.returncode
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        output, code = f"timed out after {BLOCK_TIMEOUT:g} s\n" + p.communicate()[0], -1
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
    return code, output


def _failures(outcomes: list[Outcome]) -> list[str]:
    return [f"{o.block.page}:{o.block.line} ({o.block.lang}, exit {o.code}): {o.block.first}\n"
            + "\n".join(o.output.strip().splitlines()[-15:])
            for o in outcomes if o.done == "ran" and o.code != 0]


def test_every_block_says_its_language():
    untagged = [f"{b.page}:{b.line}: {b.first}" for page in PAGES for b in blocks_of(page) if b.lang not in LANGUAGES]
    assert not untagged, (f"blocks without a language of {LANGUAGES} (sh/python are run; text is output or a "
                          "synopsis):\n" + "\n".join(untagged))


def test_every_skip_names_a_block():
    firsts = {(b.page, b.first) for page in PAGES for b in blocks_of(page)}
    stale = [f"{page}: {first}" for page, first in SKIP if (page, first) not in firsts]
    assert not stale, "SKIP entries that match no block (the doc changed?):\n" + "\n".join(stale)


@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)  # one test a page: the two workers share them
def test_every_example_of_the_docs_runs(tmp_path, page):
    outcomes = run_page(blocks_of(page), tmp_path / page.stem)
    ran = [o for o in outcomes if o.done == "ran"]
    skipped = [o for o in outcomes if o.done == "skipped"]
    print(f"\ndocs examples: {len(ran)} blocks ran, {len(skipped)} skipped, "
          f"{sum(o.done == 'wrote' for o in outcomes)} written as files, "
          f"{sum(o.done == 'not run' for o in outcomes)} text/toml not run")
    for o in skipped:
        print(f"  skipped {o.block.page}:{o.block.line} {o.block.first[:60]!r}: {o.why}")
    failed = _failures(outcomes)
    assert not failed, "doc examples that do not run:\n\n" + "\n\n".join(failed)


def test_a_broken_example_fails(tmp_path):
    """The runner reports what a reader would hit: a failing command, a raising snippet."""
    page = tmp_path / "broken.md"
    page.write_text("```sh\nswarm up no-such-scenario\n```\n\n```python\n# spin.py\nX = 1\n```\n\n"
                    "```python\nimport spin\nassert spin.X == 2, 'wrong'\n```\n\n```sh\necho fine\n```\n")
    outcomes = run_page(blocks_of(page), tmp_path / "scratch", skip={})
    assert [o.done for o in outcomes] == ["ran", "wrote", "ran", "ran"]
    assert outcomes[0].code == 2 and "no-such-scenario" in outcomes[0].output
    assert outcomes[2].code == 1 and "AssertionError: wrong" in outcomes[2].output  # the written file was found
    assert outcomes[3].code == 0
    assert len(_failures(outcomes)) == 2


# --- the README's "What a run looks like" -------------------------------------------------------
_VARYING = [
    (re.compile(r"\x1b\[[0-9;]*m"), ""),  # colours, should a forced terminal add them
    (re.compile(r"demo-[0-9a-f]{6}\b"), "demo-…"),  # the swarm id
    (re.compile(r"demo-\d{8}-\d{6}"), "demo-…"),  # the run folder's time
    (re.compile(r"127\.0\.0\.1:\d+"), "127.0.0.1:…"),  # the hub's free port
    (re.compile(r"\s+\d+:\d\d:\d\d$"), ""),  # a progress bar's elapsed time
]


def normalised(line: str) -> str:
    line = line.rstrip()
    for rx, to in _VARYING:
        line = rx.sub(to, line)
    return line.rstrip()


def readme_sample() -> list[str]:
    """The lines the README shows under "What a run looks like" (the `$ make demo` line and `…` omissions out)."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## What a run looks like", 1)[1]
    block = next(b for b in blocks_of_text(section) if b.startswith("$ make demo"))
    return [line.rstrip() for line in block.splitlines()[1:] if line.strip() != "…"]


def blocks_of_text(text: str) -> list[str]:
    return re.findall(r"^```\S*\n(.*?)^```", text, flags=re.S | re.M)


def shown_in_order(sample: list[str], printed: list[str]) -> list[str]:
    """The sample's lines not found, in order, among the printed ones (empty: the sample is the output)."""
    missing, at = [], 0
    for line in sample:
        try:
            at = printed.index(line, at) + 1
        except ValueError:
            missing.append(line)
    return missing


def test_shown_in_order_notices_a_stale_line():
    printed = ["a", "b 7.329", "c"]
    assert shown_in_order(["a", "c"], printed) == []
    assert shown_in_order(["b 7.659"], printed) == ["b 7.659"]
    assert shown_in_order(["c", "a"], printed) == ["a"]  # out of order


@pytest.mark.integration
@pytest.mark.slow
def test_the_readme_sample_is_what_the_demo_prints(tmp_path):
    sample = readme_sample()
    assert len(sample) >= 5, sample  # the section was found
    try:
        # what make demo runs, its tables as wide as the README shows them
        code, output = _run([sys.executable, "-m", "deploy.cli", "demo"], tmp_path, COLUMNS="80")
        assert code == 0, output[-3000:]
        printed = [normalised(line) for line in output.splitlines()]
        missing = shown_in_order(sample, printed)
        assert not missing, ("README.md's 'What a run looks like' shows lines the demo does not print (paste the "
                             "demo's output, with its ids, ports and times as '…'):\n" + "\n".join(missing)
                             + "\n\nthe demo printed:\n" + "\n".join(printed))
    finally:
        shutil.rmtree(tmp_path / "runs", ignore_errors=True)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q", "-s"]))
