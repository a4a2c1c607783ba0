"""`swarm train`: the training CLI lives with the learning code (robot_agent/learning/_cli.py)."""

from robot_agent.learning._cli import main, run  # noqa: F401  (deploy/cli.py's _OWN_PARSERS calls main)
