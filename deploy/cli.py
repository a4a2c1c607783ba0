"""The `swarm` command: up, demo, sim, sweep, figures, compose, router, credentials, train, schema, trace, fault, report,
and the compose verbs config, ps, logs, down (deploy/_runcmds.py).

Exit codes: 0 success, 1 a run or a service failed, 2 bad input (scenario or
arguments; nothing was started), 130 interrupted."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from swarm_bus import ScenarioError

REPO = Path(__file__).resolve().parent.parent


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="swarm", description="Run an ALLIANCE / CMOMMT robot swarm as real processes over Zenoh.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    def scenario_flags(sp, with_mode=True):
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

    def run_flags(sp, with_mode=True):
        scenario_flags(sp, with_mode)
        sp.add_argument("--out", default=None, help="run folder (default runs/<scenario>-<timestamp>/); one run per folder")
        sp.add_argument("--force", action="store_true", help="replace the run already in --out")
        sp.add_argument("--resume", action="store_true", help="continue the (unfinished) run in --out: same swarm id "
                        "and scenario; its monitor appends to its trace, its world resumes from its checkpoint")

    up = sub.add_parser("up", help="start the world, the monitor and every robot as processes and run the mission")
    up.add_argument("scenario", help="scenario file, or the name of a shipped one (e.g. cmommt-paper)")
    up.add_argument("--scale", action="append", default=[], metavar="GROUP=N", help="number of robots of a group (repeatable)")
    run_flags(up)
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

    cfg = sub.add_parser("config", help="print the resolved scenario (overrides applied, validated); start nothing")
    cfg.add_argument("scenario")
    cfg.add_argument("--scale", action="append", default=[], metavar="GROUP=N")
    scenario_flags(cfg)

    ps = sub.add_parser("ps", help="list runs under runs/, or one run's processes (incarnations, state)")
    ps.add_argument("run", nargs="?", default=None, metavar="RUN", help="run folder, run id (swarm id) or folder name")

    lg = sub.add_parser("logs", help="a run's process logs (all merged by time, or one process)")
    lg.add_argument("run", metavar="RUN")
    lg.add_argument("process", nargs="?", default=None, metavar="PROCESS",
                    help="robot/r3 (or r3), world, monitor, supervisor-launched router/live, or launcher")
    lg.add_argument("-f", "--follow", action="store_true", help="keep printing new lines until the run ends")
    lg.add_argument("--bus-stats", action="store_true",
                    help="also the processes' message-counter lines (bus_stats {...}, every 5 s), hidden by default")

    dn = sub.add_parser("down", help="stop every process of a (detached) run cleanly; its report is still written")
    dn.add_argument("run", metavar="RUN")
    dn.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the run to stop (default 60)")

    demo = sub.add_parser("demo", help="cmommt-paper, 10 robots, one killed at tick 300 and restarted at 600")
    demo.add_argument("--out", default=None, help=argparse.SUPPRESS)
    demo.add_argument("--no-progress", action="store_true", help=argparse.SUPPRESS)

    sim = sub.add_parser("sim", help="run the same cores in one process (no bus) for seeds S..S+K-1")
    sim.add_argument("scenario")
    sim.add_argument("--seeds", type=int, default=1, help="how many consecutive seeds (default 1)")
    sim.add_argument("--scale", action="append", default=[], metavar="GROUP=N", help="number of robots of a group (repeatable)")
    run_flags(sim)  # --time-mode as up's; realtime is refused (one process on a simulated clock)
    sim.add_argument("--no-progress", action="store_true")

    sw = sub.add_parser("sweep", help="a grid of scenario overrides x controllers x seeds, in-process, "
                                      "on every local core or a dask cluster; resumable")
    sw.add_argument("grid", help="grid file (TOML; see docs/usage.md)")
    sw.add_argument("--workers", type=int, default=None, help="local processes (default: every core; 1 = this process)")
    sw.add_argument("--dask", default=None, metavar="ADDRESS", help="run on this dask.distributed scheduler instead")
    sw.add_argument("--out", default=None, metavar="FILE", help="results table (CSV; default runs/sweep-<grid>/results.csv)")
    sw.add_argument("--no-progress", action="store_true")

    fig = sub.add_parser("figures", help="regenerate the seed's figures (figN.png and figN.md)")
    fig.add_argument("numbers", nargs="*", metavar="N", help="figure numbers (default: every available one)")
    fig.add_argument("--list", action="store_true", help="list the figures and whether each is available")
    fig.add_argument("--quick", action="store_true", help="a small version: few seeds, short runs")
    fig.add_argument("--out", default=None, metavar="DIR", help="folder (default docs/figures; with --quick, runs/figures-quick)")
    fig.add_argument("--workers", type=int, default=None, help="processes a figure may use (default: every core)")
    fig.add_argument("--seeds", type=int, default=None, metavar="K",
                     help="only the first K evaluation seeds (figures 3 and 14; default all 30)")

    comp = sub.add_parser("compose", help="write a docker compose file (JSON, which is YAML) for the scenario")
    comp.add_argument("scenario")
    comp.add_argument("--scale", action="append", default=[], metavar="GROUP=N")
    comp.add_argument("-o", "--output", default=None, help="file to write (default: stdout)")
    comp.add_argument("--swarm-id", default=None, help="swarm id (default: from the scenario name)")
    comp.add_argument("--insecure", action="store_true", help="plain TCP, no credentials, no ACL")
    comp.add_argument("--host", action="append", default=[], metavar="NAME_OR_IP",
                      help="another address robots on other hosts dial the router by (goes into its certificate)")
    comp.add_argument("--hosts", action="store_true", help="one file per host of the scenario's [hosts] "
                      "(-o names a folder): a swarm node on each, which carries out process faults")
    comp.add_argument("--router-host", default=None, metavar="HOST", help="with --hosts: the host the router runs on "
                      "(default: the monitor's)")
    comp.add_argument("--router-address", default=None, metavar="NAME_OR_IP",
                      help="with --hosts: the address the other hosts dial the router by (default: its host's name)")
    comp.add_argument("--services-host", default="services", metavar="HOST",
                      help="with --hosts: the host of every process no [hosts] table lists (default: services)")

    rt = sub.add_parser("router", help="a Zenoh router (Python session in router mode) until SIGTERM/SIGINT")
    rt.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                    help="default tls/127.0.0.1:7447; other hosts need e.g. tls/0.0.0.0:7447 (repeatable)")
    rt.add_argument("--swarm-id", default="", help="declare alive/router in this swarm (used by swarm up --router)")
    rt.add_argument("--lease-ms", type=int, default=None)
    rt.add_argument("--cfg", action="append", default=[], metavar="KEY:JSON5")
    rt.add_argument("--credentials", default=None, metavar="DIR", help="the swarm's credentials (`swarm credentials`): "
                    "TLS certificate, user list and ACL of the router")
    rt.add_argument("--insecure", action="store_true", help="admit any client, no ACL (a trusted network only)")
    rt.add_argument("--until-end", action="store_true", help="leave once the run of --swarm-id has ended and its "
                    "monitor has gone (compose: the last container to exit)")
    rt.add_argument("--denied-file", default=None, metavar="JSON", help="keep the count of refused logins in this "
                    "file (used by swarm up --router; docs/security.md, \"Denials\")")

    cr = sub.add_parser("credentials", help="make a swarm's credentials: a CA, a certificate and password per process, the ACL")
    cr.add_argument("scenario")
    cr.add_argument("--scale", action="append", default=[], metavar="GROUP=N")
    cr.add_argument("--swarm-id", required=True)
    cr.add_argument("--out", required=True, metavar="DIR", help="folder to write (mode 0700; files 0600); rerun to rotate")
    cr.add_argument("--host", action="append", default=[], metavar="NAME_OR_IP",
                    help="an address clients dial the router by (repeatable; localhost, 127.0.0.1, router always)")
    cr.add_argument("--no-tls", action="store_true", help="user/password only (no CA, no certificates)")
    cr.add_argument("--ros2-bridge", action="append", default=[], metavar="ID:NAMESPACE[:ROLE]",
                    help="a credential ros2-ID for `swarm ros2-bridge --robot ID --namespace NAMESPACE [--role ROLE]`, "
                         "granted exactly that bridge's ROS 2 keys (repeatable; needs the [ros2] extra)")
    cr.add_argument("--ros2-domain", type=int, default=0, help="the bridges' ROS_DOMAIN_ID (default 0)")
    cr.add_argument("--ros2-node", default=None, help="the bridges' --node-name (default alliance_bridge)")

    sch = sub.add_parser("schema", help="print the JSON Schema of scenario files (for taplo / Even Better TOML)")
    sch.add_argument("--markdown", action="store_true", help="a table of every field instead (docs/usage.md)")

    sub.add_parser("trace", help="read a recorded trace (see `swarm trace --help`)", add_help=False)
    sub.add_parser("fault", help="inject a fault into a running swarm (see `swarm fault --help`)", add_help=False)
    sub.add_parser("report", help="rebuild a run folder's report.json from its trace.rec (see `swarm report --help`)",
                   add_help=False)
    for name, (_module, text) in _OWN_PARSERS.items():
        sub.add_parser(name, help=text, add_help=False)
    p.verbs = sub.choices  # a verb's own parser, for the usage its bad flags print
    return p


def _several_hosts_flags(up) -> None:
    """`swarm up --connect`: join a swarm's router that runs already (docs/usage.md, "From one host to several")."""
    up.add_argument("--connect", default=None, metavar="ENDPOINT",
                    help="join this `swarm router` instead of starting a hub; processes the scenario's [hosts] place "
                         "elsewhere are left to `swarm node` there")
    up.add_argument("--swarm-id", default=None, help="with --connect: the swarm id (default: from the scenario's name)")
    up.add_argument("--credentials", default=None, metavar="DIR",
                    help="with --connect: the swarm's credentials (`swarm credentials`)")


# Commands that parse their own arguments: name -> (module of deploy with a main(argv), help)
_OWN_PARSERS = {
    "check-driver": ("_check_driver", "check a live robot driver against the driver contract (docs/porting.md)"),
    "ros2-bridge": ("_ros2_bridge", "map one robot's commands and sensors to and from ROS 2 topics over Zenoh"),
    "plot": ("_plotcmd", "redraw a run's plots from its trace"),
    "replay-robot": ("_replay_robot", "replay one robot's recorded sensors through its brain and check its commands"),
    "live": ("_live", "serve a running swarm to Foxglove over WebSocket on localhost"),
    "train": ("_train", "train a lazyq, vqql or forces policy file, or show one (see `swarm train --help`)"),
    "node": ("_node", "one host's supervisor: start and fault the processes a scenario places on it ([hosts])"),
    "health": ("_health", "exit 0 if a process of a swarm holds its liveliness token (compose healthchecks)"),
}


def _ros2_bridge_grants(args, robot_ids: list[str]) -> list:
    """`swarm credentials --ros2-bridge ID:NS[:ROLE]`: the bridges' grants (ValueError names the bad one)."""
    if not args.ros2_bridge:
        return []
    from ._ros2 import Ros2Missing
    from ._ros2_bridge import DEFAULT_NODE, bridge_grant, parse_bridge_spec

    out, seen = [], set()
    for spec in args.ros2_bridge:
        robot, ns, role = parse_bridge_spec(spec)
        if robot not in robot_ids:
            raise ValueError(f"--ros2-bridge {spec!r}: robot {robot!r} is not in the scenario ({', '.join(robot_ids)})")
        if robot in seen:
            raise ValueError(f"--ros2-bridge {spec!r}: robot {robot!r} has a bridge already (one credential each)")
        seen.add(robot)
        try:
            out.append(bridge_grant(args.swarm_id, robot, ns, role, args.ros2_domain, args.ros2_node or DEFAULT_NODE))
        except Ros2Missing as e:
            raise ValueError(str(e)) from None
    return out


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
    if argv[:1] == ["report"]:
        from ._report import report_main

        return report_main(argv[1:])
    # trace and fault belong to the monitor; hand their arguments over untouched
    if argv[:1] in (["trace"], ["fault"]):
        import monitor

        if argv[0] == "fault":  # `swarm fault RUN KIND ...`: the run folder says where and as whom
            from ._runcmds import fault_argv

            rest = fault_argv(argv[1:])
            if rest is None:
                return 2
            argv = ["fault", *rest]

        fn = getattr(monitor, f"{argv[0]}_main", None)
        if fn is None:
            print(f"swarm {argv[0]}: the monitor does not provide {argv[0]}_main yet", file=sys.stderr)
            return 2
        return int(fn(argv[1:]) or 0)
    if argv[:1] and argv[0] in _OWN_PARSERS:
        import importlib

        module = importlib.import_module(f"deploy.{_OWN_PARSERS[argv[0]][0]}")
        try:
            return int(module.main(argv[1:]) or 0)
        except KeyboardInterrupt:
            return 130
    parser = _parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # `swarm up S --bogus`: `swarm up`'s usage, not the top level's (exit 2)
        verb = parser.verbs.get(args.command) if args.command else None
        (verb or parser).error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return _dispatch(args)
    except ScenarioError as e:
        print(f"swarm {args.command}: bad scenario: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except ValueError as e:  # a bad policy file named by a scenario: a typed error, exit 2
        from robot_agent.learning import PolicyError

        if not isinstance(e, PolicyError):
            raise
        print(f"swarm {args.command}: bad policy file: {e}", file=sys.stderr)
        return 2


def _dispatch(args) -> int:
    from . import _scenarios

    if args.command == "schema":
        import json

        from swarm_bus import scenario_json_schema
        from swarm_bus import scenario_markdown_table as markdown_table

        problems: list = []  # installed plugins that cannot be loaded: left out, and said so
        sys.stdout.write(markdown_table() if args.markdown else json.dumps(scenario_json_schema(problems), indent=2) + "\n")
        for problem in problems:
            print(f"swarm schema: left out: {problem}", file=sys.stderr)
        return 0
    if args.command == "router":
        from ._router import run_router

        return run_router(args.listen, args.swarm_id, args.lease_ms, args.cfg, args.credentials, args.insecure,
                          until_end=args.until_end, denied_file=args.denied_file)
    if args.command == "credentials":
        from swarm_bus import keys, security

        sc = _scenarios.resolve(args.scenario, scale=args.scale)
        try:
            keys.check_chunk(args.swarm_id, "--swarm-id")
        except ValueError as e:
            print(f"swarm credentials: {e}", file=sys.stderr)
            return 2
        hosts = ["localhost", "127.0.0.1", "router", *args.host]
        try:
            bridges = _ros2_bridge_grants(args, [r.id for r in sc.robots])
        except ValueError as e:
            print(f"swarm credentials: {e}", file=sys.stderr)
            return 2
        creds = security.make_credentials(args.out, args.swarm_id, [r.id for r in sc.robots], tls=not args.no_tls,
                                          router_hosts=hosts, hosts=list(sc.hosts), extra=bridges)
        print(f"wrote credentials for {len(sc.robots)} robots (agent and driver each), "
              f"{len(security.SERVICE_PRINCIPALS)} services{f', {len(bridges)} ros2 bridges' if bridges else ''} "
              f"of swarm {args.swarm_id} to {creds.folder}"
              + (f", and for the swarm node of host{'s' if len(sc.hosts) > 1 else ''} {', '.join(sc.hosts)}" if sc.hosts else ""))
        return 0
    if args.command in ("config", "ps", "logs", "down"):
        from . import _runcmds

        return getattr(_runcmds, f"{args.command}_main")(args)
    if args.command in ("up", "demo"):
        from ._runs import RunFolderError, prepare_out
        from ._up import Launcher

        dropped: list = []  # faults a shorter --ticks leaves out: said, and in the report, not an error
        if args.command == "demo":
            sc = _scenarios.demo_scenario()
            router = mesh = False
        else:
            sc = _scenarios.resolve(args.scenario, scale=args.scale, seed=args.seed, ticks=args.ticks, mode=args.mode,
                                    sets=args.set, dropped=dropped)
            router, mesh = args.router, args.mesh
        if getattr(args, "live", None) is not None:
            from ._live import NEEDS, foxglove_missing

            if foxglove_missing():  # as `swarm trace --mcap` without mcap: before anything starts
                print(f"swarm up: --live {NEEDS}", file=sys.stderr)
                return 2
        if getattr(args, "connect", None) is None:  # one machine: [hosts] ignored, as --resume then compares it
            from ._up import on_one_machine

            sc = on_one_machine(sc)
        out = Path(args.out) if args.out else _scenarios.default_out(sc)
        try:
            previous = prepare_out(out, sc, resume=getattr(args, "resume", False), force=getattr(args, "force", False))
        except RunFolderError as e:
            print(f"swarm {args.command}: {e}", file=sys.stderr)
            return 2
        if dropped:
            print(_scenarios.dropped_line(args.ticks, dropped), flush=True)
        if getattr(args, "detach", False):
            from ._runcmds import detach

            return detach(args, sc, out, previous)
        launcher = Launcher(sc, out, router=router, mesh=mesh, progress=not args.no_progress,
                            insecure=getattr(args, "insecure", False),
                            start_timeout=getattr(args, "start_timeout", 60.0), live=getattr(args, "live", None),
                            swarm_id=getattr(args, "run_id", None), resume=previous,
                            fork_server=not getattr(args, "no_fork_server", False),
                            faults_dropped=_scenarios.dropped_rows(dropped))
        if getattr(args, "connect", None) is not None or getattr(args, "credentials", None) or getattr(args, "swarm_id", None):
            why = launcher.join(args.connect, swarm_id=args.swarm_id, credentials=args.credentials, router=router, mesh=mesh)
            if why:
                print(f"swarm up: {why}", file=sys.stderr)
                return 2
        return launcher.run()
    if args.command == "sim":
        from ._runs import RunFolderError, prepare_out
        from ._simcmd import run_sim

        if args.mode == "realtime":
            print("swarm sim: --time-mode realtime: sim runs every robot in this one process on a simulated clock, "
                  "so always lockstep; run it in real time with swarm up --time-mode realtime", file=sys.stderr)
            return 2
        dropped = []
        sc = _scenarios.resolve(args.scenario, scale=args.scale, seed=args.seed, ticks=args.ticks, mode=args.mode,
                                sets=args.set, dropped=dropped)
        if args.seeds < 1:
            raise ScenarioError("--seeds", f"{args.seeds}: must be 1 or more")
        out = Path(args.out) if args.out else _scenarios.default_out(sc)
        try:
            prepare_out(out, sc, resume=args.resume, force=args.force, command="sim")
        except RunFolderError as e:
            print(f"swarm sim: {e}", file=sys.stderr)
            return 2
        if dropped:
            print(_scenarios.dropped_line(args.ticks, dropped), flush=True)
        return run_sim(sc, out, seed=sc.seed, seeds=args.seeds, ticks=args.ticks, progress=not args.no_progress,
                       faults_dropped=_scenarios.dropped_rows(dropped))
    if args.command == "sweep":
        from ._sweep import GridError, SweepError, sweep_main

        try:
            return sweep_main(args.grid, workers=args.workers, dask=args.dask, out=args.out,
                              progress=not args.no_progress)
        except GridError as e:
            print(f"swarm sweep: bad grid: {e}", file=sys.stderr)
            return 2
        except SweepError as e:
            print(f"swarm sweep: {e}", file=sys.stderr)
            return e.code
    if args.command == "figures":
        from ._figures import figures_main

        return figures_main(args.numbers, list_only=args.list, quick=args.quick, out=args.out, workers=args.workers,
                            seeds=args.seeds)
    if args.command == "compose" and args.hosts:
        return _compose_hosts(args)
    if args.command == "compose":
        from ._compose import compose_text

        from swarm_bus import security

        from ._compose import CREDENTIALS, compose_swarm_id

        sc = _scenarios.resolve(args.scenario, scale=args.scale)
        sid = compose_swarm_id(sc, args.swarm_id)
        if args.output:
            out = Path(args.output)
            from ._compose import build_context

            context, context_note = build_context(out.parent, REPO)
            text = compose_text(sc, swarm_id=args.swarm_id, context=context, insecure=args.insecure)
            try:
                out.parent.mkdir(parents=True, exist_ok=True)
                out.write_text(text)
            except OSError as e:
                print(f"swarm compose: -o {out}: {e.strerror or e}", file=sys.stderr)
                return 2
            print(f"wrote {out} ({len(sc.robots)} robots, router, world, monitor); build with {REPO / 'deploy' / 'Dockerfile'}")
            if context_note:
                print(context_note)
            if not args.insecure:
                creds = security.make_credentials(out.parent / CREDENTIALS, sid, [r.id for r in sc.robots], tls=True,
                                                  router_hosts=["router", "localhost", "127.0.0.1", *args.host],
                                                  hosts=list(sc.hosts))
                print(f"wrote the swarm's credentials (its secrets) to {creds.folder}; rerun to rotate them")
        else:
            sys.stdout.write(compose_text(sc, swarm_id=args.swarm_id, insecure=args.insecure))
            if not args.insecure:
                print(f"swarm compose: the file's secrets are in ./{CREDENTIALS}/: make them with `swarm credentials "
                      f"{args.scenario} --swarm-id {sid} --out {CREDENTIALS}`", file=sys.stderr)
        return 0
    raise AssertionError(args.command)


def _compose_hosts(args) -> int:
    """`swarm compose S --hosts -o DIR`: DIR/compose.HOST.yaml per host, and DIR/credentials/."""
    from swarm_bus import security

    from . import _scenarios
    from ._compose import CREDENTIALS, compose_host_texts, compose_swarm_id

    if not args.output:
        print("swarm compose: --hosts writes one file per host: give -o DIR", file=sys.stderr)
        return 2
    sc = _scenarios.resolve(args.scenario, scale=args.scale)
    folder = Path(args.output)
    from ._compose import build_context

    context, context_note = build_context(folder, REPO)
    texts = compose_host_texts(sc, swarm_id=args.swarm_id, context=context, insecure=args.insecure,
                               router_host=args.router_host, router_address=args.router_address,
                               services_host=args.services_host)
    from ._compose import with_unplaced_on

    sc = with_unplaced_on(sc, args.services_host)
    folder.mkdir(parents=True, exist_ok=True)
    for host, text in texts.items():
        (folder / f"compose.{host}.yaml").write_text(text)
    router_host = args.router_host or sc.placement["monitor"]
    print(f"wrote {', '.join(f'compose.{h}.yaml' for h in texts)} to {folder} (router on {router_host}); "
          f"build with {REPO / 'deploy' / 'Dockerfile'}")
    if context_note:
        print(context_note)
    if not args.insecure:
        address = args.router_address or router_host
        creds = security.make_credentials(folder / CREDENTIALS, compose_swarm_id(sc, args.swarm_id),
                                          [r.id for r in sc.robots], tls=True, hosts=list(sc.hosts),
                                          router_hosts=["router", "localhost", "127.0.0.1", address, *args.host])
        print(f"wrote the swarm's credentials to {creds.folder}; copy each host its file and only the credential "
              f"files its file names (docs/compose.md); rerun to rotate them")
    return 0


if __name__ == "__main__":
    sys.exit(main())
