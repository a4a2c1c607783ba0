"""`swarm train`: the training CLI of robot_agent.learning.cli, with the policy search of
``forces``, which scores candidates with the in-process swarm (deploy.sim) and so lives here."""

from robot_agent.learning import cli as _cli

from . import _policy_search
from ._verbs import add_handed_over


def run(argv: list[str]) -> int:
    return _cli.run(argv, forces_search=_policy_search)


def main(argv: list[str] | None = None) -> int:
    import argparse
    import sys

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _cli.build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # `swarm train lazyq --bogus`: lazyq's usage, not swarm train's (exit 2)
        methods = next(a.choices for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        methods[args.method].error(f"unrecognized arguments: {' '.join(unknown)}")
    return _cli.main(argv, forces_search=_policy_search)


VERBS = {"train": lambda sub: add_handed_over(sub, "train", main)}
