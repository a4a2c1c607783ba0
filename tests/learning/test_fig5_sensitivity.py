"""bench/fig5_sensitivity.py's pure parts: the verdict from an interval and the seed rule."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench" / "fig5_sensitivity.py"


@pytest.fixture(scope="module")
def fig5():
    spec = importlib.util.spec_from_file_location("fig5_sensitivity", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def test_the_verdict_follows_the_paired_differences_interval(fig5):
    assert fig5.verdict({"mean": 0.05, "ci95": [0.01, 0.09]}) == "holds"
    assert fig5.verdict({"mean": -0.05, "ci95": [-0.09, -0.01]}) == "does not hold"
    assert fig5.verdict({"mean": 0.05, "ci95": [-0.01, 0.11]}) == "undecided"  # mean above, interval covers 0
    assert fig5.verdict({"mean": 0.0, "ci95": [0.0, 0.02]}) == "undecided"  # touching 0 is not above it


def test_tuning_seeds_are_parsed_and_evaluation_seeds_refused(fig5):
    assert fig5.parse_seeds("1000-1003") == [1000, 1001, 1002, 1003]
    assert fig5.parse_seeds("1000,1042") == [1000, 1042]
    for bad in ("1-10", "999-1001", "1000,5", "x"):
        with pytest.raises(fig5.SeedError):
            fig5.parse_seeds(bad)


def test_evaluation_seeds_for_tuning_exit_2_with_one_line_and_write_nothing(tmp_path):
    results = BENCH.parent / "results"
    before = {p.name: p.stat().st_mtime_ns for p in results.glob("fig5_sensitivity*")}
    r = subprocess.run([sys.executable, str(BENCH), "--seeds", "1-10"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert "1000-1099" in r.stderr
    assert {p.name: p.stat().st_mtime_ns for p in results.glob("fig5_sensitivity*")} == before
