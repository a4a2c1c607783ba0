"""`swarm up` and `swarm demo`: check the scenario and the run folder, then start the
launcher (deploy/_up.py) here, or in the background with `up -d` (deploy/_runcmds.py)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import _scenarios
from ._verbs import add_run_flags


def add_up(sub) -> None:
    up = sub.add_parser("up")
    up.add_argument("scenario", help="scenario file, or the name of a shipped one (e.g. cmommt-paper)")
    up.add_argument("--scale", action="append", default=[], metavar="GROUP=N", help="number of robots of a group (repeatable)")
    add_run_flags(up)
    up.add_argument("--router", action="store_true", help="run a `swarm router` and connect every process to it as a client")
    up.add_argument("--mesh", action="store_true",
                    help="robots talk peer to peer (a gossip mesh, at most 24 robots) instead of through the "
                         "launcher's hub; a restarted robot may then miss broadcasts while its links form")
    up.add_argument("--insecure", action="store_true",
                    help="no credentials and no ACL: any process that reaches the hub may publish as anyone")
    up.add_argument("--no-progress", action="store_true", help="no progress bar (logs and CI)")
    up.add_argument("--no-fork-server", action="store_true",
                    help="start every robot as a new interpreter instead of forking it from a pre-imported template")
    up.add_argument("--start-timeout", type=float, default=60.0, help="wall seconds each process may take to become live")
    up.add_argument("--live", nargs="?", type=int, const=8765, default=None, metavar="PORT",
                    help="serve the run to Foxglove over WebSocket on localhost (default port 8765; needs [live])")
    _several_hosts_flags(up)
    up.add_argument("-d", "--detach", action="store_true",
                    help="start the run in the background and return (its run id printed; see swarm ps/logs/down)")
    up.add_argument("--run-id", default=None, help=argparse.SUPPRESS)  # a detached run's swarm id, chosen by its parent
    up.set_defaults(func=run_up)


def _several_hosts_flags(up) -> None:
    """`swarm up --connect`: join a swarm's router that runs already (docs/usage.md, "From one host to several")."""
    up.add_argument("--connect", default=None, metavar="ENDPOINT",
                    help="join this `swarm router` instead of starting a hub; processes the scenario's [hosts] place "
                         "elsewhere are left to `swarm node` there")
    up.add_argument("--swarm-id", default=None, help="with --connect: the swarm id (default: from the scenario's name)")
    up.add_argument("--credentials", default=None, metavar="DIR",
                    help="with --connect: the swarm's credentials (`swarm credentials`)")


def add_demo(sub) -> None:
    demo = sub.add_parser("demo")
    demo.add_argument("--out", default=None, help=argparse.SUPPRESS)
    demo.add_argument("--no-progress", action="store_true", help=argparse.SUPPRESS)
    demo.set_defaults(func=run_demo)


VERBS = {"up": add_up, "demo": add_demo}


def run_up(args) -> int:
    from ._runs import prepare_out
    from ._launch_plan import LaunchOptions, on_one_machine
    from ._up import Launcher

    dropped: list = []  # faults a shorter --ticks leaves out: said, and in the report, not an error
    sc = _scenarios.resolve(args.scenario, scale=args.scale, seed=args.seed, ticks=args.ticks, mode=args.mode,
                            sets=args.set, dropped=dropped)
    if args.live is not None:
        from ._live import NEEDS, foxglove_missing

        if foxglove_missing():  # as `swarm trace --mcap` without mcap: before anything starts
            print(f"swarm up: --live {NEEDS}", file=sys.stderr)
            return 2
    if args.connect is None:  # one machine: [hosts] ignored, as --resume then compares it
        sc = on_one_machine(sc)
    out = Path(args.out) if args.out else _scenarios.default_out(sc)
    previous = prepare_out(out, sc, resume=args.resume, force=args.force)
    if dropped:
        print(_scenarios.dropped_line(args.ticks, dropped), flush=True)
    if args.detach:
        from ._runcmds import detach

        return detach(args, sc, out, previous)
    launcher = Launcher(sc, out, LaunchOptions(router=args.router, mesh=args.mesh, progress=not args.no_progress,
                                               insecure=args.insecure, start_timeout=args.start_timeout, live=args.live,
                                               swarm_id=args.run_id, resume=previous, fork_server=not args.no_fork_server,
                                               faults_dropped=tuple(_scenarios.dropped_rows(dropped))))
    if args.connect is not None or args.credentials or args.swarm_id:
        why = launcher.join(args.connect, swarm_id=args.swarm_id, credentials=args.credentials, router=args.router,
                            mesh=args.mesh)
        if why:
            print(f"swarm up: {why}", file=sys.stderr)
            return 2
    return launcher.run()


def run_demo(args) -> int:
    from ._runs import prepare_out
    from ._launch_plan import LaunchOptions, on_one_machine
    from ._up import Launcher

    sc = on_one_machine(_scenarios.demo_scenario())
    out = Path(args.out) if args.out else _scenarios.default_out(sc)
    previous = prepare_out(out, sc, resume=False, force=False)
    return Launcher(sc, out, LaunchOptions(progress=not args.no_progress, resume=previous,
                                           faults_dropped=tuple(_scenarios.dropped_rows([])))).run()
