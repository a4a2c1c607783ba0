"""`swarm compose`: docker compose files for one host, or one per host (`--hosts`).

Written as JSON, which is valid YAML, so no YAML library is needed; every file is checked
against the Compose Specification's own JSON Schema by tests/deploy/test_compose_spec.py.
The resolved scenario travels inside each file as an inline compose config
(`configs.scenario.content`), so a file is the whole deployment of its host.
docs/compose.md explains every choice below.

One host (`compose_document`): one service per process, robots with their ids written
out (never replica numbers), a router every process connects to as a client.
* Healthchecks are liveliness: ``swarm health NAME`` asks the bus whether the process
  holds its token, with the service's own credential. The monitor waits for a healthy
  router, the robots too, the world for a healthy monitor and every robot of tick 0.
* The run's files go to ``./runs/$SWARM_RUN`` (a new name per `docker compose up`; the
  file refuses to start without one), so a second run never finds the first one's
  trace or checkpoint.
* Containers exit by themselves at the end: robots and world on the end clock, the
  monitor once its report is written, the router (``--until-end``) once the monitor has
  gone, so `docker compose up` returns and nothing is torn down before the report.
  Use plain `up`, not `--abort-on-container-exit` (a killed robot would end the run).
* Process faults cannot work here: no supervisor owns the containers. The file says so
  (``x-alliance-swarm.process_faults``) and the monitor fails each such fault with that
  reason; robots that only a join fault starts are behind the ``join`` profile.

Several hosts (`compose_host_documents`, the scenario's ``[hosts]``): one file per host
with a ``swarm node`` service that starts the processes placed on that host and carries
out the monitor's process faults on them (deploy/_node.py), and the router on one host.

Unless `insecure`, the router listens with mutual TLS and enforces the swarm's ACL, and
every service gets only its own credentials as compose secrets (docs/security.md): the
files `swarm credentials` writes into `credentials/` next to the compose file, mounted
under SECRETS_DIR with the same names."""

from __future__ import annotations

import json
import os
from pathlib import Path

from swarm_bus import Scenario, ScenarioError, keys, security

IMAGE = "alliance-swarm:latest"
ROUTER_PORT = 7447
SCENARIO_PATH = "/etc/swarm/scenario.json"
SECRETS_DIR = "/run/secrets/swarm"
CREDENTIALS = "credentials"  # the folder, next to the compose file, that holds the secret files
OUT = "/runs"  # the run folder inside a container
# one folder per run on the host; compose refuses to start without SWARM_RUN (`${VAR:?message}`)
RUN_VOLUME = "./runs/${SWARM_RUN:?set SWARM_RUN to a new run name for every docker compose up}:" + OUT
PROCESS_FAULTS = ("kill", "stop", "pause", "resume", "restart", "replace", "join", "world-kill", "monitor-kill")
NOT_RUN = ("generated and checked against the Compose Specification's JSON Schema; not run under docker by the "
           "project's tests (no container runtime on its machines): see docs/compose.md")
# liveliness healthchecks: often enough that dependants start soon, patient while zenoh is imported
HEALTH = {"interval": "10s", "timeout": "10s", "retries": 3, "start_period": "120s", "start_interval": "1s"}


def build_context(folder: Path, repo: Path) -> tuple[str, str]:
    """The build context (the repository) as the compose files in `folder` name it, and a note
    when that path only holds on this machine: `folder` outside the repository."""
    folder, repo = folder.resolve(), repo.resolve()
    context = os.path.relpath(repo, folder)
    if folder == repo or repo in folder.parents:
        return context, ""
    return context, (f"note: {folder} is outside the repository, so its files build from {context}, a path of this "
                     f"machine; on another host put them in the same folder of a clone (e.g. deploy/hosts/), or "
                     f"build the image there first (docker build -t {IMAGE} -f deploy/Dockerfile .) and start "
                     f"without --build")


class _Builder:
    """What every file of one swarm shares: the swarm id, the client flags, the secrets."""

    def __init__(self, scenario: Scenario, swarm_id: str | None, lease_ms: int | None, context: str, insecure: bool,
                 credentials: str):
        self.scenario = scenario
        self.sid = compose_swarm_id(scenario, swarm_id)
        self.lease = lease_ms or scenario.bus["lease_ms"]
        self.insecure = insecure
        self.proto = "tcp" if insecure else "tls"
        self.credentials = credentials
        self.build = {"context": context, "dockerfile": "deploy/Dockerfile"}
        self.config = [{"source": "scenario", "target": SCENARIO_PATH}]
        self.inside = security.Credentials(_PurePath(SECRETS_DIR), tls=True)
        self.files: dict[str, str] = {}  # secret name -> file name in the credential folder

    def client(self, address: str = "router") -> list[str]:
        return ["--zenoh-mode", "client", "--connect", f"{self.proto}/{address}:{ROUTER_PORT}", "--connect-timeout-ms", "-1",
                "--lease-ms", str(self.lease)]

    def secrets_of(self, principal: str, router: bool = False, extra: tuple[str, ...] = ()) -> tuple[list[str], list[dict]]:
        """`principal`'s credential flags and the secret mounts they need (plus files `extra`)."""
        if self.insecure:
            return [], []
        flags = self.inside.session_flags(principal, router=router)
        paths = [p for p in flags[1::2] if p.startswith(SECRETS_DIR + "/")] + [f"{SECRETS_DIR}/{x}" for x in extra]
        return flags, self._mounts(paths)

    def _mounts(self, paths: list[str]) -> list[dict]:
        mounts = []
        for path in dict.fromkeys(paths):
            name = path.rsplit("/", 1)[1]
            secret = "swarm-" + name.replace(".", "-")
            self.files[secret] = name
            mounts.append({"source": secret, "target": path})
        return mounts

    def health(self, name: str, flags: list[str], address: str = "router") -> dict:
        # a bounded connect: a check that waited for the router forever would only ever time out
        client = ["--zenoh-mode", "client", "--connect", f"{self.proto}/{address}:{ROUTER_PORT}", "--connect-timeout-ms", "5000"]
        test = ["CMD", "python", "-m", "deploy.cli", "health", name, "--swarm-id", self.sid, *client, *flags]
        return {"test": test, **HEALTH}

    def router(self) -> dict:
        flags, mounts = self.secrets_of("router", router=True)
        cmd = ["python", "-m", "deploy.cli", "router", "--listen", f"{self.proto}/0.0.0.0:{ROUTER_PORT}", "--swarm-id",
               self.sid, "--until-end", *(["--insecure"] if self.insecure else ["--credentials", SECRETS_DIR])]
        if not self.insecure:  # the router needs its user list and the ACL too
            mounts = self._mounts([m["target"] for m in mounts] + [f"{SECRETS_DIR}/router.users", f"{SECRETS_DIR}/acl.json"])
        # its own health: a client session of the router's principal on its own port
        svc = {"image": IMAGE, "build": self.build, "init": True, "restart": "no", "command": cmd,
               "ports": [f"{ROUTER_PORT}:{ROUTER_PORT}"],
               "healthcheck": self.health("router", self.secrets_of("router")[0], address="127.0.0.1"),
               "stop_grace_period": "10s"}
        if mounts:
            svc["secrets"] = mounts
        return svc

    def document(self, name: str, services: dict, note: dict) -> dict:
        doc = {"name": name, "services": services,
               "configs": {"scenario": {"content": json.dumps(self.scenario.raw, sort_keys=True)}},
               "x-alliance-swarm": {"swarm_id": self.sid, "scenario": self.scenario.name, "run_folder": "./runs/<SWARM_RUN>",
                                    "not_run": NOT_RUN, **note}}
        if self.files:
            doc["secrets"] = {s: {"file": f"{self.credentials}/{f}"} for s, f in sorted(self.files.items())}
            self.files = {}
        return doc


def compose_document(scenario: Scenario, swarm_id: str | None = None, lease_ms: int | None = None, context: str = ".",
                     insecure: bool = False, credentials: str = CREDENTIALS) -> dict:
    """One host, one service per process. `context` is the repository root and
    `credentials` the credential folder, as seen from the compose file's folder."""
    b = _Builder(scenario, swarm_id, lease_ms, context, insecure, credentials)
    common = ["--scenario", SCENARIO_PATH, "--swarm-id", b.sid]
    healthy = {"condition": "service_healthy"}

    def service(name: str, command: list[str], depends: list[str], **extra) -> dict:
        flags, mounts = b.secrets_of(security.principal_for(name))
        s = {"image": IMAGE, "build": b.build, "command": [*command, *b.client(), *flags], "configs": b.config,
             "depends_on": {d: dict(healthy) for d in depends}, "restart": "no", "init": True,
             "healthcheck": b.health(name, flags)}
        if mounts:
            s["secrets"] = mounts
        s.update(extra)
        return s

    joining = set(scenario.joining_ids)
    at_start = [keys.process_name("robot", r) for r in scenario.robot_ids if r not in joining]
    services: dict = {
        "router": b.router(),
        # the monitor writes its report on the end clock and on SIGTERM: give it the time
        "monitor": service("monitor", ["python", "-m", "monitor", *common, "--out", OUT], ["router"],
                           volumes=[RUN_VOLUME], stop_grace_period="90s"),
        "world": service("world", ["python", "-m", "world_service", *common, "--out", OUT],
                         ["router", "monitor", *[_service_name(n) for n in at_start]], volumes=[RUN_VOLUME]),
    }
    for r in scenario.robots:
        name = keys.process_name("robot", r.id)
        extra = {"profiles": ["join"]} if r.id in joining else {}
        services[_service_name(name)] = service(name, ["python", "-m", "robot_agent", "--id", r.id, *common], ["router"],
                                                **extra)
    wanted = [f for f in scenario.faults if f["kind"] in PROCESS_FAULTS]
    note = {"process_faults": {
        "carried_out_by": "nobody: every process is a container of its own and no supervisor owns them",
        "cannot": list(PROCESS_FAULTS),
        "these_scenario_faults_will_fail": [f"{f['kind']} {f['target'] or ''} at {f['at']:g}".replace("  ", " ")
                                            for f in wanted],
        "instead": "`swarm compose --hosts` (a swarm node per host carries them out), or `swarm up`",
    }}
    if joining:
        note["join_profile"] = (f"robots {', '.join(sorted(joining))} start only with a join fault, which cannot work "
                                "here; `docker compose --profile join up` starts them from the beginning instead")
    return b.document(b.sid.lower(), services, note)


def compose_host_documents(scenario: Scenario, swarm_id: str | None = None, lease_ms: int | None = None,
                           context: str = ".", insecure: bool = False, credentials: str = CREDENTIALS,
                           router_host: str | None = None, router_address: str | None = None,
                           services_host: str = "services") -> dict[str, dict]:
    """One file per host of the scenario's [hosts]: a `swarm node` that runs (and faults)
    what is placed there, and the router on `router_host` (default: the monitor's host),
    which the other hosts dial at `router_address` (default: that host's name). What no
    host lists (usually the world and the monitor: where `swarm up` runs) is placed on
    `services_host`; the scenario inside every file says so, so the monitor sends those
    processes' faults to that host's node."""
    if not scenario.hosts:
        raise ScenarioError("hosts", "--hosts needs [hosts.NAME] tables that say what runs where")
    scenario = with_unplaced_on(scenario, services_host)
    placed = scenario.placement
    router_host = router_host or placed["monitor"]
    if router_host not in scenario.hosts:
        raise ScenarioError("hosts", f"--router-host {router_host}: not a host of the scenario; its hosts are: "
                            f"{', '.join(scenario.hosts)}")
    address = router_address or router_host
    b = _Builder(scenario, swarm_id, lease_ms, context, insecure, credentials)
    docs: dict[str, dict] = {}
    for host in scenario.hosts:
        mine = scenario.processes_on(host)
        node = keys.process_name("node", host)
        here = host == router_host
        dial = "router" if here else address
        flags, mounts = b.secrets_of(security.principal_for(node), extra=() if insecure else ("acl.json",))
        for proc in mine:  # the node hands each child its own credential
            mounts += b.secrets_of(security.principal_for(proc))[1]
        cmd = ["python", "-m", "deploy.cli", "node", SCENARIO_PATH, "--host", host, "--connect",
               f"{b.proto}/{dial}:{ROUTER_PORT}", "--swarm-id", b.sid, "--out", OUT,
               *(["--insecure"] if insecure else ["--credentials", SECRETS_DIR])]
        svc = {"image": IMAGE, "build": b.build, "command": cmd, "configs": b.config, "restart": "no", "init": True,
               "volumes": [RUN_VOLUME], "healthcheck": b.health(node, flags, address=dial),
               # the node stops its processes on SIGTERM, and a monitor placed here writes its report first
               "stop_grace_period": "120s"}
        if mounts:
            svc["secrets"] = _unique(mounts)
        services = {}
        if here:
            services["router"] = b.router()
            svc["depends_on"] = {"router": {"condition": "service_healthy"}}
        services["node"] = svc
        note = {"host": host, "processes": mine,
                "process_faults": {"carried_out_by": f"this host's swarm node ({node})", "cannot": []},
                "router": f"{b.proto}/{address}:{ROUTER_PORT}" + (" (runs here)" if here else "")}
        docs[host] = b.document(f"{b.sid.lower()}-{host.lower()}", services, note)
    return docs


def with_unplaced_on(scenario: Scenario, host: str) -> Scenario:
    """The scenario with every process no [hosts] table lists added to host `host`'s."""
    import copy

    from swarm_bus import parse_scenario

    everyone = ["world", "monitor"] + [keys.process_name("robot", r) for r in scenario.robot_ids]
    missing = [n for n in everyone if n not in scenario.placement]
    if not missing:
        return scenario
    raw = copy.deepcopy(scenario.raw)
    table = raw.setdefault("hosts", {}).setdefault(host, {"run": []})
    table["run"] = list(table.get("run", [])) + missing
    try:
        return parse_scenario(raw, scenario.source)
    except ScenarioError as e:
        raise ScenarioError(e.field, f"--services-host {host}: {str(e).split(': ', 1)[-1]}") from None


def _unique(mounts: list[dict]) -> list[dict]:
    return list({m["target"]: m for m in mounts}.values())


def _service_name(process: str) -> str:
    return process.replace("/", "-")


def compose_swarm_id(scenario: Scenario, swarm_id: str | None = None) -> str:
    return swarm_id or "".join(c if c.isalnum() or c in "_-" else "-" for c in scenario.name)


class _PurePath(str):
    """A path inside the container: joined with '/', never touched on this host."""

    def __truediv__(self, other: str) -> "_PurePath":
        return _PurePath(f"{self}/{other}")

    def is_file(self) -> bool:
        return False


def compose_text(scenario: Scenario, **kw) -> str:
    return json.dumps(compose_document(scenario, **kw), indent=2) + "\n"


def compose_host_texts(scenario: Scenario, **kw) -> dict[str, str]:
    return {h: json.dumps(d, indent=2) + "\n" for h, d in compose_host_documents(scenario, **kw).items()}


# --- `swarm compose` ---------------------------------------------------------------------------------
REPO = Path(__file__).resolve().parent.parent


def _add_compose(sub) -> None:
    comp = sub.add_parser("compose")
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
    comp.set_defaults(func=compose_main)


VERBS = {"compose": _add_compose}


def compose_main(args) -> int:
    import sys

    from . import _scenarios

    if args.hosts:
        return _compose_hosts(args)
    sc = _scenarios.resolve(args.scenario, scale=args.scale)
    sid = compose_swarm_id(sc, args.swarm_id)
    if args.output:
        return _compose_file(args, sc, sid, Path(args.output))
    sys.stdout.write(compose_text(sc, swarm_id=args.swarm_id, insecure=args.insecure))
    if not args.insecure:
        print(f"swarm compose: the file's secrets are in ./{CREDENTIALS}/: make them with `swarm credentials "
              f"{args.scenario} --swarm-id {sid} --out {CREDENTIALS}`", file=sys.stderr)
    return 0


def _compose_file(args, sc: Scenario, sid: str, out: Path) -> int:
    """`swarm compose S -o FILE`: FILE, and its credentials beside it unless --insecure."""
    import sys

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
    return 0


def _compose_hosts(args) -> int:
    """`swarm compose S --hosts -o DIR`: DIR/compose.HOST.yaml per host, and DIR/credentials/."""
    import sys

    from . import _scenarios

    if not args.output:
        print("swarm compose: --hosts writes one file per host: give -o DIR", file=sys.stderr)
        return 2
    sc = _scenarios.resolve(args.scenario, scale=args.scale)
    folder = Path(args.output)
    context, context_note = build_context(folder, REPO)
    texts = compose_host_texts(sc, swarm_id=args.swarm_id, context=context, insecure=args.insecure,
                               router_host=args.router_host, router_address=args.router_address,
                               services_host=args.services_host)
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
