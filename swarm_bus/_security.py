"""Transport identity of a swarm: one principal per process, its credential, and the ACL.

Identity comes from Zenoh's own authentication (user/password, and mutual TLS with a
certificate per process from the swarm's CA), never from a payload's `src`. The router
of the swarm enforces Zenoh's own access control: each principal may put only on the
keys `grants` lists for it, derived from swarm_bus/_keys.py in one place.

`grants` and `access_control` are pure (no Zenoh, no files): the ACL is testable and
docs/security.md's table is checked against it. `make_credentials` writes the files.
"""

from __future__ import annotations

import datetime
import os
import secrets
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from . import _keys as keys

# Principals other than robots; a robot's principal is "robot-<id>" (one key chunk, usable
# as a username and as a certificate common name), and the driver of a real robot's body,
# on the robot's own host, is "driver-<id>" (docs/porting.md).
SERVICE_PRINCIPALS = ("world", "monitor", "supervisor", "cli", "router")
ROBOT_PREFIX = "robot-"
DRIVER_PREFIX = "driver-"
NODE_PREFIX = "node-"  # the `swarm node` of a host: "node-<host>"


def principal_for(process_name: str) -> str:
    """'robot/r3' -> 'robot-r3'; 'driver/r3' -> 'driver-r3'; 'node/lab-a' -> 'node-lab-a'; 'world' -> 'world'."""
    role, _, ident = process_name.partition("/")
    if role == "robot" and ident:
        return ROBOT_PREFIX + keys.check_chunk(ident, "robot id")
    if role == "driver" and ident:
        return DRIVER_PREFIX + keys.check_chunk(ident, "robot id")
    if role == "node" and ident:
        return NODE_PREFIX + keys.check_chunk(ident, "host")
    if role in SERVICE_PRINCIPALS and not ident:
        return role
    raise ValueError(f"process {process_name!r} has no principal (allowed: robot/<id>, driver/<id>, node/<host>, "
                     f"{', '.join(SERVICE_PRINCIPALS)})")


def principals(robot_ids: Iterable[str], hosts: Iterable[str] = ()) -> list[str]:
    """Every principal of a swarm: each robot's agent and its body's driver, the services, and
    each host's node. A simulated run never uses the drivers' credentials (the world drives
    every body); they exist so that any robot of the scenario can be carried to hardware
    with the same files."""
    ids = list(robot_ids)
    return ([principal_for(keys.process_name("robot", r)) for r in ids]
            + [principal_for(keys.process_name("driver", r)) for r in ids] + list(SERVICE_PRINCIPALS)
            + [principal_for(keys.process_name("node", h)) for h in hosts])


@dataclass(frozen=True)
class Grant:
    """What one principal may publish: puts on `puts`, liveliness tokens on `tokens`."""

    principal: str
    puts: tuple[str, ...]
    tokens: tuple[str, ...]
    # keys outside swarm/<sid>/** it may also subscribe to and receive (every member reads the
    # swarm's own keys): the ROS 2 topics a ros2 bridge reads from its robot
    reads: tuple[str, ...] = ()


def grants(swarm_id: str, robot_ids: Sequence[str], hosts: Sequence[str] = ()) -> list[Grant]:
    """Every principal's publishing rights in swarm `swarm_id` (docs/security.md's table).

    The supervisor may also put the world's Clock: it relays the world's Clock(end) to a
    monitor restarted around the end (deploy/_up.py). It already owns every process
    (it can kill any of them), so this gives it nothing new.

    The `swarm node` of each host in `hosts` reports on its own key only, never on the
    supervisor's nor another node's; the monitor takes from that key reports on the
    processes the scenario places on that host only (deploy/_node.py)."""
    s = swarm_id
    out = [Grant(principal_for(keys.process_name("robot", r)),
                 (keys.activity(s, r), keys.command(s, r), keys.event(s, "robot", r)),
                 (keys.liveliness(s, "robot", r),)) for r in robot_ids]
    # A real robot's driver puts its own body's sensors only, or (an external body among
    # simulated ones) its pose (it reads its commands as every member reads the swarm); the
    # world keeps the right to every robot's sensors, which a simulated body needs.
    out += [Grant(principal_for(keys.process_name("driver", r)), (keys.sensors(s, r), keys.body_pose(s, r)),
                  (keys.liveliness(s, "driver", r),)) for r in robot_ids]
    out += [
        Grant("world", (keys.all_sensors(s), keys.truth(s), keys.clock(s), keys.tick_clock(s), keys.event(s, "world")),
              (keys.liveliness(s, "world"),)),
        Grant("monitor", (keys.barrier_ack(s), keys.monitor_status(s), keys.event(s, "monitor"),
                          keys.supervisor_control(s), keys.impairment(s), keys.world_control(s)),
              (keys.liveliness(s, "monitor"),)),
        Grant("supervisor", (keys.supervisor_report(s), keys.clock(s), keys.event(s, "supervisor")),
              (keys.liveliness(s, "supervisor"),)),
        Grant("cli", (keys.fault_request(s),), ()),
        Grant("router", (), (keys.liveliness(s, "router"),)),
    ]
    out += [Grant(principal_for(keys.process_name("node", h)), (keys.node_report(s, h), keys.event(s, "node", h)),
                  (keys.liveliness(s, "node", h),)) for h in hosts]
    return out


# Subscribing and liveliness watching are open to every authenticated principal: the
# swarm's traffic is not secret from its own members (docs/security.md, not defended).
_READ = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query")


def access_control(swarm_id: str, robot_ids: Sequence[str], match: str = "usernames", hosts: Sequence[str] = (),
                   extra: Sequence[Grant] = ()) -> dict:
    """The router's `access_control` config: deny by default; a principal's ingress puts and
    liveliness tokens only on its own keys; every principal may subscribe to the swarm and
    receive (egress) all of it. `match` is how Zenoh names the subject of a link:
    "usernames" (user/password) or "cert_common_names" (mutual TLS). `extra`: grants of
    principals beyond the scenario's own (a ros2 bridge's, deploy/_ros2_bridge.bridge_grant),
    whose `reads` lets them subscribe to and receive those keys too."""
    if match not in ("usernames", "cert_common_names"):
        raise ValueError(f"match {match!r}: allowed values are usernames, cert_common_names")
    known = {g.principal for g in grants(swarm_id, robot_ids, hosts)}
    for g in extra:
        if g.principal in known:
            raise ValueError(f"principal {g.principal!r} is already one of the swarm's own")
        known.add(g.principal)
    everything = keys.everything(swarm_id)
    rules = [
        {"id": "read", "messages": list(_READ), "flows": ["ingress", "egress"], "permission": "allow",
         "key_exprs": [everything]},
        {"id": "deliver", "messages": ["put", "liveliness_token"], "flows": ["egress"], "permission": "allow",
         "key_exprs": [everything]},
    ]
    subjects = [{"id": "member"}]  # no condition: every link that passed authentication
    policies = [{"id": "members", "rules": ["read", "deliver"], "subjects": ["member"]}]
    for g in [*grants(swarm_id, robot_ids, hosts), *extra]:
        own: list[str] = []
        if g.puts:
            rules.append({"id": f"put-{g.principal}", "messages": ["put"], "flows": ["ingress"],
                          "permission": "allow", "key_exprs": list(g.puts)})
            own.append(f"put-{g.principal}")
        if g.tokens:
            rules.append({"id": f"alive-{g.principal}", "messages": ["liveliness_token"], "flows": ["ingress"],
                          "permission": "allow", "key_exprs": list(g.tokens)})
            own.append(f"alive-{g.principal}")
        outside = [k for k in g.puts if not k.startswith(everything[:-2])]
        if g.reads or outside:
            # Declarations both ways on what it reads and on what it puts outside the swarm's
            # keys: a session puts only where it has heard of a subscriber (Zenoh's write-side
            # filtering), so a ROS node's subscription to the bridge's cmd_vel must reach it.
            rules.append({"id": f"read-{g.principal}", "messages": list(_READ), "flows": ["ingress", "egress"],
                          "permission": "allow", "key_exprs": list(g.reads) + outside})
            own.append(f"read-{g.principal}")
        if g.reads:
            rules.append({"id": f"receive-{g.principal}", "messages": ["put"], "flows": ["egress"],
                          "permission": "allow", "key_exprs": list(g.reads)})
            own.append(f"receive-{g.principal}")
        if own:
            subjects.append({"id": g.principal, match: [g.principal]})
            policies.append({"id": f"own-{g.principal}", "rules": own, "subjects": [g.principal]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects, "policies": policies}


# --- credential files ---------------------------------------------------------
CA_DAYS = 30  # a swarm's CA lives as long as a deployment, not forever: rotate by regenerating


@dataclass(frozen=True)
class Credentials:
    """The credential files of one swarm in `folder` (mode 0700, files 0600)."""

    folder: Path
    tls: bool

    def password_file(self, principal: str) -> Path:
        return self.folder / f"{principal}.password"

    @property
    def dictionary_file(self) -> Path:
        return self.folder / "router.users"  # the router's user:password list; only the router reads it

    @property
    def ca_file(self) -> Path:
        return self.folder / "ca.pem"

    def cert_file(self, principal: str) -> Path:
        return self.folder / f"{principal}.crt"

    def key_file(self, principal: str) -> Path:
        return self.folder / f"{principal}.key"

    @property
    def acl_file(self) -> Path:
        return self.folder / "acl.json"

    def identity(self, principal: str, *, router: bool = False) -> dict[str, str]:
        """SessionOptions fields that give a process `principal`'s identity; a router's also
        check everyone else's (`router`: the user list) and enforce the ACL."""
        out = {"user": principal, "password_file": str(self.password_file(principal))}
        if self.tls:
            out.update(tls_ca=str(self.ca_file), tls_cert=str(self.cert_file(principal)), tls_key=str(self.key_file(principal)))
        if router:
            out.update(auth_dictionary=str(self.dictionary_file), acl_file=str(self.acl_file))
        return out

    def session_flags(self, principal: str, *, router: bool = False) -> list[str]:
        """The same as command-line flags (swarm_bus.add_session_arguments)."""
        out: list[str] = []
        for k, v in self.identity(principal, router=router).items():
            out += ["--" + k.replace("_", "-"), v]
        return out


def load_credentials(folder: str | Path) -> Credentials:
    """The credentials `make_credentials` wrote (TLS when a CA is there)."""
    folder = Path(folder)
    if not (folder / "acl.json").is_file():
        raise ValueError(f"{folder}: no credentials here (expected acl.json; make them with `swarm credentials`)")
    return Credentials(folder, (folder / "ca.pem").is_file())


def with_identity(opts, creds: Credentials, principal: str, *, router: bool = False):
    """A copy of SessionOptions `opts` with `principal`'s credential."""
    import dataclasses

    return dataclasses.replace(opts, **creds.identity(principal, router=router))


def _write_private(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.write(fd, data)
    finally:
        os.close(fd)
    os.chmod(path, 0o600)  # an existing file keeps its old mode through O_CREAT


def make_credentials(folder: str | Path, swarm_id: str, robot_ids: Sequence[str], *, tls: bool = False,
                     router_hosts: Sequence[str] = ("localhost", "127.0.0.1", "router"),
                     hosts: Sequence[str] = (), extra: Sequence[Grant] = ()) -> Credentials:
    """Write a fresh credential for every principal of the swarm into `folder`: a random
    password each (and the router's dictionary of them), the ACL, and with `tls` a swarm CA
    and one certificate per principal (common name = principal; the router's and the
    supervisor's also name `router_hosts`, the addresses clients dial); `hosts` are the
    scenario's [hosts], one `swarm node` principal each; `extra`: grants of further principals
    (access_control). Running it again rotates everything."""
    import json

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    creds = Credentials(folder, tls)
    acl = access_control(swarm_id, robot_ids, "cert_common_names" if tls else "usernames", hosts, extra)  # refuses clashes first
    names = principals(robot_ids, hosts) + [g.principal for g in extra]
    users = []
    for p in names:
        pw = secrets.token_urlsafe(24)
        _write_private(creds.password_file(p), pw.encode())
        users.append(f"{p}:{pw}")
    _write_private(creds.dictionary_file, ("\n".join(users) + "\n").encode())
    _write_private(creds.acl_file, json.dumps(acl, indent=1).encode())
    if tls:
        _make_tls(creds, names, router_hosts)
    return creds


def _make_tls(creds: Credentials, names: Sequence[str], router_hosts: Sequence[str]) -> None:
    import ipaddress

    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = datetime.datetime.now(datetime.timezone.utc)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=CA_DAYS)

    def pem_key(k) -> bytes:
        return k.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "alliance-swarm CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(start).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
                                       key_encipherment=False, data_encipherment=False, key_agreement=False,
                                       encipher_only=False, decipher_only=False), critical=True)
          .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
          .sign(ca_key, hashes.SHA256()))
    _write_private(creds.ca_file, ca.public_bytes(serialization.Encoding.PEM))
    for p in names:
        key = ec.generate_private_key(ec.SECP256R1())
        alt: list = [x509.DNSName(p)]
        if p in ("router", "supervisor"):  # the two that listen: `swarm router`, and `swarm up`'s own hub
            for h in router_hosts:
                try:
                    alt.append(x509.IPAddress(ipaddress.ip_address(h)))
                except ValueError:
                    alt.append(x509.DNSName(h))
        cert = (x509.CertificateBuilder()
                .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, p)]))
                .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(start).not_valid_after(end)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.SubjectAlternativeName(alt), critical=False)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]),
                               critical=False)
                .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
                .sign(ca_key, hashes.SHA256()))
        _write_private(creds.cert_file(p), cert.public_bytes(serialization.Encoding.PEM))
        _write_private(creds.key_file(p), pem_key(key))


def grants_table(swarm_id: str = "SID", robot_id: str = "ID", host: str = "HOST") -> str:
    """docs/security.md's table of who may publish what (a test checks the page against it)."""
    rows = ["| principal | may put on | may hold the liveliness token |", "|---|---|---|"]
    for g in grants(swarm_id, [robot_id], [host]):
        puts = "<br>".join(f"`{k}`" for k in g.puts) or "nothing"
        tokens = "<br>".join(f"`{k}`" for k in g.tokens) or "none"
        rows.append(f"| `{g.principal}` | {puts} | {tokens} |")
    return "\n".join(rows) + "\n"
