"""The repository stands alone: no tracked file outside tests/ sends a reader to a file
that is not in it (the project's DESIGN.md or anything under ../shared)."""

from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
FORBIDDEN = ("DESIGN.md", "../shared")


def _tracked_text_files() -> list[Path]:
    names = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True, capture_output=True).stdout
    out = []
    for name in names.decode().split("\0"):
        if not name or name.startswith("tests/"):
            continue
        path = REPO / name
        if path.is_file():
            out.append(path)
    return out


def test_no_tracked_file_cites_a_file_outside_the_repository():
    hits = []
    for path in _tracked_text_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary (a policy .npz, a figure .png): it cites nothing
        for lineno, line in enumerate(text.splitlines(), 1):
            for word in FORBIDDEN:
                if word in line:
                    hits.append(f"{path.relative_to(REPO)}:{lineno}: {word}")
    assert not hits, "cites a file outside the repository (point to docs/parameters.md):\n" + "\n".join(hits)


def test_the_parameters_page_is_linked_from_the_readmes():
    for readme in ("README.md", "docs/figures/README.md"):
        assert "parameters.md" in (REPO / readme).read_text(encoding="utf-8"), readme
