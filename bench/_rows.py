"""The command line both row benches share (bench/cmommt_eval.py, bench/learning.py):
named rows x evaluation seeds, ``--tune`` on tuning seeds, ``--render`` of a saved result."""

from __future__ import annotations

import argparse
import sys


def row_parser(description: str, rows: dict, out_default: str, out_help: str, tune_help: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--seeds", type=int, default=30, help="how many evaluation seeds from --first-seed (all 30)")
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--rows", default=",".join(rows), help="comma-separated row names (default every row)")
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--tune", action="store_true", help=tune_help)
    p.add_argument("--out", default=out_default, help=out_help)
    p.add_argument("--render", metavar="JSON", help="only rewrite the .md from a saved .json")
    return p


def chosen(p: argparse.ArgumentParser, args: argparse.Namespace, rows: dict) -> tuple[list[str], list[int]]:
    """The row names and seeds asked for; an unknown row is a usage error naming the allowed ones."""
    names = [r for r in args.rows.split(",") if r]
    unknown = [r for r in names if r not in rows]
    if unknown:
        p.error(f"unknown row {unknown[0]!r}; allowed: {', '.join(rows)}")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    if any(s >= 1000 for s in seeds):
        print("note: seeds >= 1000 are tuning seeds, not evaluation seeds", file=sys.stderr)
    return names, seeds
