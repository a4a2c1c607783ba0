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
import os
import signal
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from swarm_bus import ClockMessage, Event, MonitorStatus, Scenario, dump_scenario, keys, open_bus
from swarm_bus import security
from swarm_bus.runtime import install_stop_signals, wait_until
from swarm_bus.disk import DISK_FULL_EXIT, describe_space, is_disk_full

from . import _launch_plan, _run_end, _runs, _up_report
from ._forkserver import Template
from ._joining import default_swarm_id, load_joining_credentials
from ._launch_plan import (LaunchOptions, Roster, Topology, live_spec, on_one_machine, plan_processes, plan_sessions,
                           plan_topology, previous_incarnations, security_summary)
from ._specs import PROGRAMS
from ._summary import print_summary
from .supervisor import Supervisor

__all__ = ["LaunchOptions", "Launcher", "RunState", "make_swarm_id", "on_one_machine", "print_summary"]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
    """`swarm up`'s shell: it executes the launch plan (deploy/_launch_plan.py), watches the
    run, and leaves the verdict to deploy/_run_end.py."""

    def __init__(self, scenario: Scenario, out: Path, options: LaunchOptions | None = None, *, console=None):
        from rich.console import Console

        from swarm_bus import tick_window

        self.scenario = scenario
        self.out = Path(out)
        self.options = options = options or LaunchOptions()
        self.plan: Topology = plan_topology(scenario, options)
        self.console = console or Console(stderr=False)
        self.start_timeout = options.start_timeout
        self.credentials: security.Credentials | None = None
        self.security: dict = {}
        self._template: Template | None = None  # the robots' fork server while it runs
        self.state = RunState(ticks=scenario.ticks, on_end=self._on_end,
                              ahead=tick_window(scenario.mode, (scenario.world or {}).get("realtime_hz", 10.0)))
        # a resumed run keeps its swarm id: its monitor and world continue their own trace and checkpoint
        self.resume = options.resume
        self.swarm_id = (options.resume or {}).get("swarm_id") or options.swarm_id or make_swarm_id(scenario)
        self._files_lock = threading.Lock()
        self.interrupted = 0
        self.stop_signal = 0  # the signal of the first stop request (SIGINT: Ctrl-C)
        self.monitor_restarts = 0
        self.unplanned_exits: list[tuple[float, dict]] = []  # (monotonic time, crash row) of every exit nobody asked for
        self.disk_full = ""  # why the run folder is full (the problem disk_full), once anything found it so
        self.end_seen_at: float | None = None
        self.sup: Supervisor | None = None
        self.bus = None
        self.hub_log = None  # the hub's refused logins, from Zenoh's log (swarm_bus.denials)
        self.endpoint = ""
        self.exit_code = 1
        self.t0 = time.monotonic()
        self.connect: str | None = None  # `--connect`: the swarm's router, which runs already
        self.placed: set[str] = set()  # processes [hosts] puts on other hosts (their `swarm node` runs them)

    def join(self, endpoint: str | None, *, swarm_id: str | None = None, credentials: str | None = None,
             router: bool = False, mesh: bool = False) -> str:
        """`swarm up --connect`: join a router that runs already, start only what the scenario
        places on no host, and leave the rest to each host's `swarm node` (deploy/_node.py).
        Returns why not ("" when fine): bad input, nothing started."""
        if endpoint is None:
            return "--swarm-id and --credentials go with --connect ROUTER"
        if router or mesh:
            return "--connect joins a router that runs already: --router and --mesh do not go with it"
        if self.plan.router_process:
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
            self.credentials = load_joining_credentials(credentials, self.options.insecure, endpoint, "--connect")
        except ValueError as e:
            return str(e)
        self.connect, self.swarm_id, self.placed = endpoint, sid, set(where)
        self.plan = plan_topology(self.scenario, self.options, joined=True)
        return ""

    # --- signals: Ctrl-C stops cleanly, a second one stops at once ---------
    def _on_signal(self, signum: int) -> None:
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
        # a crash, unless it is a clean exit at the end (see _run_end.crashes) or a stop for a full disk
        if not record.expected and record.returncode != DISK_FULL_EXIT:
            self.unplanned_exits.append((time.monotonic(), {
                "process": child.spec.name, "incarnation": record.incarnation,
                "tick": self.state.tick if record.tick is None else record.tick,
                "exit_code": record.returncode, "error": record.error}))
        name = child.spec.name
        action = _run_end.exit_action(name, record.expected, record.returncode, disk_full_exit=DISK_FULL_EXIT,
                                      interrupted=bool(self.interrupted),
                                      failed=bool(self.state.failure), monitor_restarts=self.monitor_restarts)
        if action == "disk_full":
            self._on_disk_full(f"{name} stopped for it (exit code {DISK_FULL_EXIT}"
                               + (f": {child.last_line.strip()})" if child.last_line.strip() else ")"))
        elif action == "restart_monitor":  # it appends to the same trace; the report marks the gap
            self.monitor_restarts += 1
            self.sup.restart_later("monitor", 0.2)
        elif action == "service_exit":  # a failure, unless the end message is merely behind it
            self.state.service_exits.append((time.monotonic(), name, record))

    def _check_services(self) -> None:
        st = self.state
        st.failure = st.failure or _run_end.service_failure(st.service_exits, st.done or st.clock_end,
                                                            time.monotonic(), self.out / "logs")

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
            _up_report.reserve_space(out, self.scenario)
            _runs.write_run(out, swarm_id=self.swarm_id, scenario=self.scenario.name, command="up", state="starting",
                            scenario_digest=scenario_digest(self.scenario), started_wall=time.time(), folder=str(out),
                            detached=self.options.detached, resumed=bool(self.resume), exit_code=None)
            dump_scenario(self.scenario, scenario_file)
            return True
        except OSError as e:  # nothing started yet: the verdict is this line
            _up_report.release_reserve(out)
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
        undo_signals = install_stop_signals(self._on_signal, (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
        sup = self.sup = Supervisor(out / "logs", on_exit=self._on_exit, live_timeout=self.start_timeout)
        if self.placed:
            sup.owns = lambda target: target not in self.placed  # the others' node answers for them
        code = 1
        try:
            sessions, creds = self._sessions(sup)
            if creds is not None and self.plan.star:
                # the hub's refused logins, from Zenoh's log (docs/security.md, "Denials"); its lines go
                # to logs/hub.log, never to the console
                from swarm_bus.denials import capture_zenoh_log

                self.hub_log = capture_zenoh_log(out / "logs" / "hub.log")
            with open_bus(sessions.own, self.swarm_id, "supervisor", lockstep=self.scenario.mode == "lockstep") as bus:
                # only now does the endpoint take a client (the launcher's hub listens, or a router took it)
                self._announce(sessions.hub, self.plan.clients, creds)
                sup.attach(bus, self.swarm_id)
                self.bus = bus
                self._subscribe(bus)
                if self.options.live is not None:
                    sup.start(live_spec(self.swarm_id, self.options.live, sessions.child.to_args(), creds))
                    self.console.print(f"  live view: in Foxglove, Open connection -> ws://127.0.0.1:{self.options.live}")
                try:
                    identity = (lambda name: creds.session_flags(security.principal_for(name))) if creds else None
                    code = self._run_processes(sup, scenario_file, sessions.child.to_args(), identity)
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
            undo_signals()
        return self._finish(sup, code)

    def _sessions(self, sup: Supervisor):
        """The plan's sessions, with a fresh credential per process (DIR/credentials, 0600) where it
        has them; the router process started first where it has one (announced once the bus is open)."""
        plan = self.plan
        creds = self.credentials
        if plan.credentials:
            creds = self.credentials = security.make_credentials(
                self.out / "credentials", self.swarm_id, [r.id for r in self.scenario.robots], tls=plan.tls,
                hosts=list(self.scenario.hosts))
        self.security = security_summary(plan, creds, self.options.insecure)
        sessions = plan_sessions(plan, port=free_port(), lease_ms=self.scenario.bus["lease_ms"],
                                 swarm_id=self.swarm_id, out=self.out, creds=creds, connect=self.connect)
        if sessions.router is not None:
            sup.start(sessions.router)
        self.endpoint = sessions.hub
        return sessions, creds

    def _announce(self, hub: str, clients: bool, creds) -> None:
        _runs.write_run(self.out, endpoint=hub, topology=self.plan.kind,  # `swarm fault RUN` reads them
                        credentials=str(creds.folder) if creds is not None else None)
        self.console.print(f"swarm {self.swarm_id}: {len(self.scenario.robots)} robots, {self.scenario.mode}, "
                           f"{self.scenario.ticks} ticks, {self.plan.kind} on {hub}, run folder {self.out}")
        self.console.print(f"  security: {self.security['summary']}", soft_wrap=True)
        cli_flags = " ".join(creds.session_flags("cli")) + " " if creds else ""
        self.console.print(f"  faults by hand: swarm fault --swarm-id {self.swarm_id} --connect {hub} "
                           f"{'--zenoh-mode client ' if clients else ''}{cli_flags}KIND TARGET", soft_wrap=True)
        self.console.print(f"  or, on this machine: swarm fault {self.out} KIND TARGET", soft_wrap=True)

    def _subscribe(self, bus) -> None:
        bus.declare_alive("supervisor")
        bus.subscribe(keys.monitor_status(self.swarm_id), self.state.on_status, expect=MonitorStatus,
                      check=self.state.check_status)
        bus.subscribe(keys.all_clocks(self.swarm_id), self.state.on_clock, expect=ClockMessage,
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

    def _run_processes(self, sup: Supervisor, scenario_file: Path, session_args: list[str], identity=None) -> int:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        first = previous_incarnations(_runs.read_json(self.out / _runs.PROCESSES_FILE)) if self.resume else {}
        roster = plan_processes(self.scenario, scenario_file, self.out, self.swarm_id, session_args,
                                programs=self.options.programs, identity=identity, first_incarnations=first,
                                placed=self.placed)
        for spec in roster.joining:
            sup.add(spec)
        self._use_fork_server(roster.local_robots)
        cols = [TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.fields[info]}"), TimeElapsedColumn()]
        with Progress(*cols, console=self.console, disable=not self.options.progress, transient=False) as bar:
            failed = self._start_all(sup, bar, roster)
            if failed is not None:
                return failed
            return self._watch(sup, bar, roster.n_robots)

    def _watch(self, sup: Supervisor, bar, n_robots: int) -> int:
        """The run, from every process live to its end (0), a failure (1) or a stop (130)."""
        st = self.state
        st.last_progress = time.monotonic()
        ticking = bar.add_task("ticks", total=self.scenario.ticks, info="")
        box_run = (self.scenario.world or {}).get("kind") == "boxpush"
        relayed_at = 0.0
        noted_at = time.monotonic()
        while True:
            if self.interrupted:
                return 130
            now = time.monotonic()
            if now - noted_at > 1.0:
                noted_at = now
                self._note_processes()
            if sup.log_error is not None and is_disk_full(sup.log_error[1]):
                self._on_disk_full(f"the launcher cannot write the log of {sup.log_error[0]}: {sup.log_error[1].strerror}")
            self._check_services()
            if st.failure:
                return 1
            # a box run has no targets: "observed 0%" would be misleading, show the box instead
            score = (_box_score(st.status_text) if box_run else f"observed {st.observed_fraction:.0%}  ")
            bar.update(ticking, completed=max(0, st.tick + 1), info=f"tick {max(0, st.tick)}/{self.scenario.ticks}  "
                                                                    f"{score}robots alive {st.robots_alive}/{n_robots}")
            if st.done or st.clock_end:
                end_seen_at = self.end_seen_at = self.end_seen_at or now
                mon = sup.children["monitor"]
                # a monitor killed with restart_after comes back first, so that it writes the report
                monitor = _run_end.MonitorView(mon.running, bool(sup.alive.get("monitor")), mon.started_at,
                                               "monitor" in sup.pending_restarts)
                if (not st.done and st.end_clock is not None and self.bus is not None
                        and _run_end.relay_end_due(monitor, end_seen_at, relayed_at, now)):
                    relayed_at = now
                    self._relay_end(st.end_clock)
                if _run_end.end_wait_over(monitor, end_seen_at, (self.out / "report.json").exists() and st.done, now):
                    bar.update(ticking, completed=self.scenario.ticks)
                    return 0
            else:
                st.failure = _run_end.stall(st.last_progress, now, st.tick)
                if st.failure:
                    return 1
            time.sleep(0.1)

    def _relay_end(self, e) -> None:
        """The world's Clock(end) again, for a monitor (re)started around the end that missed it:
        it then ends as usual (report with end_reason "end", the missed ticks a marked gap)."""
        with contextlib.suppress(Exception):
            self.bus.publish(keys.clock(self.swarm_id), ClockMessage(tick=e.tick, time=e.time, phase="end", mode=e.mode,
                                                                     ticks_total=e.ticks_total))

    def _start_all(self, sup: Supervisor, bar, roster: Roster) -> int | None:
        """Router, monitor, robots (those of other hosts: until live), world, each live in turn;
        None when all are, else the run's exit code (130 interrupted, 1 a start failed)."""
        n_robots = roster.n_robots
        starting = bar.add_task("starting", total=n_robots + 2, info="")
        try:
            if self.plan.router_process:
                sup.wait_live("router", self.start_timeout)
            sup.start(roster.monitor)
            sup.wait_live("monitor", self.start_timeout)
            bar.advance(starting)
            self._check_interrupt()
            sup.start_many(roster.robots, max_starting=8, timeout=self.start_timeout,
                           progress=lambda k: (bar.update(starting, completed=1 + k, info=f"robots live {k}/{n_robots}"),
                                               self._check_interrupt()))
            for k, name in enumerate(roster.elsewhere):  # started by their hosts' `swarm node`
                sup.wait_live(name, self.start_timeout)
                live = len(roster.robots) + k + 1
                bar.update(starting, completed=1 + live, info=f"robots live {live}/{n_robots}")
                self._check_interrupt()
            sup.start(roster.world)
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

    def _use_fork_server(self, robot_specs: list) -> None:
        """Start the robots' template (deploy/_forkserver.py) and have every robot spec, restarts
        included, forked from it. Off with --no-fork-server and with stand-in programs (tests)."""
        if not self.options.fork_server or (self.options.programs or {}).get("robot") or not robot_specs:
            return
        self._template = Template.start(self.out / "logs" / "forkserver.log", self.start_timeout)
        if self._template is not None:
            fork = self._template.forker(len(PROGRAMS["robot"]))
            for spec in robot_specs:
                spec.fork = fork

    def _stop_fork_server(self) -> None:
        if self._template is not None:
            self._template, template = None, self._template
            template.stop()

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
                wait_until(lambda: not mon.running, 10.0, poll=0.05)
            # failed or interrupted: SIGTERM makes the monitor write what it has
            sup.stop_process("monitor", timeout=30.0, reason=why)

    def _write_report(self, sup: Supervisor, code: int) -> dict:
        """report.json: the monitor's (deploy/_up_report.py) with what only the launcher knows,
        and the verdict and exit code (deploy/_run_end.py)."""
        out = self.out
        report, monitor_wrote = _up_report.monitor_report(out, self.scenario)
        world = _up_report.world_account(out)
        if world is not None:
            report["world"] = world
        own_stats = self.bus.stats() if self.bus is not None else None
        _up_report.recover_counters(report, out, list(sup.children), own_stats)
        router_denied = (out / _launch_plan.ROUTER_DENIED_FILE
                         if self.plan.router_process and self.credentials is not None else None)
        _up_report.add_denials(report, self.hub_log, router_denied, "router" if self.plan.router_process else "hub")
        report["processes"] = _run_end.process_rows(sup.exits(), {n: c.incarnation + 1 for n, c in sup.children.items()})
        report["crashes"] = _run_end.crashes(self.unplanned_exits, self.end_seen_at, report.get("process_reports"),
                                             self.placed)
        report["launcher"] = {
            "swarm_id": self.swarm_id, "exit_code": code, "interrupted": bool(self.interrupted),
            "failure": self.state.failure, "router": self.plan.router_process, "endpoint": self.endpoint,
            "topology": self.plan.kind, "wall_seconds": round(time.monotonic() - self.t0, 2),
            "placed_elsewhere": sorted(self.placed),
            "last_tick": self.state.tick, "out": str(out),
            "security": {k: v for k, v in self.security.items() if k != "summary"},
            "resumed": bool(self.resume),
            "end_clock_seen": bool(self.state.clock_end),  # the world's Clock(end) reached the launcher
            "stopped_by": _run_end.stopped_by(bool(self.interrupted), (out / _runs.DOWN_FILE).exists(), self.stop_signal),
            "faults_dropped": list(self.options.faults_dropped),
        }
        _run_end.add_refusals(report, own_stats or {})
        problems = _run_end.launcher_problems(report, monitor_wrote=monitor_wrote, controls_done=list(sup.controls_done),
                                              disk_full=self.disk_full, failure=self.state.failure)
        self.exit_code = _run_end.decide(report, self.scenario, problems, code)
        _up_report.save_report(out, report)
        return report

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
