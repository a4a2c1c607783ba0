"""`swarm train`: the training CLI of robot_agent/learning/_cli.py, with the policy search of
``forces``, which scores candidates with the in-process swarm (deploy.sim) and so lives here."""

from robot_agent.learning import _cli

from . import _policy_search


def run(argv: list[str]) -> int:
    return _cli.run(argv, forces_search=_policy_search)


def main(argv: list[str] | None = None) -> int:  # deploy/cli.py's _OWN_PARSERS calls it
    return _cli.main(argv, forces_search=_policy_search)
