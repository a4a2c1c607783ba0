"""The launcher's topology plan, pure: which topology a run gets (a router process, the
launcher's hub in a star, a peer mesh, or a router it joins), who checks credentials, every
session's options, and the specs of the processes `swarm up` starts, supervises and waits for.

No Zenoh, no processes, no files: `swarm up` (deploy/_up.py) executes the plan."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from swarm_bus import Scenario, SessionOptions, keys, security

from ._child import ProcessSpec
from ._joining import session_for
from ._specs import PY, process_specs

MESH_MAX_ROBOTS = 24  # `--mesh` with more robots than this still gets the star (a mesh would not start)
# Clients of a router process retry a lost router every 0.1-0.5 s, not zenoh's 1-4 s: after a
# router fault the outage ends when the router is back, not up to 4 s later (a realtime run
# ticks on meanwhile, a lockstep barrier holds).
RECONNECT = "connect/retry:{period_init_ms:100,period_max_ms:500,period_increase_factor:1.5}"
ROUTER_DENIED_FILE = "router-denied.json"  # `swarm router --denied-file`: the logins it refused
ROUTER_PROCESS, STAR, MESH, JOINED = "router process", "star (hub is a router)", "peer mesh", "joined router"


@dataclass(frozen=True)
class LaunchOptions:
    """How `swarm up` runs a scenario (its flags); the defaults are a plain `swarm up`."""

    router: bool = False  # --router: a `swarm router` process (TLS) every process is a client of
    mesh: bool = False  # --mesh: robots talk peer to peer
    mesh_max_robots: int = MESH_MAX_ROBOTS
    insecure: bool = False  # --insecure: no credentials, no ACL
    progress: bool = True  # the progress bar
    start_timeout: float = 60.0  # wall seconds each process may take to become live
    live: int | None = None  # a WebSocket port: serve the run to Foxglove (`swarm live`)
    fork_server: bool = True  # robots forked from a pre-imported template (deploy/_forkserver.py)
    programs: dict | None = None  # the program part per role (tests run stand-ins)
    swarm_id: str | None = None  # a detached run's, chosen by its parent
    resume: dict | None = None  # the run.json of the run to resume (it keeps its swarm id)
    detached: bool = False
    faults_dropped: tuple = ()  # the scenario's faults a shorter --ticks left out


@dataclass(frozen=True)
class Topology:
    kind: str  # ROUTER_PROCESS, STAR, MESH or JOINED: run.json's `topology`, read by the monitor
    router_process: bool  # the supervisor runs the router (it can kill it for a router fault)
    star: bool  # the launcher's session is the hub, a router
    clients: bool  # every child is a client of a router (else a peer of the mesh)
    joined: bool  # `--connect`: a router that runs already, and its swarm's credentials
    credentials: bool  # the launcher makes a fresh credential per process
    tls: bool  # those credentials have a CA and certificates (--router)


def plan_topology(scenario: Scenario, options: LaunchOptions, joined: bool = False) -> Topology:
    """The topology. By default the launcher's session is a router and every child its client
    (a star): a new process's subscriptions reach the hub before its liveliness token does, so
    a robot restarted at a barrier hears every broadcast from that tick on, exactly as in
    deploy/sim.py. In a peer mesh (--mesh) the links to a restarted robot form by gossip after
    it is live and its first broadcasts can be lost; N robots also make N^2/2 links (100 on 2
    cores never finished starting), hence MESH_MAX_ROBOTS. A router fault needs a router the
    supervisor can kill and start again: the hub then runs as its own process."""
    router_process = options.router or any(f["kind"] == "router" for f in scenario.faults)
    star = not joined and not router_process and not (options.mesh and len(scenario.robots) <= options.mesh_max_robots)
    clients = joined or router_process or star
    kind = JOINED if joined else ROUTER_PROCESS if router_process else STAR if star else MESH
    return Topology(kind, router_process, star, clients, joined, credentials=clients and not joined
                    and not options.insecure, tls=options.router)


def security_summary(topology: Topology, creds: security.Credentials | None, insecure: bool) -> dict:
    """run.json's and report.json's `security`, with the line `swarm up` prints ("summary")."""
    if topology.joined:
        if creds is None:
            return {"enabled": False, "reason": "--insecure", "summary": "[yellow]off[/yellow] (--insecure): "
                    "the router admits anyone"}
        return {"enabled": True, "authentication": "mtls+usrpwd" if creds.tls else "usrpwd", "acl": True,
                "acl_enforced_by": "router", "credentials": str(creds.folder),
                "summary": f"the swarm's credentials from {creds.folder}; ACL enforced by its router"}
    if creds is None:
        why = "--insecure" if insecure else "--mesh: a peer mesh has no router to enforce the ACL at"
        return {"enabled": False, "reason": why, "summary": f"[yellow]off[/yellow] ({why}): any local "
                "process can join the bus and publish as anyone"}
    how = "mutual TLS (swarm CA) + user/password" if creds.tls else "user/password"
    where = "the router process" if topology.router_process else "the launcher's hub"
    return {"enabled": True, "authentication": "mtls+usrpwd" if creds.tls else "usrpwd", "acl": True,
            "acl_enforced_by": "router" if topology.router_process else "hub", "credentials": str(creds.folder),
            "summary": f"{how}, one credential per process; ACL enforced by {where}"}


@dataclass(frozen=True)
class Sessions:
    hub: str  # the endpoint every child dials
    own: SessionOptions  # the launcher's session (the supervisor's)
    child: SessionOptions  # every child's, before its own credential
    router: ProcessSpec | None  # the router process to start first, if the topology has one


def plan_sessions(topology: Topology, *, port: int, lease_ms: int, swarm_id: str, out: Path,
                  creds: security.Credentials | None, connect: str | None = None) -> Sessions:
    """Every session's options, and the router process of a topology that has one; `port` is a
    free loopback port for the hub (or the router), `connect` the router a joined run dials."""
    hub = connect or f"{'tls' if creds is not None and topology.tls else 'tcp'}/127.0.0.1:{port}"
    router = None
    if topology.joined:
        own = session_for(hub, lease_ms, creds, "supervisor")
    elif topology.router_process:
        router = ProcessSpec("router", [PY, "-m", "deploy.cli", "router", "--listen", hub, "--swarm-id", swarm_id,
                                        *(["--credentials", str(creds.folder), "--denied-file",
                                           str(out / ROUTER_DENIED_FILE)] if creds else ["--insecure"])])
        own = SessionOptions(mode="client", connect=[hub], connect_timeout_ms=-1, lease_ms=lease_ms,
                             overrides=[RECONNECT])
    else:
        own = SessionOptions(mode="router" if topology.star else "peer", listen=[hub], lease_ms=lease_ms)
    if creds is not None and not topology.joined:
        # the hub of the star checks every child's password and enforces the ACL itself
        own = security.with_identity(own, creds, "supervisor", router=topology.star)
    child = SessionOptions(mode="client" if topology.clients else "peer", connect=[hub], lease_ms=lease_ms,
                           connect_timeout_ms=-1 if topology.clients else None,
                           overrides=[RECONNECT] if topology.router_process else [])
    return Sessions(hub, own, child, router)


def live_spec(swarm_id: str, port: int, session_args: list[str], creds: security.Credentials | None) -> ProcessSpec:
    """`swarm live`: an observer that publishes nothing, so the operator's (cli) credential is enough."""
    return ProcessSpec("live", [PY, "-m", "deploy.cli", "live", "--swarm-id", swarm_id, "--port", str(port),
                                *session_args, *(creds.session_flags("cli") if creds else [])])


@dataclass
class Roster:
    """The processes of a run as the launcher handles them."""

    monitor: ProcessSpec
    world: ProcessSpec
    robots: list[ProcessSpec]  # started here at the start
    joining: list[ProcessSpec]  # supervised here from the start, started at their join fault
    elsewhere: list[str] = field(default_factory=list)  # placed on other hosts: waited for, not started

    @property
    def n_robots(self) -> int:
        """The robots the start waits for: those started here and those of other hosts."""
        return len(self.robots) + len(self.elsewhere)

    @property
    def local_robots(self) -> list[ProcessSpec]:
        """Every robot this launcher starts, at the start or at its join (the fork server's)."""
        return self.robots + self.joining


def plan_processes(scenario: Scenario, scenario_file: Path, out: Path, swarm_id: str, session_args: list[str], *,
                   programs: dict | None = None, identity=None, first_incarnations: dict | None = None,
                   placed: set[str] = frozenset()) -> Roster:
    """Every process's spec (deploy/_specs.py), sorted by what the launcher does with it: a
    robot a join fault starts is supervised from the beginning but started by the supervisor
    at the barrier of its join (the monitor's ProcessControl "start"); one [hosts] places on
    another host is that host's `swarm node`'s to start."""
    specs = process_specs(scenario, scenario_file, out, swarm_id, session_args, programs, identity,
                          first_incarnations=first_incarnations)
    joining = {keys.process_name("robot", r) for r in scenario.joining_ids}
    robots = specs["robots"]
    return Roster(specs["monitor"], specs["world"],
                  robots=[s for s in robots if s.name not in joining and s.name not in placed],
                  joining=[s for s in robots if s.name in joining and s.name not in placed],
                  elsewhere=[s.name for s in robots if s.name in placed and s.name not in joining])


def previous_incarnations(processes: dict | None) -> dict[str, int]:
    """A resumed run's processes (its processes.json): each starts at the incarnation after its
    last, so that its sequence numbers keep rising."""
    rows = (processes or {}).get("processes") or {}
    return {n: int(r.get("incarnations", 0)) for n, r in rows.items()
            if isinstance(r, dict) and isinstance(r.get("incarnations"), int)}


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
