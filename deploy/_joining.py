"""Joining a swarm's router that runs already, as each host's `swarm node` (deploy/_node.py)
and `swarm up --connect` (deploy/_up.py) do: the swarm id every host derives alike, the
swarm's credentials, and a client session to the router."""

from __future__ import annotations


def default_swarm_id(scenario) -> str:
    """What every host derives alike when no --swarm-id is given: the scenario's name as a key chunk."""
    from ._compose import compose_swarm_id

    return compose_swarm_id(scenario)


def session_for(endpoint: str, lease_ms: int, creds, principal: str):
    """Client SessionOptions to the swarm's router for `principal` (its credential when `creds`)."""
    from swarm_bus import SessionOptions, security

    opts = SessionOptions(mode="client", connect=[endpoint], connect_timeout_ms=-1, lease_ms=lease_ms)
    return security.with_identity(opts, creds, principal) if creds is not None else opts


def load_joining_credentials(folder: str | None, insecure: bool, endpoint: str, what: str):
    """The swarm's credentials for a process that joins a router (None with --insecure);
    ValueError with a message for the user."""
    from swarm_bus import security

    if folder is None and not insecure:
        raise ValueError(f"{what}: needs --credentials DIR (made by `swarm credentials`), or --insecure on a trusted network")
    if folder is not None and insecure:
        raise ValueError(f"{what}: --credentials and --insecure exclude each other")
    if folder is None:
        return None
    creds = security.load_credentials(folder)
    if creds.tls and not endpoint.startswith(("tls/", "quic/")):
        raise ValueError(f"{what}: --connect {endpoint}: with TLS credentials the router is reached over tls/ADDRESS:PORT")
    return creds
