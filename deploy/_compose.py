"""`swarm compose`: a docker compose file for real hosts.

Written as JSON, which is valid YAML, so no YAML library is needed. One service per
robot with its id written out (never a replica number), a router every process
connects to as a client, the world and the monitor. The resolved scenario travels
inside the file as an inline compose config (`configs.scenario.content`), so the
file is the whole deployment. Process faults need `swarm up`'s supervisor; under
compose a crashed robot is simply not restarted (restart: "no").

Unless `insecure`, the router listens with mutual TLS and enforces the swarm's ACL, and
every service gets only its own credential as compose secrets (docs/security.md): the
files `swarm credentials` writes into `credentials/` next to the compose file, mounted
under SECRETS_DIR with the same names."""

from __future__ import annotations

import json

from swarm_bus import Scenario, keys, security

IMAGE = "alliance-swarm:latest"
ROUTER_PORT = 7447
SCENARIO_PATH = "/etc/swarm/scenario.json"
SECRETS_DIR = "/run/secrets/swarm"
CREDENTIALS = "credentials"  # the folder, next to the compose file, that holds the secret files


def compose_document(scenario: Scenario, swarm_id: str | None = None, lease_ms: int | None = None, context: str = ".",
                     insecure: bool = False, credentials: str = CREDENTIALS) -> dict:
    """`context` is the repository root and `credentials` the credential folder, as seen from
    the compose file's folder."""
    sid = compose_swarm_id(scenario, swarm_id)
    lease = lease_ms or scenario.bus["lease_ms"]
    proto = "tcp" if insecure else "tls"
    client = ["--mode", "client", "--connect", f"{proto}/router:{ROUTER_PORT}", "--connect-timeout-ms", "-1",
              "--lease-ms", str(lease)]
    common = ["--scenario", SCENARIO_PATH, "--swarm-id", sid]
    build = {"context": context, "dockerfile": "deploy/Dockerfile"}
    config = [{"source": "scenario", "target": SCENARIO_PATH}]
    inside = security.Credentials(_PurePath(SECRETS_DIR), tls=True)
    files: dict[str, str] = {}  # secret name -> file name in the credential folder

    def secrets_of(principal: str, router: bool = False) -> tuple[list[str], list[dict]]:
        if insecure:
            return [], []
        flags = inside.session_flags(principal, router=router)
        mounts = []
        for path in flags[1::2]:
            if path.startswith(SECRETS_DIR + "/"):
                name = path.rsplit("/", 1)[1]
                secret = "swarm-" + name.replace(".", "-")
                files[secret] = name
                mounts.append({"source": secret, "target": path})
        return flags, mounts

    def service(principal: str, command: list[str], **extra) -> dict:
        flags, mounts = secrets_of(principal)
        s = {"image": IMAGE, "build": build, "command": [*command, *flags], "configs": config, "depends_on": ["router"],
             "restart": "no", "init": True}
        if mounts:
            s["secrets"] = mounts
        s.update(extra)
        return s

    router_flags, router_mounts = secrets_of("router", router=True)
    router_cmd = ["python", "-m", "deploy.cli", "router", "--listen", f"{proto}/0.0.0.0:{ROUTER_PORT}", "--swarm-id", sid,
                  *(["--insecure"] if insecure else ["--credentials", SECRETS_DIR])]
    services: dict = {
        "router": {"image": IMAGE, "build": build, "init": True, "restart": "unless-stopped", "command": router_cmd,
                   "ports": [f"{ROUTER_PORT}:{ROUTER_PORT}"], **({"secrets": router_mounts} if router_mounts else {})},
        "monitor": service("monitor", ["python", "-m", "monitor", *common, "--out", "/runs", *client], volumes=["./runs:/runs"]),
        "world": service("world", ["python", "-m", "world_service", *common, "--out", "/runs", *client],
                         volumes=["./runs:/runs"], depends_on=["router", "monitor"]),
    }
    for r in scenario.robots:
        principal = security.principal_for(keys.process_name("robot", r.id))
        services[f"robot-{r.id}"] = service(principal, ["python", "-m", "robot_agent", "--id", r.id, *common, *client])
    doc = {
        "name": sid.lower(),
        "services": services,
        "configs": {"scenario": {"content": json.dumps(scenario.raw, sort_keys=True)}},
    }
    if files:
        doc["secrets"] = {name: {"file": f"{credentials}/{f}"} for name, f in sorted(files.items())}
    return doc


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
