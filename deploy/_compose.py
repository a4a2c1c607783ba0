"""`swarm compose`: a docker compose file for real hosts.

Written as JSON, which is valid YAML, so no YAML library is needed. One service per
robot with its id written out (never a replica number), a router every process
connects to as a client, the world and the monitor. The resolved scenario travels
inside the file as an inline compose config (`configs.scenario.content`), so the
file is the whole deployment. Process faults need `swarm up`'s supervisor; under
compose a crashed robot is simply not restarted (restart: "no")."""

from __future__ import annotations

import json

from swarm_bus import Scenario

IMAGE = "alliance-swarm:latest"
ROUTER_PORT = 7447
SCENARIO_PATH = "/etc/swarm/scenario.json"


def compose_document(scenario: Scenario, swarm_id: str | None = None, lease_ms: int | None = None, context: str = ".") -> dict:
    """`context` is the repository root as seen from the compose file's folder."""
    sid = swarm_id or "".join(c if c.isalnum() or c in "_-" else "-" for c in scenario.name)
    lease = lease_ms or scenario.bus["lease_ms"]
    client = ["--mode", "client", "--connect", f"tcp/router:{ROUTER_PORT}", "--connect-timeout-ms", "-1", "--lease-ms", str(lease)]
    common = ["--scenario", SCENARIO_PATH, "--swarm-id", sid]
    build = {"context": context, "dockerfile": "deploy/Dockerfile"}
    config = [{"source": "scenario", "target": SCENARIO_PATH}]

    def service(command: list[str], **extra) -> dict:
        s = {"image": IMAGE, "build": build, "command": command, "configs": config, "depends_on": ["router"],
             "restart": "no", "init": True}
        s.update(extra)
        return s

    services: dict = {
        "router": {"image": IMAGE, "build": build, "init": True, "restart": "unless-stopped",
                   "command": ["python", "-m", "deploy.cli", "router", "--listen", f"tcp/0.0.0.0:{ROUTER_PORT}", "--swarm-id", sid],
                   "ports": [f"{ROUTER_PORT}:{ROUTER_PORT}"]},
        "monitor": service(["python", "-m", "monitor", *common, "--out", "/runs", *client], volumes=["./runs:/runs"]),
        "world": service(["python", "-m", "world_service", *common, "--out", "/runs", *client], volumes=["./runs:/runs"],
                         depends_on=["router", "monitor"]),
    }
    for r in scenario.robots:
        services[f"robot-{r.id}"] = service(["python", "-m", "robot_agent", "--id", r.id, *common, *client])
    return {
        "name": sid.lower(),
        "services": services,
        "configs": {"scenario": {"content": json.dumps(scenario.raw, sort_keys=True)}},
    }


def compose_text(scenario: Scenario, **kw) -> str:
    return json.dumps(compose_document(scenario, **kw), indent=2) + "\n"
