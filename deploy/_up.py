"""`swarm up`: run a scenario as separate OS processes over Zenoh, like `docker compose up`.

Order of events (docs/architecture.md, "Topology of swarm up"):
1. the resolved scenario goes to DIR/scenario.json; every child reads that file; unless
   --insecure, a credential per process goes to DIR/credentials/ (docs/security.md);
2. with --router, `swarm router` starts first and every session is a client of it;
   otherwise the launcher's own session is the hub (a router listening on a free
   loopback port) that every child connects to; the hub (or the router) admits only
   the run's credentials and enforces the swarm's ACL;
3. the monitor starts, then the robots (a few at a time, each waited for on
   liveliness), then the world, which starts ticking once every robot is there;
4. progress comes from MonitorStatus; the run ends at Clock(end) / MonitorStatus(done)
   when the monitor has written its report;
5. the launcher adds the process exits to report.json, stops everything and prints a summary.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from swarm_bus import ClockMessage, Event, MonitorStatus, Scenario, SessionOptions, dump_scenario, keys, open_bus
from swarm_bus import security
from swarm_bus.disk import DISK_FULL_EXIT, describe_space, is_disk_full, reserve, write_atomic

from . import _runs
from ._specs import PROGRAMS, PY, process_specs
from ._summary import print_summary
from ._child import CRASH_TICK
from .supervisor import ProcessSpec, Supervisor, log_file_name

STALL_SECONDS = 120.0  # no tick progress for this long (wall) = the run is stuck
END_GRACE_SECONDS = 90.0  # how long the monitor may take for its report and plots after the end
MESH_MAX_ROBOTS = 24  # `--mesh` with more robots than this still gets the star (a mesh would not start)
MONITOR_RESTARTS = 3  # unexpected monitor exits restarted by the launcher before the run fails
# Space held from the start for what the launcher writes last (report.json, run.json, processes.json),
# freed just before: measured, a report takes ~6 kB plus ~3 kB per robot (15 kB with 3 robots, 38 kB
# with 12 and 3 faults); this is twice that, and a page or two for each small file.
RESERVE_FILE = "report.json.reserve"
RESERVE_BASE, RESERVE_PER_ROBOT, RESERVE_PER_FAULT = 64 * 1024, 8 * 1024, 2 * 1024
# Clients of a router process retry a lost router every 0.1-0.5 s, not zenoh's 1-4 s: after a
# router fault the outage ends when the router is back, not up to 4 s later (a realtime run
# ticks on meanwhile, a lockstep barrier holds).
RECONNECT = "connect/retry:{period_init_ms:100,period_max_ms:500,period_increase_factor:1.5}"
ROUTER_DENIED_FILE = "router-denied.json"  # `swarm router --denied-file`: the logins it refused


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def on_one_machine(scenario: Scenario) -> Scenario:
    """The scenario as `swarm up` without --connect runs it: [hosts] dropped, so that every
    process (the monitor reads this placement) is the local supervisor's to start and fault."""
    if not scenario.hosts:
        return scenario
    import copy

    from swarm_bus import parse_scenario

    raw = copy.deepcopy(scenario.raw)
    raw.pop("hosts", None)
    return parse_scenario(raw, scenario.source)


def make_swarm_id(scenario: Scenario) -> str:
    base = "".join(c if c.isalnum() or c in "_-" else "-" for c in scenario.name)[:24] or "swarm"
    return f"{base}-{uuid.uuid4().hex[:6]}"


@dataclass
class RunState:
    """What the launcher knows about the run; written by zenoh callbacks, read by the main loop."""

    tick: int = -1
    ticks: int = 0
    observed_fraction: float = 0.0
    robots_alive: int = 0
    faults_applied: int = 0
    status_text: str = ""
    done: bool = False
    clock_end: bool = False
    end_clock: object = None  # the world's Clock(end), relayed to a monitor that missed it
    last_progress: float = field(default_factory=time.monotonic)
    failure: str = ""
    service_exits: list = field(default_factory=list)
    on_end: object = None
    ahead: int = 5
    window: object = None

    def on_status(self, msg, key) -> None:
        if msg.tick > self.tick:
            self.last_progress = time.monotonic()
        self.tick = max(self.tick, msg.tick)
        self.observed_fraction = msg.observed_fraction
        self.robots_alive = msg.robots_alive
        self.faults_applied = msg.faults_applied
        self.status_text = msg.text
        self.done = self.done or msg.done
        if msg.done and self.on_end:
            self.on_end()

    def check_status(self, msg, key) -> str | None:
        return None if msg.src == "monitor" else "not from the monitor"

    def check_clock(self, msg, key) -> str | None:
        """The launcher's receiver check: the world's clock only, within the tick window."""
        if msg.src != "world":
            return "not from the world"
        if self.window is None:
            from swarm_bus import TickWindow

            self.window = TickWindow(self.ahead)
        return self.window.check(msg.tick)

    def on_clock(self, msg, key) -> None:
        if msg.tick > self.tick:
            self.last_progress = time.monotonic()
            self.tick = msg.tick
        if msg.phase == "end" and msg.src != "supervisor":  # not our own relay
            self.clock_end = True
            self.end_clock = msg
            if self.on_end:
                self.on_end()


class Launcher:
    def __init__(self, scenario: Scenario, out: Path, *, router: bool = False, console=None, progress: bool = True,
                 start_timeout: float = 60.0, programs: dict | None = None, mesh_max_robots: int = MESH_MAX_ROBOTS,
                 mesh: bool = False, insecure: bool = False, live: int | None = None, fork_server: bool = True,
                 swarm_id: str | None = None, resume: dict | None = None, detached: bool = False,
                 faults_dropped: list | None = None):
        from rich.console import Console

        self.scenario = scenario
        self.out = Path(out)
        self.router = router
        # A router fault needs a router the supervisor can kill and start again: the hub then
        # runs as its own process (`swarm router`, plain TCP unless --router asked for TLS)
        # instead of inside the launcher, whose session is the supervisor's.
        self.router_faults = any(f["kind"] == "router" for f in scenario.faults)
        self.router_process = router or self.router_faults
        self.console = console or Console(stderr=False)
        self.show_progress = progress
        self.start_timeout = start_timeout
        self.programs = programs
        self.mesh_max_robots = mesh_max_robots
        self.mesh = mesh
        from swarm_bus import tick_window

        self.insecure = insecure
        self.credentials: security.Credentials | None = None
        self.security: dict = {}
        self.live = live  # a WebSocket port: serve the run to Foxglove (`swarm live`)
        self.fork_server = fork_server  # robots forked from a pre-imported template (deploy/_forkserver.py)
        self._template = None  # (Popen, socket path, its folder) while it runs
        self.state = RunState(ticks=scenario.ticks, on_end=self._on_end,
                              ahead=tick_window(scenario.mode, (scenario.world or {}).get("realtime_hz", 10.0)))
        # a resumed run keeps its swarm id: its monitor and world continue their own trace and checkpoint
        self.resume = resume
        self.swarm_id = (resume or {}).get("swarm_id") or swarm_id or make_swarm_id(scenario)
        self.detached = detached
        self.faults_dropped = list(faults_dropped or [])  # the scenario's faults a shorter --ticks left out
        self._files_lock = threading.Lock()
        self.interrupted = 0
        self.stop_signal = 0  # the signal of the first stop request (SIGINT: Ctrl-C)
        self.monitor_restarts = 0
        self.unplanned_exits: list[tuple[float, dict]] = []  # (monotonic time, crash row) of every exit nobody asked for
        self.disk_full = ""  # why the run folder is full (the problem disk_full), once anything found it so
        self.end_seen_at: float | None = None
        self.sup: Supervisor | None = None
        self.bus = None
        self.exit_code = 1
        self.t0 = time.monotonic()
        self.connect: str | None = None  # `--connect`: the swarm's router, which runs already
        self.placed: set[str] = set()  # processes [hosts] puts on other hosts (their `swarm node` runs them)

    def join(self, endpoint: str | None, *, swarm_id: str | None = None, credentials: str | None = None,
             router: bool = False, mesh: bool = False) -> str:
        """`swarm up --connect`: join a router that runs already, start only what the scenario
        places on no host, and leave the rest to each host's `swarm node` (deploy/_node.py).
        Returns why not ("" when fine): bad input, nothing started."""
        from ._node import default_swarm_id, load_joining_credentials

        if endpoint is None:
            return "--swarm-id and --credentials go with --connect ROUTER"
        if router or mesh:
            return "--connect joins a router that runs already: --router and --mesh do not go with it"
        if self.router_faults:
            return ("--connect: the scenario has router faults, but the router it joins is nobody's child here to kill "
                    "and start again; run it without --connect (swarm up then runs the router), or drop them")
        where = self.scenario.placement
        for service in ("world", "monitor"):
            if service in where:
                return (f"--connect: [hosts] places {service} on host {where[service]}, but swarm up --connect runs "
                        f"the world and the monitor itself; take it off [hosts.{where[service]}].run, or run every "
                        f"process under a `swarm node`")
        sid = swarm_id or default_swarm_id(self.scenario)
        try:
            keys.check_chunk(sid, "--swarm-id")
            self.credentials = load_joining_credentials(credentials, self.insecure, endpoint, "--connect")
        except ValueError as e:
            return str(e)
        self.connect, self.swarm_id, self.placed = endpoint, sid, set(where)
        return ""

    # --- signals: Ctrl-C stops cleanly, a second one stops at once ---------
    def _on_signal(self, signum, frame) -> None:
        self.interrupted += 1
        self.stop_signal = self.stop_signal or signum
        if self.sup is not None:
            self.sup.cancel_waits()
        if self.interrupted >= 2 and self.sup is not None:
            self.sup.close(timeout=1.0)
            os._exit(130)

    def _note_processes(self) -> None:
        """processes.json for `swarm ps` (from the main loop and every exit)."""
        if self.sup is None:
            return
        with self._files_lock:
            try:
                _runs.write_processes(self.out, self.sup, self.state.tick)
            except OSError as e:
                if is_disk_full(e):
                    self._on_disk_full(f"the launcher cannot write {_runs.PROCESSES_FILE}: {e.strerror}")

    def _on_disk_full(self, what: str) -> None:
        """Something could not write in the run folder for a full disk: the run fails with the
        problem disk_full (a full disk does not get better by restarting into it)."""
        if self.disk_full:
            return
        self.disk_full = (f"the run folder {self.out} is full ({describe_space(self.out)}): {what}; the run "
                          f"stopped there, at the world's tick {self.state.tick}")
        self.state.failure = self.state.failure or f"disk full: {self.disk_full}"

    def _on_world_event(self, msg, key) -> None:
        if msg.name == "disk_full":
            self._on_disk_full(f"world: {msg.text}")

    def _on_exit(self, child, record) -> None:
        self._note_processes()
        # a crash, unless it is a clean exit at the end (see _crashes) or a stop for a full disk (disk_full)
        if not record.expected and record.returncode != DISK_FULL_EXIT:
            self.unplanned_exits.append((time.monotonic(), {
                "process": child.spec.name, "incarnation": record.incarnation,
                "tick": self.state.tick if record.tick is None else record.tick,
                "exit_code": record.returncode, "error": record.error}))
        # a monitor that crashes (or is kill -9'd by hand) mid-run is started again: it appends
        # to the same trace and the report marks the gap; the robots never needed it
        name = child.spec.name
        if record.returncode == DISK_FULL_EXIT:  # it stopped for a full run folder: no restart into it
            self._on_disk_full(f"{name} stopped for it (exit code {DISK_FULL_EXIT}"
                               + (f": {child.last_line.strip()})" if child.last_line.strip() else ")"))
            return
        if (not record.expected and name == "monitor" and self.sup is not None and not self.interrupted
                and not self.state.failure and self.monitor_restarts < MONITOR_RESTARTS):
            self.monitor_restarts += 1
            self.sup.restart_later("monitor", 0.2)
            return
        # a service that goes away by itself before the end is a failure, unless the end
        # message is merely behind its exit: the main loop gives it a second (see _check_services)
        if not record.expected and name in ("world", "monitor", "router"):
            self.state.service_exits.append((time.monotonic(), name, record))

    def _check_services(self) -> None:
        st = self.state
        for t, name, record in st.service_exits:
            if not (st.done or st.clock_end) and time.monotonic() - t > 1.0:
                st.failure = st.failure or (f"{name} exited unexpectedly with code {record.returncode} "
                                            f"(see {self.out / 'logs' / log_file_name(name)})")

    def _on_end(self) -> None:  # zenoh thread, from RunState
        if self.sup is not None:
            self.sup.ending_reason = "exited after the end of the run"

    def _open_run_folder(self, scenario_file: Path) -> bool:
        """logs/, the report's reserved space, run.json and scenario.json; False (said on stderr,
        nothing started) when the folder cannot take them."""
        from swarm_bus import scenario_digest

        out = self.out
        try:
            (out / "logs").mkdir(parents=True, exist_ok=True)
            self._reserve_space()
            _runs.write_run(out, swarm_id=self.swarm_id, scenario=self.scenario.name, command="up", state="starting",
                            scenario_digest=scenario_digest(self.scenario), started_wall=time.time(), folder=str(out),
                            detached=self.detached, resumed=bool(self.resume), exit_code=None)
            dump_scenario(self.scenario, scenario_file)
            return True
        except OSError as e:  # nothing started yet: the verdict is this line
            self._release_reserve()
            why = f"disk full: the run folder {out} is full ({describe_space(out)})" if is_disk_full(e) else "cannot write"
            print(f"swarm up: {why}: {e}; nothing started", file=sys.stderr)
            with contextlib.suppress(OSError):
                _runs.write_run(out, state="failed", exit_code=1)
            return False

    def run(self) -> int:
        out = self.out
        if not self.connect:
            self.scenario = on_one_machine(self.scenario)
        scenario_file = out / "scenario.json"
        if not self._open_run_folder(scenario_file):
            return 1
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
        lease = self.scenario.bus["lease_ms"]
        sup = self.sup = Supervisor(out / "logs", on_exit=self._on_exit, live_timeout=self.start_timeout)
        if self.placed:
            sup.owns = lambda target: target not in self.placed  # the others' node answers for them
        code = 1
        try:
            hub, clients, star, creds, opts, child_opts = self._sessions(sup, lease)
            self._announce(hub, clients, creds)
            if creds is not None and star and not self.connect:
                # the hub's refused logins, from Zenoh's log (docs/security.md, "Denials"); its lines go
                # to logs/hub.log, never to the console
                from swarm_bus.denials import capture_zenoh_log

                self.hub_log = capture_zenoh_log(out / "logs" / "hub.log")
            with open_bus(opts, self.swarm_id, "supervisor", lockstep=self.scenario.mode == "lockstep") as bus:
                sup.attach(bus, self.swarm_id)
                self.bus = bus
                self._subscribe(bus)
                if self.live is not None:
                    # an observer that publishes nothing: the operator's (cli) credential is enough
                    sup.start(ProcessSpec("live", [PY, "-m", "deploy.cli", "live", "--swarm-id", self.swarm_id,
                                                   "--port", str(self.live), *child_opts.to_args(),
                                                   *(creds.session_flags("cli") if creds else [])]))
                    self.console.print(f"  live view: in Foxglove, Open connection -> ws://127.0.0.1:{self.live}")
                try:
                    identity = (lambda name: creds.session_flags(security.principal_for(name))) if creds else None
                    code = self._run_processes(sup, scenario_file, child_opts.to_args(), identity)
                finally:
                    self._shutdown(sup)
        except Exception as e:  # anything unforeseen still ends in a report and no process left
            if is_disk_full(e):
                self._on_disk_full(f"the launcher cannot write {e.filename or 'in it'}: {e.strerror}")
            self.state.failure = self.state.failure or f"launcher error: {type(e).__name__}: {e}"
            code = 1
        finally:
            sup.close()
            self._stop_fork_server()
            for s, h in old.items():
                signal.signal(s, h)
        return self._finish(sup, code)

    def _sessions(self, sup: Supervisor, lease: int):
        """The topology: the launcher's session options, its children's, and the hub they dial
        (and the router process it starts, with --router)."""
        out = self.out
        port = free_port()
        hub = f"tcp/127.0.0.1:{port}"
        # By default the launcher's session is a router and every child its client (a star):
        # a new process's subscriptions reach the hub before its liveliness token does, so a
        # robot restarted at a barrier hears every broadcast from that tick on, exactly as in
        # deploy/sim.py. In a peer mesh (--mesh) the links to a restarted robot form by gossip
        # after it is live and its first broadcasts can be lost; N robots also make N^2/2
        # links (100 on 2 cores never finished starting), hence MESH_MAX_ROBOTS.
        star = not self.router_process and not (self.mesh and len(self.scenario.robots) <= self.mesh_max_robots)
        self.topology = "router process" if self.router_process else ("star (hub is a router)" if star else "peer mesh")
        clients = self.router_process or star
        creds = self._make_credentials(clients)
        if creds is not None and self.router:
            hub = f"tls/127.0.0.1:{port}"  # as `swarm router` runs on a real network
        if self.connect:
            from ._node import session_for

            hub, clients, self.topology = self.connect, True, "joined router"
            opts = session_for(hub, lease, creds, "supervisor")
        elif self.router_process:
            sup.start(ProcessSpec("router", [PY, "-m", "deploy.cli", "router", "--listen", hub, "--swarm-id", self.swarm_id,
                                             *(["--credentials", str(creds.folder), "--denied-file",
                                                str(out / ROUTER_DENIED_FILE)] if creds else ["--insecure"])]))
            opts = SessionOptions(mode="client", connect=[hub], connect_timeout_ms=-1, lease_ms=lease,
                                  overrides=[RECONNECT])
        elif star:
            opts = SessionOptions(mode="router", listen=[hub], lease_ms=lease)
        else:
            opts = SessionOptions(mode="peer", listen=[hub], lease_ms=lease)
        if creds is not None and not self.connect:
            # the hub of the star checks every child's password and enforces the ACL itself
            opts = security.with_identity(opts, creds, "supervisor", router=star)
        child_opts = SessionOptions(mode="client" if clients else "peer", connect=[hub], lease_ms=lease,
                                    connect_timeout_ms=-1 if clients else None,
                                    overrides=[RECONNECT] if self.router_process else [])
        self.endpoint = hub
        return hub, clients, star, creds, opts, child_opts

    def _announce(self, hub: str, clients: bool, creds) -> None:
        _runs.write_run(self.out, endpoint=hub, topology=self.topology,  # `swarm fault RUN` reads them
                        credentials=str(creds.folder) if creds is not None else None)
        self.console.print(f"swarm {self.swarm_id}: {len(self.scenario.robots)} robots, {self.scenario.mode}, "
                           f"{self.scenario.ticks} ticks, {self.topology} on {hub}, run folder {self.out}")
        self.console.print(f"  security: {self.security['summary']}", soft_wrap=True)
        cli_flags = " ".join(creds.session_flags("cli")) + " " if creds else ""
        self.console.print(f"  faults by hand: swarm fault --swarm-id {self.swarm_id} --connect {hub} "
                           f"{'--zenoh-mode client ' if clients else ''}{cli_flags}KIND TARGET", soft_wrap=True)
        self.console.print(f"  or, on this machine: swarm fault {self.out} KIND TARGET", soft_wrap=True)

    def _subscribe(self, bus) -> None:
        bus.declare_alive("supervisor")
        bus.subscribe(keys.monitor_status(self.swarm_id), self.state.on_status, expect=MonitorStatus,
                      check=self.state.check_status)
        bus.subscribe(keys.clock(self.swarm_id), self.state.on_clock, expect=ClockMessage,
                      check=self.state.check_clock)
        bus.watch_forgeries(keys.clock(self.swarm_id), (keys.clock(self.swarm_id),))  # our relay's key
        bus.subscribe(keys.event(self.swarm_id, "world"), self._on_world_event, expect=Event,
                      check=lambda m, k: None if m.src == "world" else "not from the world")

    def _finish(self, sup: Supervisor, code: int) -> int:
        """The report, run.json's end state and the summary; the run's exit code."""
        report = self._write_report(sup, code)
        code = self.exit_code
        try:  # a run that could not be recorded is "failed", not merely "ended"
            _runs.write_run(self.out, state="failed" if self.disk_full else "ended", exit_code=code,
                            outcome=report.get("outcome"), **({"disk_full": self.disk_full} if self.disk_full else {}))
        except OSError as e:
            print(f"swarm up: cannot write {self.out / _runs.RUN_FILE}: {e}", file=sys.stderr)
        self._note_processes()
        with contextlib.suppress(OSError):  # a detached launcher's output is a file in that full folder
            self._summary(report, code)
        return code

    def _reserve_space(self) -> None:
        """Hold the space report.json, run.json and processes.json take at the end (RESERVE_FILE),
        so that a run folder that fills up still gets its report."""
        size = (RESERVE_BASE + RESERVE_PER_ROBOT * len(self.scenario.robots)
                + RESERVE_PER_FAULT * len(self.scenario.faults))
        reserve(self.out / RESERVE_FILE, size)

    def _release_reserve(self) -> None:
        with contextlib.suppress(OSError):
            (self.out / RESERVE_FILE).unlink()

    def _save_report(self, path: Path, report: dict) -> None:
        """report.json into the space reserved at the start; if even that is short, one with the
        verdict only; if not even that, the verdict on stderr."""
        self._release_reserve()
        text = json.dumps(report, indent=2, sort_keys=True, default=str)
        try:
            write_atomic(path, text)
            return
        except OSError as e:
            error = e
        short = {k: report[k] for k in ("scenario", "seed", "mode", "ticks", "ticks_planned", "end_reason", "outcome",
                                        "problems", "notes", "launcher_problems", "launcher", "report_source")
                 if k in report}
        short["truncated"] = (f"only the verdict: the whole report ({len(text)} bytes) could not be written "
                              f"({error.strerror}, {describe_space(self.out)}); `swarm report` rebuilds it from trace.rec")
        try:
            write_atomic(path, json.dumps(short, indent=2, sort_keys=True, default=str))
            return
        except OSError as e:
            error = e
        print(f"swarm up: cannot write {path}: {error}; the verdict: outcome {report.get('outcome')}", file=sys.stderr)
        for p in report.get("problems", []):
            if isinstance(p, dict):
                print(f"problem: {p.get('code')}: {p.get('message')}", file=sys.stderr)

    def _make_credentials(self, clients: bool):
        """A fresh credential per process in DIR/credentials (0600), unless --insecure; a gossip
        mesh has no hub to enforce the ACL at, so it runs without (and says so)."""
        if self.connect:
            creds = self.credentials
            self.security = ({"enabled": False, "reason": "--insecure", "summary": "[yellow]off[/yellow] (--insecure): "
                              "the router admits anyone"} if creds is None else
                             {"enabled": True, "authentication": "mtls+usrpwd" if creds.tls else "usrpwd", "acl": True,
                              "acl_enforced_by": "router", "credentials": str(creds.folder),
                              "summary": f"the swarm's credentials from {creds.folder}; ACL enforced by its router"})
            return creds
        if self.insecure or not clients:
            why = "--insecure" if self.insecure else "--mesh: a peer mesh has no router to enforce the ACL at"
            self.security = {"enabled": False, "reason": why, "summary": f"[yellow]off[/yellow] ({why}): any local "
                             "process can join the bus and publish as anyone"}
            return None
        tls = self.router
        creds = self.credentials = security.make_credentials(self.out / "credentials", self.swarm_id,
                                                             [r.id for r in self.scenario.robots], tls=tls,
                                                             hosts=list(self.scenario.hosts))
        how = "mutual TLS (swarm CA) + user/password" if tls else "user/password"
        where = "the router process" if self.router_process else "the launcher's hub"
        self.security = {"enabled": True, "authentication": "mtls+usrpwd" if tls else "usrpwd", "acl": True,
                         "acl_enforced_by": "router" if self.router_process else "hub", "credentials": str(creds.folder),
                         "summary": f"{how}, one credential per process; ACL enforced by {where}"}
        return creds

    def _run_processes(self, sup: Supervisor, scenario_file: Path, session_args: list[str], identity=None) -> int:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        specs = process_specs(self.scenario, scenario_file, self.out, self.swarm_id, session_args, self.programs,
                              identity, first_incarnations=self._previous_incarnations())
        # A robot a join fault starts is supervised from the beginning but started by the
        # supervisor at the barrier of its join (the monitor's ProcessControl "start").
        joining = {keys.process_name("robot", r) for r in self.scenario.joining_ids}
        for spec in specs["robots"]:
            if spec.name in joining and spec.name not in self.placed:
                sup.add(spec)
        # robots started here (joining ones too: their specs are the same objects), not those placed elsewhere
        self._use_fork_server([s for s in specs["robots"] if s.name not in self.placed])
        elsewhere = [s.name for s in specs["robots"] if s.name in self.placed and s.name not in joining]
        specs["robots"] = [s for s in specs["robots"] if s.name not in joining and s.name not in self.placed]
        n_robots = len(specs["robots"]) + len(elsewhere)
        box_run = (self.scenario.world or {}).get("kind") == "boxpush"
        cols = [TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"), TimeElapsedColumn()]
        with Progress(*cols, console=self.console, disable=not self.show_progress, transient=False) as bar:
            failed = self._start_all(sup, bar, specs, elsewhere, n_robots)
            if failed is not None:
                return failed
            st = self.state
            st.last_progress = time.monotonic()
            ticking = bar.add_task("ticks", total=self.scenario.ticks, info="")
            end_seen_at = None
            relayed_at = 0.0
            noted_at = time.monotonic()
            while True:
                if self.interrupted:
                    return 130
                if time.monotonic() - noted_at > 1.0:
                    noted_at = time.monotonic()
                    self._note_processes()
                if sup.log_error is not None and is_disk_full(sup.log_error[1]):
                    self._on_disk_full(f"the launcher cannot write the log of {sup.log_error[0]}: {sup.log_error[1].strerror}")
                self._check_services()
                if st.failure:
                    return 1
                # a box run has no targets: "observed 0%" would be misleading, show the box instead
                score = (_box_score(st.status_text) if box_run else f"observed {st.observed_fraction:.0%}  ")
                bar.update(ticking, completed=max(0, st.tick + 1),
                           info=f"tick {max(0, st.tick)}/{self.scenario.ticks}  {score}"
                                f"robots alive {st.robots_alive}/{n_robots}")
                if st.done or st.clock_end:
                    end_seen_at = self.end_seen_at = end_seen_at or time.monotonic()
                    monitor = sup.children["monitor"]
                    report_ready = (self.out / "report.json").exists() and st.done
                    # a monitor killed with restart_after comes back first, so that it writes the report
                    monitor_gone = not monitor.running and "monitor" not in sup.pending_restarts
                    # one (re)started around the end may have missed Clock(end): relay the world's, so
                    # that it ends as usual (report with end_reason "end", the missed ticks a marked gap)
                    if (monitor.running and sup.alive.get("monitor") and not st.done and self.bus is not None
                            and st.end_clock is not None and time.monotonic() - max(end_seen_at, monitor.started_at) > 1.0
                            and time.monotonic() - relayed_at > 1.0):
                        relayed_at = time.monotonic()
                        try:
                            e = st.end_clock
                            self.bus.publish(keys.clock(self.swarm_id), ClockMessage(
                                tick=e.tick, time=e.time, phase="end", mode=e.mode, ticks_total=e.ticks_total))
                        except Exception:
                            pass
                    # the last resort: SIGTERM (at shutdown) makes it write what it has
                    late_monitor = (monitor.running and monitor.started_at > end_seen_at and sup.alive.get("monitor")
                                    and time.monotonic() - monitor.started_at > 15.0)
                    if monitor_gone or report_ready or late_monitor or time.monotonic() - end_seen_at > END_GRACE_SECONDS:
                        bar.update(ticking, completed=self.scenario.ticks)
                        return 0
                elif time.monotonic() - st.last_progress > STALL_SECONDS:
                    st.failure = f"no progress for {STALL_SECONDS:.0f}s at tick {st.tick}"
                    return 1
                time.sleep(0.1)

    def _start_all(self, sup: Supervisor, bar, specs: dict, elsewhere: list[str], n_robots: int) -> int | None:
        """Router, monitor, robots (those of other hosts: until live), world, each live in turn;
        None when all are, else the run's exit code (130 interrupted, 1 a start failed)."""
        starting = bar.add_task("starting", total=n_robots + 2, info="")
        try:
            if self.router_process:
                sup.wait_live("router", self.start_timeout)
            for name in ("monitor",):
                sup.start(specs[name])
                sup.wait_live(name, self.start_timeout)
                bar.advance(starting)
            self._check_interrupt()
            sup.start_many(specs["robots"], max_starting=8, timeout=self.start_timeout,
                           progress=lambda k: (bar.update(starting, completed=1 + k, info=f"robots live {k}/{n_robots}"),
                                               self._check_interrupt()))
            for k, name in enumerate(elsewhere):  # started by their hosts' `swarm node`
                sup.wait_live(name, self.start_timeout)
                live = n_robots - len(elsewhere) + k + 1
                bar.update(starting, completed=1 + live, info=f"robots live {live}/{n_robots}")
                self._check_interrupt()
            sup.start(specs["world"])
            sup.wait_live("world", self.start_timeout)
            bar.update(starting, completed=n_robots + 2, info=f"all {n_robots + 2} processes live")
            _runs.write_run(self.out, state="running")
            self._note_processes()
        except (_Interrupted, InterruptedError):
            return 130
        except (TimeoutError, RuntimeError) as e:
            self.state.failure = f"start-up failed: {e}"
            return 1
        return None

    def _previous_incarnations(self) -> dict:
        """A resumed run's robots: each starts at the incarnation after its last (seqs keep rising)."""
        if not self.resume:
            return {}
        rows = ((_runs.read_json(self.out / _runs.PROCESSES_FILE) or {}).get("processes") or {})
        return {n: int(r.get("incarnations", 0)) for n, r in rows.items()
                if isinstance(r, dict) and isinstance(r.get("incarnations"), int)}
    def _use_fork_server(self, robot_specs: list) -> None:
        """Start the robots' template (deploy/_forkserver.py) and have every robot spec, restarts
        included, forked from it. Off with --no-fork-server, with stand-in programs (tests), and
        where the launcher cannot be the robots' reaper (not Linux); a template that does not come
        up leaves the robots spawned as before."""
        import subprocess
        import tempfile

        from . import _forkserver

        if not self.fork_server or (self.programs or {}).get("robot") or not robot_specs:
            return
        if not _forkserver.become_subreaper():
            return
        folder = tempfile.mkdtemp(prefix="swarm-fork-")  # short: a unix socket path has at most 107 bytes
        path = os.path.join(folder, "template.sock")
        log = open(self.out / "logs" / "forkserver.log", "ab")
        try:
            argv = [PY, "-m", "deploy._forkserver", "--socket", path, "--reaper", str(os.getpid())]
            from .supervisor import _SETPRIV

            if _SETPRIV:
                argv = [_SETPRIV, "--pdeathsig", "KILL", "--", *argv]
            popen = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                     cwd=str(Path(__file__).resolve().parent.parent), start_new_session=True,
                                     env=dict(os.environ, PYTHONUNBUFFERED="1"))
        finally:
            log.close()
        self._template = (popen, path, folder)
        if not _forkserver.wait_ready(path, popen, self.start_timeout):
            self._stop_fork_server()
            return
        prefix = len(PROGRAMS["robot"])

        def fork(argv: list[str], env: dict, cwd):
            # the launcher's own folder, as a spawned child would inherit it: the template runs in
            # the repository, and a relative --out (runs/x) names a folder from where `swarm up` ran
            return _forkserver.fork_robot(path, argv[prefix:], env, cwd or os.getcwd())

        for spec in robot_specs:
            spec.fork = fork

    def _stop_fork_server(self) -> None:
        import shutil
        import subprocess

        if self._template is None:
            return
        popen, _, folder = self._template
        self._template = None
        popen.terminate()
        try:
            popen.wait(5)
        except subprocess.TimeoutExpired:
            popen.kill()
            popen.wait(5)
        shutil.rmtree(folder, ignore_errors=True)

    def _check_interrupt(self) -> None:
        if self.interrupted:
            raise _Interrupted()

    def _shutdown(self, sup: Supervisor) -> None:
        """Robots and world first, the monitor last (it may still be writing the report)."""
        why = "stopped: interrupted" if self.interrupted else ("stopped: the run failed" if self.state.failure
                                                               else "stopped at the end of the run")
        names = [n for n in sup.children if n.startswith("robot/")] + ["world"]
        for n in names:
            if n in sup.children and sup.children[n].running:
                sup.children[n].expected_exit = why
                sup._killpg(sup.children[n], signal.SIGTERM)
        deadline = time.monotonic() + 5
        for n in names:
            c = sup.children.get(n)
            if c is not None and c.popen is not None:
                try:
                    c.popen.wait(max(0.05, deadline - time.monotonic()))
                except Exception:
                    pass
        if "monitor" in sup.children:
            # the monitor writes report.json at the end (or, interrupted, on SIGTERM): give it time
            mon = sup.children["monitor"]
            late = self.end_seen_at is not None and mon.started_at > self.end_seen_at and not self.state.done
            if mon.running and (self.state.done or self.state.clock_end) and not self.interrupted and not late:
                # a finished run: the monitor ends by itself once report and plots are written
                deadline = time.monotonic() + 10.0
                while mon.running and time.monotonic() < deadline:
                    time.sleep(0.05)
            # failed or interrupted: SIGTERM makes the monitor write what it has
            sup.stop_process("monitor", timeout=30.0, reason=why)

    def _write_report(self, sup: Supervisor, code: int) -> dict:
        path = self.out / "report.json"
        report: dict = {}
        if path.exists():
            try:
                report = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError):
                report = {"report_error": "report.json written by the monitor could not be read"}
        monitor_wrote = bool(report) and "cmommt" in report
        if not monitor_wrote and (self.out / "trace.rec").exists():
            # the monitor died before its report: the trace holds what it scored
            try:
                import monitor as monitor_pkg

                report, _ = monitor_pkg.rebuild_report(self.out, self.scenario)
                report["report_source"] = "rebuilt from trace.rec by the launcher (the monitor wrote no report)"
            except Exception as e:  # a broken trace still ends in a report
                report = {"report_error": f"could not rebuild from trace.rec: {type(e).__name__}: {e}"}
        if not report:
            report = {"scenario": self.scenario.name, "complete": False,
                      "note": "the monitor wrote no report; this one is the launcher's"}
        world = self.out / "world.json"
        if world.exists():  # the world's own account: outcome, deadline misses (realtime), barrier timeouts
            try:
                w = json.loads(world.read_text())
                report["world"] = {k: w[k] for k in ("outcome", "mode", "ticks_run", "ticks_per_s", "deadline_misses",
                                                     "deadline_misses_per_robot", "deadline_miss_ticks", "robot_ticks", "late_commands_per_robot", "commands_missing_per_robot",
                                                     "ticks_without_sensors_per_robot", "external_bodies",
                                                     "barrier_timeouts", "faults_applied", "resumed_from",
                                                     "refused", "forged") if k in w}
            except (OSError, json.JSONDecodeError, TypeError):
                pass
        self._recover_counters(report, sup)
        self._add_denials(report)
        exits = sup.exits()
        report["processes"] = {
            name: {"incarnations": sup.children[name].incarnation + 1, "exits": recs,
                   "unexpected_exits": sum(1 for r in recs if not r["expected"])}
            for name, recs in exits.items()
        }
        report["crashes"] = self._crashes(report)
        report["launcher"] = {
            "swarm_id": self.swarm_id, "exit_code": code, "interrupted": bool(self.interrupted),
            "failure": self.state.failure, "router": self.router_process, "endpoint": getattr(self, "endpoint", ""),
            "topology": getattr(self, "topology", ""), "wall_seconds": round(time.monotonic() - self.t0, 2),
            "placed_elsewhere": sorted(self.placed),
            "last_tick": self.state.tick, "out": str(self.out),
            "security": {k: v for k, v in self.security.items() if k != "summary"},
            "resumed": bool(self.resume),
            "end_clock_seen": bool(self.state.clock_end),  # the world's Clock(end) reached the launcher
            "stopped_by": self._stopped_by(),
            "faults_dropped": self.faults_dropped,
        }
        self._verdict(report, sup, monitor_wrote, code)
        if report["launcher"]["stopped_by"] == "swarm down":  # asked for: 0 when it stopped cleanly
            code = 0 if report["outcome"] in ("stopped", "ok") else 1
        report["launcher"]["exit_code"] = self.exit_code = 1 if (report["problems"] and code == 0) else code
        self._save_report(path, report)
        return report

    def _stopped_by(self) -> str:
        """Who stopped the run before its end ("" when nobody did)."""
        if not self.interrupted:
            return ""
        if (self.out / _runs.DOWN_FILE).exists():
            return "swarm down"
        return "Ctrl-C" if self.stop_signal == signal.SIGINT else signal.Signals(self.stop_signal).name

    def _crashes(self, report: dict) -> list[dict]:
        """report.json's `crashes`: every exit of a process that nobody asked for (no fault, no
        restart, no stop at the end or by `swarm down`), here or on another host's `swarm node`
        (its ProcessReport, which the monitor recorded). An exit with code 0 by itself within a
        second of the end is the end of the run, heard after the exit."""
        end = self.end_seen_at
        rows = [row for at, row in self.unplanned_exits
                if row["exit_code"] != 0 or end is None or at < end - 1.0]
        for r in report.get("process_reports") or []:
            if (isinstance(r, dict) and r.get("event") == "exited" and not r.get("expected")
                    and r.get("target") in self.placed and r.get("returncode") != 0):
                detail = str(r.get("detail", ""))  # "unexpected (crashed at tick N): ERROR" (deploy/supervisor.py)
                said = CRASH_TICK.search(detail.encode())
                rows.append({"process": r["target"], "incarnation": r.get("incarnation", 0),
                             "tick": int(said.group(1)) if said else r.get("tick", -1),
                             "exit_code": r.get("returncode"), "error": detail.partition(": ")[2]})
        return rows

    def _add_denials(self, report: dict) -> None:
        """report.json's `denied` ({who: count}) and `denied_reasons`: the logins the hub (the
        launcher's own session) or the router process refused (swarm_bus.denials)."""
        from swarm_bus import denials as _denials

        counter = _denials.DenialCounter()
        hub_log = getattr(self, "hub_log", None)
        if hub_log is not None:
            hub_log.sync()
            counter.merge(hub_log.counter.counts())
        if self.router_process and self.credentials is not None:
            counter.merge(_denials.read_counts(self.out / ROUTER_DENIED_FILE))
        counts = counter.counts()
        if counts["denied"]:
            report.update(counts)
            report["denied_at"] = "router" if self.router_process else "hub"

    def _recover_counters(self, report: dict, sup: Supervisor) -> None:
        """Every process's message counters in report.messages: an incarnation whose bus_stats
        event the monitor never got (killed, or the monitor was gone) from its log's last
        bus_stats line (swarm_bus.counters)."""
        from monitor.report import messages_summary
        from swarm_bus import counters as _counters

        msgs = report.get("messages") if isinstance(report.get("messages"), dict) else {}
        by = msgs.get("by_process") if isinstance(msgs.get("by_process"), dict) else {}
        per: dict[str, dict] = {}
        sources: dict[str, str] = {}
        for name, row in by.items():
            if isinstance(row, dict):
                per[name] = {-1: {k: row.get(k, 0) for k in _counters.COUNT_FIELDS}}  # already summed
                sources[name] = str(row.get("source", "bus_stats"))
        for name in sorted(sup.children):
            if not (name == "world" or name.startswith("robot/")):
                continue
            reported = set((by.get(name) or {}).get("incarnations_reported") or [])
            try:
                logged = _counters.from_log((self.out / "logs" / log_file_name(name)).read_text(errors="replace"))
            except OSError:
                continue
            if name == "world":  # the world counts its incarnations by its resumes; the log by its starts
                logged = {k: dict(v, incarnation=k) for k, v in logged.items()}
            added = {k: v for k, v in logged.items() if k not in reported}
            if not added:
                continue
            per.setdefault(name, {}).update(added)
            sources[name] = "log" if not reported else "bus_stats+log"
        if self.bus is not None:  # the launcher's own session (the supervisor)
            per["supervisor"] = {0: _counters.counters(self.bus.stats(), final=True)}
            sources["supervisor"] = "launcher"
        if not per:
            return
        summary = messages_summary(per, sources)
        for name, row in summary["by_process"].items():
            old = by.get(name) or {}
            row["incarnations_reported"] = sorted(set(old.get("incarnations_reported") or [])
                                                  | {k for k in per[name] if k >= 0})
        report["messages"] = dict(msgs, **summary)

    def _verdict(self, report: dict, sup: Supervisor, monitor_wrote: bool, code: int) -> None:
        """report.json's `outcome` and `problems`: the monitor's (or the rebuilt) verdict, with
        what only the launcher knows."""
        from monitor import with_verdict

        extra: list[dict] = []
        if not monitor_wrote:
            mon = report.get("processes", {}).get("monitor", {})
            last = (mon.get("exits") or [{}])[-1]
            extra.append({"code": "monitor_lost", "message": f"the monitor exited ({last.get('returncode')}: "
                          f"{last.get('reason', 'never started')}) with no successor to write the report"
                          + ("; report.json is rebuilt from trace.rec" if "report_source" in report else "")})
        requests = {f.get("request") for f in report.get("faults", []) if isinstance(f, dict) and f.get("request")}
        for c in list(sup.controls_done):
            if c["request"] not in requests:
                extra.append({"code": "unrequested_process_control",
                              "message": f"the supervisor carried out {c['action']} {c['target']} (request {c['request']}, "
                                         f"src {c['src']!r}) that the monitor never applied: a forged control (only the "
                                         f"transport's access control stops it, docs/security.md)"})
        w = report.get("world") or {}
        if isinstance(w, dict) and (w.get("refused") or w.get("forged")):
            r = report.setdefault("refusals", {}).setdefault("world", {})
            for name in ("refused", "forged"):
                merged = dict(r.get(name) or {})
                for k, n in (w.get(name) or {}).items():
                    merged[k] = max(n, merged.get(k, 0))
                r[name] = merged
        own = self.bus.stats() if self.bus is not None else {}
        if own.get("refused") or own.get("forged"):
            report.setdefault("refusals", {})["supervisor"] = {"refused": own["refused"], "forged": own["forged"]}
        from monitor.report import assess_denials

        extra += assess_denials(report)
        if self.disk_full:
            extra.append({"code": "disk_full", "message": self.disk_full})
        if self.state.failure and self.state.failure != f"disk full: {self.disk_full}":
            extra.append({"code": "launcher_failure", "message": self.state.failure})
        report["launcher_problems"] = extra
        # a stop asked for (swarm down, Ctrl-C) is no failure: outcome "stopped" unless something else failed
        with_verdict(report, extra, max_missed_share=self.scenario.monitor["max_missed_share"],
                     links_impaired=bool(self.scenario.bus.get("impairments")),
                     crashes=self.scenario.monitor.get("crashes", "problem"),
                     lockstep_misses=self.scenario.monitor.get("lockstep_misses", "problem"),
                     stopped_by=report["launcher"].get("stopped_by", ""))

    def _summary(self, report: dict, code: int) -> None:
        print_summary(self.console, report, self.out, code, self.state.failure)


class _Interrupted(Exception):
    pass


def _box_score(status_text: str) -> str:
    """The box part of the monitor's status line ("box 54.0/1000"), or nothing; short, so that the
    progress bar keeps its width on an 80-column terminal."""
    import re

    m = re.search(r"box \S+", status_text or "")
    return f"{m.group(0)}  " if m else ""
