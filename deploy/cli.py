"""The `swarm` command: the verbs of VERBS below, each declared by the module of deploy that
does its work (its arguments, defaults and run function; deploy/_verbs.py).

Exit codes: 0 success, 1 a run or a service failed, 2 bad input (scenario or
arguments; nothing was started), 130 interrupted."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

from swarm_bus import ScenarioError

REPO = Path(__file__).resolve().parent.parent

# verb -> (the module of deploy whose VERBS[verb](sub) adds its subparser, its line in `swarm --help`), in that order
VERBS = {
    "up": ("_upcmd", "start the world, the monitor and every robot as processes and run the mission"),
    "config": ("_runcmds", "print the resolved scenario (overrides applied, validated); start nothing"),
    "ps": ("_runcmds", "list runs under runs/, or one run's processes (incarnations, state)"),
    "logs": ("_runcmds", "a run's process logs (all merged by time, or one process)"),
    "down": ("_runcmds", "stop every process of a (detached) run cleanly; its report is still written"),
    "demo": ("_upcmd", "cmommt-paper, 10 robots, one killed at tick 300 and restarted at 600"),
    "sim": ("_simcmd", "run the same cores in one process (no bus) for seeds S..S+K-1"),
    "sweep": ("_sweep", "a grid of scenario overrides x controllers x seeds, in-process, "
                        "on every local core or a dask cluster; resumable"),
    "figures": ("_figures", "regenerate the seed's figures (figN.png and figN.md)"),
    "compose": ("_compose", "write a docker compose file (JSON, which is YAML) for the scenario"),
    "router": ("_router", "a Zenoh router (Python session in router mode) until SIGTERM/SIGINT"),
    "credentials": ("_credentials", "make a swarm's credentials: a CA, a certificate and password per process, the ACL"),
    "schema": ("_scenarios", "print the JSON Schema of scenario files (for taplo / Even Better TOML)"),
    "trace": ("_monitorcmds", "read a recorded trace (see `swarm trace --help`)"),
    "fault": ("_monitorcmds", "inject a fault into a running swarm (see `swarm fault --help`)"),
    "report": ("_report", "rebuild a run folder's report.json from its trace.rec (see `swarm report --help`)"),
    "check-driver": ("_check_driver", "check a live robot driver against the driver contract (docs/porting.md)"),
    "ros2-bridge": ("_ros2_bridge", "map one robot's commands and sensors to and from ROS 2 topics over Zenoh"),
    "plot": ("_monitorcmds", "redraw a run's plots from its trace"),
    "replay-robot": ("_replay_robot", "replay one robot's recorded sensors through its brain and check its commands"),
    "live": ("_live", "serve a running swarm to Foxglove over WebSocket on localhost"),
    "train": ("_train", "train a lazyq, vqql or forces policy file, or show one (see `swarm train --help`)"),
    "node": ("_node", "one host's supervisor: start and fault the processes a scenario places on it ([hosts])"),
    "health": ("_health", "exit 0 if a process of a swarm holds its liveliness token (compose healthchecks)"),
}


def _parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The top-level parser with every verb's name and help; only `verb`'s module is imported, to declare its
    arguments (listing every verb's own would import them all: 0.3 s more on this machine)."""
    p = argparse.ArgumentParser(prog="swarm", description="Run an ALLIANCE / CMOMMT robot swarm as real processes over Zenoh.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, text) in VERBS.items():
        if name == verb:
            importlib.import_module(f"deploy.{module}").VERBS[name](sub)
        else:
            sub.add_parser(name, help=text, add_help=False)  # listed only: `swarm --help`, an unknown verb
    p.verbs = sub.choices  # a verb's own parser, for the usage its bad flags print
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:
        # The reader of our output went away (`swarm trace RUN | head`): not our error. Python
        # ignores SIGPIPE (so must we: a launcher's sockets rely on it); stdout goes to
        # /dev/null, or its flush at exit would raise again.
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except OSError:
            pass
        return 0


def _main(argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = _parser(argv[0] if argv else None)
    args, unknown = parser.parse_known_args(argv)
    if args.command is not None and "func" not in vars(args):  # the verb was not first (`swarm -- up S`)
        parser = _parser(args.command)
        args, unknown = parser.parse_known_args(argv)
    if unknown:  # `swarm up S --bogus`: `swarm up`'s usage, not the top level's (exit 2)
        verb = parser.verbs.get(args.command) if args.command else None
        (verb or parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except Exception as e:
        line = _bad_input(e)
        if line is None:
            raise
        print(f"swarm {args.command}: {line}", file=sys.stderr)
        return 2


def _bad_input(e: Exception) -> str | None:
    """The one line a verb's bad input says (exit 2), or None for an error that is a bug."""
    if isinstance(e, ScenarioError):
        return f"bad scenario: {e}"
    runs = sys.modules.get("deploy._runs")  # not imported: the run cannot have raised its error
    if runs is not None and isinstance(e, runs.RunFolderError):
        return str(e)
    learning = sys.modules.get("robot_agent.learning")
    if learning is not None and isinstance(e, learning.PolicyError):  # a bad policy file named by a scenario
        return f"bad policy file: {e}"
    return None


if __name__ == "__main__":
    sys.exit(main())
