"""`swarm node`: the supervisor of one host of a swarm that spans several.

A scenario's ``[hosts.NAME]`` tables say what runs where. On each host named there,
``swarm node SCENARIO --host NAME --connect ROUTER`` starts the processes placed on
it, as clients of the swarm's router, and carries out the monitor's process faults
(kill, stop, pause, resume, restart, replace, start) on them: a per-host nemesis, the
same :class:`deploy.supervisor.Supervisor` that `swarm up` runs, told which targets
are its own (``owns``) and given its own report key (``node/NAME/report``). It
ignores controls for processes of other hosts (their node answers them).

With credentials (``--credentials DIR``, made by `swarm credentials`), the node opens
its session as principal ``node-NAME``, which may put only on its own report and event
keys and its liveliness token; each child gets only its own credential's flags. The
monitor takes from ``node/NAME/report`` reports on processes placed on NAME only.

The node runs until the end of the run (the world's Clock(end) or the monitor's final
status), lets its processes finish (a monitor placed here writes its report first),
stops what is left, writes ``node.json`` (its processes' incarnations and exits) and
exits 0; 1 if the run stalled or a start failed; 130 when interrupted; 2 on bad input.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from pathlib import Path

from swarm_bus.runtime import install_stop_signals, wait_until

from ._joining import default_swarm_id, load_joining_credentials, session_for

END_GRACE_SECONDS = 90.0  # a monitor placed here may take this long for its report and plots after the end
ROBOT_END_GRACE_SECONDS = 5.0  # robots that have not left by themselves this long after the end are stopped
STALL_SECONDS = 180.0  # no clock progress for this long (wall) once started: the run is gone


def _add_node(sub) -> None:
    p = sub.add_parser("node", description="start, fault and restart the processes a scenario "
                       "places on this host ([hosts.NAME]), as clients of the swarm's router")
    p.add_argument("scenario", help="the scenario file every host of the swarm uses (the same file)")
    p.add_argument("--host", required=True, metavar="NAME", help="this host's name in the scenario's [hosts]")
    p.add_argument("--connect", required=True, metavar="ENDPOINT", help="the swarm's router, e.g. tls/10.0.0.1:7447")
    p.add_argument("--swarm-id", default=None, help="the swarm id (default: from the scenario's name; the same on every host)")
    p.add_argument("--credentials", default=None, metavar="DIR", help="the swarm's credentials (`swarm credentials`); "
                   "this host needs ca.pem and the files of node-NAME and of each process placed here")
    p.add_argument("--insecure", action="store_true", help="no credentials (a router started with --insecure)")
    p.add_argument("--out", default=None, metavar="DIR", help="logs (and, for a world or monitor placed here, the run's "
                   "files); default runs/<scenario>-<host>-<time>/")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                   help="a scenario override; give every host the same ones")
    p.add_argument("--start-timeout", type=float, default=60.0, help="wall seconds each process may take to become live")
    p.set_defaults(func=node_main)


VERBS = {"node": _add_node}


def node_main(args) -> int:
    from swarm_bus import ScenarioError, apply_sets, keys

    from . import _scenarios

    try:
        sc = _scenarios.resolve(args.scenario)
        if args.set:
            sc = _scenarios.preflight(apply_sets(sc, args.set))
        if not sc.hosts:
            raise ScenarioError("hosts", "places nothing on any host; add [hosts.NAME] tables (docs/usage.md, "
                                "\"From one host to several\")")
        if args.host not in sc.hosts:
            print(f"swarm node: --host {args.host}: not a host of the scenario; its hosts are: {', '.join(sc.hosts)}",
                  file=sys.stderr)
            return 2
        sid = args.swarm_id or default_swarm_id(sc)
        keys.check_chunk(sid, "--swarm-id")
        creds = load_joining_credentials(args.credentials, args.insecure, args.connect, "swarm node")
    except ScenarioError as e:
        print(f"swarm node: bad scenario: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"swarm node: {e}", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else _scenarios.default_out(sc).with_name(
        f"{sc.name}-{args.host}-{time.strftime('%Y%m%d-%H%M%S')}")
    node = Node(sc, args.host, args.connect, sid, out, creds, start_timeout=args.start_timeout)
    return node.run()


class Node:
    """One host's supervisor for the run (see the module docstring)."""

    def __init__(self, scenario, host: str, endpoint: str, swarm_id: str, out: Path, creds=None,
                 start_timeout: float = 60.0, programs: dict | None = None):
        self.scenario = scenario
        self.host = host
        self.endpoint = endpoint
        self.swarm_id = swarm_id
        self.out = Path(out)
        self.creds = creds
        self.start_timeout = start_timeout
        self.programs = programs
        self.mine = scenario.processes_on(host)
        self.stop = threading.Event()
        self.interrupted = False
        self.ended = threading.Event()
        self.last_tick = -1
        self.last_progress = time.monotonic()
        self.failure = ""

    def _on_signal(self, signum: int) -> None:
        self.interrupted = True
        self.stop.set()
        if self.sup is not None:
            self.sup.cancel_waits()

    def _on_clock(self, msg, key) -> None:
        if msg.tick > self.last_tick:
            self.last_tick = msg.tick
            self.last_progress = time.monotonic()
        if msg.phase == "end":
            self._end()

    def _on_status(self, msg, key) -> None:
        if msg.done:
            self._end()

    def _end(self) -> None:
        if self.sup is not None:
            self.sup.ending_reason = "exited after the end of the run"
        self.ended.set()

    def run(self) -> int:
        from swarm_bus import ClockMessage, MonitorStatus, dump_scenario, keys, open_bus, security

        from ._specs import process_specs
        from .supervisor import Supervisor

        self.sup = None
        self.out.mkdir(parents=True, exist_ok=True)
        scenario_file = self.out / "scenario.json"
        dump_scenario(self.scenario, scenario_file)
        lease = self.scenario.bus["lease_ms"]
        me = keys.process_name("node", self.host)
        mine = set(self.mine)
        sup = self.sup = Supervisor(self.out / "logs", live_timeout=self.start_timeout, owns=mine.__contains__,
                                    report_key=lambda sid: keys.node_report(sid, self.host))
        undo_signals = install_stop_signals(self._on_signal, (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
        print(f"swarm node {self.host}: swarm {self.swarm_id}, {len(mine)} process(es) here "
              f"({', '.join(self.mine) or 'none'}), router {self.endpoint}, "
              f"{'credentials ' + str(self.creds.folder) if self.creds else 'insecure'}; logs in {self.out / 'logs'}",
              flush=True)
        code = 1
        try:
            opts = session_for(self.endpoint, lease, self.creds, security.principal_for(me))
            child_opts = session_for(self.endpoint, lease, None, "")
            identity = ((lambda name: self.creds.session_flags(security.principal_for(name))) if self.creds else None)
            with open_bus(opts, self.swarm_id, me, lockstep=self.scenario.mode == "lockstep") as bus:
                bus.subscribe(keys.all_clocks(self.swarm_id), self._on_clock, expect=ClockMessage,
                              check=lambda m, k: None if m.src in ("world", "supervisor") else "not from the world")
                bus.subscribe(keys.monitor_status(self.swarm_id), self._on_status, expect=MonitorStatus,
                              check=lambda m, k: None if m.src == "monitor" else "not from the monitor")
                sup.attach(bus, self.swarm_id)
                bus.declare_alive("node", self.host)
                specs = process_specs(self.scenario, scenario_file, self.out, self.swarm_id, child_opts.to_args(),
                                      self.programs, identity)
                code = self._run(sup, specs)
                self._finish(sup)
        except Exception as e:
            self.failure = self.failure or f"node error: {type(e).__name__}: {e}"
            code = 1
        finally:
            sup.close()
            undo_signals()
        code = 130 if self.interrupted else code
        self._write_summary(sup, code)
        return code

    def _run(self, sup, specs: dict) -> int:
        from swarm_bus import keys

        joining = {keys.process_name("robot", r) for r in self.scenario.joining_ids}
        by_name = {s.name: s for s in [specs["monitor"], specs["world"], *specs["robots"]]}
        mine = [n for n in self.mine if n in by_name]
        try:
            if "monitor" in mine:
                sup.start(by_name["monitor"])
                sup.wait_live("monitor", self.start_timeout)
            robots = [by_name[n] for n in mine if n.startswith("robot/")]
            for spec in robots:
                if spec.name in joining:
                    sup.add(spec)  # started at its join fault (ProcessControl "start")
            sup.start_many([s for s in robots if s.name not in joining], max_starting=8, timeout=self.start_timeout)
            if "world" in mine:
                # as `swarm up` orders it: the world starts once the monitor and every robot at the
                # start are live, wherever they run
                waiting = ["monitor", *[keys.process_name("robot", r) for r in self.scenario.robot_ids_at_start]]
                for name in waiting:
                    sup.wait_live(name, self.start_timeout * 2)
                sup.start(by_name["world"])
                sup.wait_live("world", self.start_timeout)
        except InterruptedError:
            return 130
        except (TimeoutError, RuntimeError) as e:
            self.failure = f"start-up failed: {e}"
            print(f"swarm node {self.host}: {self.failure}", file=sys.stderr, flush=True)
            return 1
        print(f"swarm node {self.host}: {len(mine)} process(es) live", flush=True)
        self.last_progress = time.monotonic()
        while not self.stop.is_set():
            if self.ended.wait(0.2):
                return 0
            if time.monotonic() - self.last_progress > STALL_SECONDS:
                self.failure = f"no clock progress for {STALL_SECONDS:.0f}s (last tick {self.last_tick})"
                print(f"swarm node {self.host}: {self.failure}", file=sys.stderr, flush=True)
                return 1
        return 130

    def _finish(self, sup) -> None:
        """After the end: robots and the world leave by themselves; a monitor placed here is
        given the time to write its report, then whatever is left is stopped."""
        why = "stopped: interrupted" if self.interrupted else "stopped at the end of the run"
        if self.ended.is_set() and not self.interrupted:
            wait_until(lambda: all(n == "monitor" for n in sup.running()), ROBOT_END_GRACE_SECONDS, poll=0.1)
            wait_until(lambda: "monitor" not in sup.running(), END_GRACE_SECONDS, poll=0.1)
        for name in sup.running():
            if name != "monitor":
                sup.stop_process(name, reason=why)
        if "monitor" in sup.children:
            sup.stop_process("monitor", timeout=30.0, reason=why)  # SIGTERM: it writes what it has

    def _write_summary(self, sup, code: int) -> None:
        exits = sup.exits()
        summary = {"host": self.host, "swarm_id": self.swarm_id, "exit_code": code, "failure": self.failure,
                   "interrupted": self.interrupted, "router": self.endpoint, "last_tick": self.last_tick,
                   "controls_done": list(sup.controls_done),
                   "processes": {n: {"incarnations": sup.children[n].incarnation + 1, "exits": recs,
                                     "unexpected_exits": sum(1 for r in recs if not r["expected"])}
                                 for n, recs in exits.items()}}
        path = self.out / "node.json"
        path.write_text(json.dumps(summary, indent=2, sort_keys=True, default=str))
        done = ", ".join(f"{c['action']} {c['target']}" for c in sup.controls_done) or "none"
        print(f"swarm node {self.host}: {'ok' if code == 0 else f'exit code {code}'}; controls carried out: {done}; "
              f"summary {path}", flush=True)
