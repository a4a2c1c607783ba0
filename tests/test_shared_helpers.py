"""Tests share code through tests/helpers.py, never by importing conftest: pytest loads a
conftest itself (importing it again makes a second copy of its module), and what a conftest
holds is fixtures, not a library."""

from __future__ import annotations

import ast

from tests.helpers import REPO


def conftest_importers(root=REPO) -> list[str]:
    found = []
    for path in sorted([*root.glob("tests/**/*.py"), *root.glob("examples/*/tests/**/*.py")]):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([node.module or ""] if isinstance(node, ast.ImportFrom)
                     else [a.name for a in node.names] if isinstance(node, ast.Import) else [])
            if any(n.split(".")[-1] == "conftest" for n in names):
                found.append(f"{path.relative_to(root)}:{node.lineno}")
    return found


def test_no_test_imports_conftest():
    assert conftest_importers() == []


def test_the_check_can_fail(tmp_path):
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_x.py").write_text("from tests.conftest import REPO\n")
    assert conftest_importers(tmp_path) == ["tests/test_x.py:1"]
