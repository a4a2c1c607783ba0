"""What the verb modules of `swarm` share: the scenario and run flags, and the verbs whose
arguments another package parses (trace, fault and plot: the monitor; train: robot_agent).

Each verb module has VERBS = {name: function adding the verb's subparser}; the subparser
declares every default its run function reads and `set_defaults(func=run)`. Its one-line
help, which `swarm --help` lists without importing every verb, is in deploy/cli.py's VERBS."""

from __future__ import annotations

import argparse


def add_scenario_flags(sp: argparse.ArgumentParser, with_mode: bool = True) -> None:
    from swarm_bus import DeprecatedSpelling

    sp.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    sp.add_argument("--ticks", type=int, default=None, help="override the mission length in ticks")
    sp.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                    help="override any scenario field, e.g. world.targets=15 (value read as TOML; repeatable)")
    if with_mode:
        sp.add_argument("--time-mode", dest="mode", choices=("lockstep", "realtime"), default=None,
                        help="override the scenario's time mode")
        sp.add_argument("--mode", dest="mode", choices=("lockstep", "realtime"), action=DeprecatedSpelling,
                        new="--time-mode", help=argparse.SUPPRESS)


def add_run_flags(sp: argparse.ArgumentParser, with_mode: bool = True) -> None:
    add_scenario_flags(sp, with_mode)
    sp.add_argument("--out", default=None, help="run folder (default runs/<scenario>-<timestamp>/); one run per folder")
    sp.add_argument("--force", action="store_true", help="replace the run already in --out")
    sp.add_argument("--resume", action="store_true", help="continue the (unfinished) run in --out: same swarm id "
                    "and scenario; its monitor appends to its trace, its world resumes from its checkpoint")


def add_handed_over(sub, name: str, main) -> None:
    """A verb whose own parser (prog `swarm NAME`) gets its arguments untouched: main(argv) -> exit code."""
    # no prefix characters: every argument, --help included, is one of main's
    sp = sub.add_parser(name, add_help=False, prefix_chars="\0")
    sp.add_argument("argv", nargs=argparse.REMAINDER)
    sp.set_defaults(func=lambda args: main(args.argv))
