"""Key expressions of ROS 2's Zenoh middleware (rmw_zenoh), as its design document
(docs/design.md of ros2/rmw_zenoh, "Topic and Service name mapping to Zenoh key
expressions" and "Graph Cache") writes them. Pure: strings in, strings out.

Data:        ``<domain_id>/<fully_qualified_name>/<dds_type_name>/<type_hash>``
             (the name without its leading slash), e.g.
             ``0/robot1/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...``
Liveliness:  ``@ros2_lv/<domain_id>/<session_id>/<node_id>/<entity_id>/<kind>/<enclave>/<namespace>/<node>``
             and, for a publisher (MP) or subscription (MS), then
             ``/<qualified_name>/<dds_type_name>/<type_hash>/<qos>``; names are
             mangled (every ``/`` becomes ``%``; an empty one is ``%``).
"""

from __future__ import annotations

import re

LIVELINESS_PREFIX = "@ros2_lv"
ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")  # node, publisher, subscription, service server, client
_NAME = re.compile(r"^[A-Za-z0-9_/~{}]*$")
_TYPE = re.compile(r"^([A-Za-z0-9_]+)/(msg|srv)/([A-Za-z0-9_]+)$")


def mangle(name: str) -> str:
    """Every '/' as '%'; an empty name is '%' (a liveliness key chunk cannot be empty)."""
    return name.replace("/", "%") if name else "%"


def fully_qualified_name(namespace: str, topic: str) -> str:
    """'/robot1' + 'chatter' -> '/robot1/chatter'; an absolute topic ignores the namespace."""
    for what, value in (("namespace", namespace), ("topic", topic)):
        if not _NAME.match(value) or "//" in value:
            raise ValueError(f"ROS 2 {what} {value!r}: letters, digits, '_' and single '/' only")
    if not topic or topic.endswith("/"):
        raise ValueError(f"ROS 2 topic {topic!r}: must be a name")
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic}"


def dds_type_name(ros_type: str) -> str:
    """'geometry_msgs/msg/Twist' -> 'geometry_msgs::msg::dds_::Twist_' (the CDR type name)."""
    m = _TYPE.match(ros_type)
    if not m:
        raise ValueError(f"ROS 2 type {ros_type!r}: expected package/msg/Name")
    pkg, sub, name = m.groups()
    return f"{pkg}::{sub}::dds_::{name}_"


def topic_key(domain_id: int, namespace: str, topic: str, ros_type: str, type_hash: str) -> str:
    """The data key expression of a topic."""
    if not isinstance(domain_id, int) or not 0 <= domain_id <= 232:
        raise ValueError(f"ROS_DOMAIN_ID {domain_id!r}: 0..232")
    fq = fully_qualified_name(namespace, topic)
    return f"{domain_id}/{fq.lstrip('/')}/{dds_type_name(ros_type)}/{type_hash}"


def qos_key(depth: int | None = 10, reliability: int | None = None, durability: int | None = None,
            history: int | None = None) -> str:
    """The compact QoS of a liveliness token: rel:dur:hist,depth:deadline s,ns:lifespan s,ns:
    liveliness,s,ns, each field empty when it is the middleware's default. A reliable,
    volatile, keep-last publisher of depth 10 (ROS's usual profile) is '::,10:,:,:,,'."""
    def f(v):
        return "" if v is None else str(int(v))

    return f"{f(reliability)}:{f(durability)}:{f(history)},{f(depth)}:,:,:,,"


def liveliness_key(domain_id: int, session_id: str, node_id: int, entity_id: int, kind: str, namespace: str,
                   node: str, *, topic: str | None = None, ros_type: str | None = None, type_hash: str | None = None,
                   qos: str | None = None, enclave: str = "") -> str:
    """A graph-cache liveliness token: a node's (kind NN) or one of its endpoints'."""
    if kind not in ENTITY_KINDS:
        raise ValueError(f"entity kind {kind!r}: one of {', '.join(ENTITY_KINDS)}")
    if not re.match(r"^[0-9a-f]+$", session_id):
        raise ValueError(f"session id {session_id!r}: the Zenoh session id in hex")
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    key = (f"{LIVELINESS_PREFIX}/{domain_id}/{session_id}/{node_id}/{entity_id}/{kind}/{mangle(enclave)}/"
           f"{mangle(ns)}/{node}")
    if kind == "NN":
        return key
    if topic is None or ros_type is None or type_hash is None:
        raise ValueError(f"a {kind} token needs topic, type and type hash")
    return (f"{key}/{mangle(fully_qualified_name(namespace, topic))}/{dds_type_name(ros_type)}/{type_hash}/"
            f"{qos if qos is not None else qos_key()}")


def liveliness_key_expr(domain_id: int, kind: str, namespace: str, node: str, **endpoint) -> str:
    """The key expression every token `liveliness_key` gives this node (or endpoint) matches,
    whatever its Zenoh session id and entity id (`*` there; node id 0, as the bridge's):
    what an access-control rule grants a ros2 bridge, which learns its session id only when
    it connects."""
    key = liveliness_key(domain_id, "0", 0, 0, kind, namespace, node, **endpoint)
    head = f"{LIVELINESS_PREFIX}/{domain_id}/0/0/0/"
    assert key.startswith(head)
    return f"{LIVELINESS_PREFIX}/{domain_id}/*/0/*/" + key[len(head):]


def attachment(seq: int, timestamp_ns: int, gid: bytes) -> bytes:
    """What rmw_zenoh attaches to every put: seq (int64 LE), source time in ns since the
    epoch (int64 LE), the GID's length (one byte, 16) and the GID."""
    if len(gid) != 16:
        raise ValueError("a publisher GID is 16 bytes")
    return seq.to_bytes(8, "little", signed=True) + timestamp_ns.to_bytes(8, "little", signed=True) + bytes([16]) + gid
