"""`swarm ros2-bridge --robot ID --namespace NS`: one robot's commands and sensors to
and from ROS 2 topics, over Zenoh on rmw_zenoh's key expressions, with no ROS installed.

Two roles:

- ``driver`` (default): a ROS 2 robot is the body. The agent's commands go out as
  ``<ns>/cmd_vel`` (geometry_msgs/Twist); the robot's ``<ns>/odom``
  (nav_msgs/Odometry) comes back as the agent's sensors, one sensors message per
  odometry message (so the sensor rate is the odometry rate), with the rings from
  ``<ns>/target_scan`` / ``<ns>/robot_scan`` (sensor_msgs/LaserScan, 16 rays) when
  something publishes them. When the agent's commands stop for ``--command-timeout``
  the bridge sends a zero Twist: the stop-on-silence the driver contract asks for,
  since a ROS base usually keeps its last cmd_vel. It declares ``alive/driver/<id>``
  while it runs, and forwards sensors only while the agent's token is present.
- ``mirror``: a swarm robot shown in ROS 2 tools (RViz, ros2 topic echo). Its sensors
  go out as ``<ns>/odom``, ``<ns>/target_scan``, ``<ns>/robot_scan``, its commands as
  ``<ns>/cmd_vel``; nothing goes back.

Each ROS endpoint is announced with rmw_zenoh's liveliness tokens (the node, then
one MP/MS token per topic) so that ROS 2's graph tools list it, and each put carries
rmw_zenoh's attachment (sequence number, source time, publisher GID).
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import signal
import sys
import threading
import time

import swarm_bus
from swarm_bus import Command, Sensors, keys

from . import _rmw_keys as rmw
from ._ros2 import (LASER_SCAN, ODOMETRY, TWIST, Ros2Missing, Units, command_to_twist, deserialize, odometry_to_pose,
                    pose_to_odometry, ring_to_scan, scan_to_ring, serialize, type_hash)

log = logging.getLogger("ros2-bridge")

ROLES = ("driver", "mirror")
PRINCIPAL_PREFIX = "ros2-"  # the bridge of robot r3 authenticates as ros2-r3 (bridge_grant)
DEFAULT_NODE = "alliance_bridge"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", required=True, help="the swarm robot id")
    p.add_argument("--swarm-id", default="default", help="swarm id (default: default)")
    p.add_argument("--namespace", required=True, help="the ROS 2 namespace of the robot's topics, e.g. /robot1")
    p.add_argument("--role", choices=ROLES, default="driver", help="driver: a ROS robot is the body; mirror: show a swarm robot in ROS")
    p.add_argument("--domain-id", type=int, default=0, help="ROS_DOMAIN_ID (default 0)")
    p.add_argument("--node-name", default=DEFAULT_NODE, help="the ROS node name announced")
    p.add_argument("--metres-per-unit", type=float, default=1.0, help="metres per arena distance unit")
    p.add_argument("--seconds-per-tick", type=float, default=0.1, help="seconds per tick (speeds are per tick)")
    p.add_argument("--sensing-range", type=float, default=1000.0, help="driver role: the sensing range reported, arena units")
    p.add_argument("--command-timeout", type=float, default=1.0, help="driver role: seconds without a command before a zero Twist")
    swarm_bus.add_session_arguments(p)


# The topics of each role, as (topic, ROS type, entity kind): MP = the bridge publishes,
# MS = it subscribes. One table for the bridge and for its access-control grant.
TOPICS = {
    "driver": (("cmd_vel", TWIST, "MP"), ("odom", ODOMETRY, "MS"), ("target_scan", LASER_SCAN, "MS"),
               ("robot_scan", LASER_SCAN, "MS")),
    "mirror": (("odom", ODOMETRY, "MP"), ("target_scan", LASER_SCAN, "MP"), ("robot_scan", LASER_SCAN, "MP"),
               ("cmd_vel", TWIST, "MP")),
}


def bridge_grant(swarm_id: str, robot: str, namespace: str, role: str = "driver", domain_id: int = 0,
                 node_name: str = DEFAULT_NODE) -> "security.Grant":
    """What the ros2 bridge of `robot` may do at the swarm's router, and nothing more
    (principal ``ros2-<robot>``): put its own ROS topics and hold its own graph tokens
    (rmw_zenoh's keys lie outside swarm/<sid>/**, which the swarm's ACL denies to everyone
    else), read the ROS topics it subscribes to; in the driver role also what a driver may
    (its robot's sensors, its token alive/driver/<robot>)."""
    from swarm_bus import security

    if role not in ROLES:
        raise ValueError(f"ros2 bridge role {role!r}: one of {', '.join(ROLES)}")
    keys.check_chunk(robot, "robot id")
    node = keys.check_chunk(node_name, "ROS node name")
    puts, tokens, reads = [], [rmw.liveliness_key_expr(domain_id, "NN", namespace, node)], []
    for topic, ros_type, kind in TOPICS[role]:
        h = type_hash(ros_type)
        data = rmw.topic_key(domain_id, namespace, topic, ros_type, h)
        (puts if kind == "MP" else reads).append(data)
        tokens.append(rmw.liveliness_key_expr(domain_id, kind, namespace, node, topic=topic, ros_type=ros_type,
                                              type_hash=h, qos=rmw.qos_key(depth=10)))
    if role == "driver":
        puts.insert(0, keys.sensors(swarm_id, robot))
        tokens.insert(0, keys.liveliness(swarm_id, "driver", robot))
    return security.Grant(PRINCIPAL_PREFIX + robot, tuple(puts), tuple(tokens), tuple(reads))


def parse_bridge_spec(spec: str) -> tuple[str, str, str]:
    """`--ros2-bridge ID:NAMESPACE[:ROLE]` -> (robot, namespace, role)."""
    parts = spec.split(":")
    if len(parts) not in (2, 3) or not parts[0] or not parts[1]:
        raise ValueError(f"--ros2-bridge {spec!r}: expected ID:NAMESPACE[:ROLE], e.g. r3:/robot3 or r3:/robot3:mirror")
    role = parts[2] if len(parts) == 3 else "driver"
    if role not in ROLES:
        raise ValueError(f"--ros2-bridge {spec!r}: role {role!r} is not one of {', '.join(ROLES)}")
    rmw.fully_qualified_name(parts[1], "cmd_vel")
    return parts[0], parts[1], role


class Endpoint:
    """One ROS 2 topic: its data key, its liveliness token, and for a publisher its
    GID and sequence numbers."""

    def __init__(self, bridge: "Bridge", topic: str, ros_type: str, kind: str, entity_id: int):
        a = bridge.args
        self.type = ros_type
        h = type_hash(ros_type)
        self.key = rmw.topic_key(a.domain_id, a.namespace, topic, ros_type, h)
        self.token_key = rmw.liveliness_key(a.domain_id, bridge.zid, 0, entity_id, kind, a.namespace, a.node_name,
                                            topic=topic, ros_type=ros_type, type_hash=h, qos=rmw.qos_key(depth=10))
        self.gid = hashlib.blake2b(f"{bridge.zid}/{entity_id}".encode(), digest_size=16).digest()
        self.seq = 0
        self.pub = None
        self._lock = threading.Lock()

    def put(self, session, msg) -> None:
        data = serialize(msg, self.type)
        with self._lock:
            self.seq += 1
            att = rmw.attachment(self.seq, time.time_ns(), self.gid)
            if self.pub is None:
                self.pub = session.declare_publisher(self.key)
            self.pub.put(data, attachment=att)


class Bridge:
    def __init__(self, args, session, bus):
        self.args, self.session, self.bus = args, session, bus
        self.units = Units(args.metres_per_unit, args.seconds_per_tick)
        self.zid = str(session.info.zid())
        self.sid, self.robot = args.swarm_id, args.robot
        self.lock = threading.Lock()
        self.tokens = []
        self.last_command = (0.0, 0.0)
        self.last_command_at = 0.0
        self.agent_alive = False
        self.rings = {"target": [], "robot": []}
        self.tick = 0
        self.t0 = time.monotonic()
        self.stopped_for_silence = True
        self.counts = {"commands": 0, "odometry": 0, "sensors": 0, "invalid_ros": 0}
        self._next_entity = 1
        self.endpoints: dict[str, Endpoint] = {}
        a = args
        self.tokens.append(session.liveliness().declare_token(
            rmw.liveliness_key(a.domain_id, self.zid, 0, 0, "NN", a.namespace, a.node_name)))

    def endpoint(self, topic: str, ros_type: str, kind: str) -> Endpoint:
        ep = Endpoint(self, topic, ros_type, kind, self._next_entity)
        self._next_entity += 1
        self.tokens.append(self.session.liveliness().declare_token(ep.token_key))
        self.endpoints[topic] = ep
        return ep

    # --- driver role -----------------------------------------------------------
    def start_driver(self) -> None:
        eps = {topic: self.endpoint(topic, ros_type, kind) for topic, ros_type, kind in TOPICS["driver"]}
        self.cmd_vel = eps["cmd_vel"]
        self.session.declare_subscriber(eps["odom"].key, self._on_odom)
        for ring in ("target", "robot"):
            self.session.declare_subscriber(eps[f"{ring}_scan"].key, lambda s, ring=ring: self._on_scan(ring, s))
        self.bus.subscribe(keys.command(self.sid, self.robot), self._on_command, expect=Command)
        self.bus.watch_alive(self._on_alive, "robot")
        self.tokens.append(self.session.liveliness().declare_token(keys.liveliness(self.sid, "driver", self.robot)))

    def _on_alive(self, name: str, alive: bool) -> None:
        if name == f"robot/{self.robot}":
            with self.lock:
                self.agent_alive = alive

    def _on_command(self, msg: Command, key: str) -> None:
        with self.lock:
            self.last_command = (msg.speed, msg.turn_rate)
            self.last_command_at = time.monotonic()
            self.stopped_for_silence = False
            self.counts["commands"] += 1
        self.cmd_vel.put(self.session, command_to_twist(msg, self.units))

    def _on_scan(self, ring: str, sample) -> None:
        try:
            scan = deserialize(bytes(sample.payload.to_bytes()), LASER_SCAN)
            values = scan_to_ring(scan, self.args.sensing_range, self.units)
        except Exception as e:
            self._invalid(f"{ring}_scan", e)
            return
        with self.lock:
            self.rings[ring] = values

    def _on_odom(self, sample) -> None:
        try:
            pose, _stamp = odometry_to_pose(deserialize(bytes(sample.payload.to_bytes()), ODOMETRY), self.units)
            with self.lock:
                self.counts["odometry"] += 1
                if not self.agent_alive:
                    return
                tick = self.tick
                self.tick += 1
                rings = dict(self.rings)
            # the run clock of a real robot is wall seconds since the bridge started
            msg = Sensors(robot=self.robot, tick=tick, time=time.monotonic() - self.t0, pose=pose,
                          sensing_range=self.args.sensing_range, target_ring=rings["target"], robot_ring=rings["robot"])
            self.bus.publish(keys.sensors(self.sid, self.robot), msg)
            with self.lock:
                self.counts["sensors"] += 1
        except Exception as e:
            self._invalid("odom", e)

    def _invalid(self, what: str, e: Exception) -> None:
        with self.lock:
            self.counts["invalid_ros"] += 1
            first = self.counts["invalid_ros"] == 1
        if first:
            log.warning("dropped a %s message that did not decode: %s", what, e)

    def watchdog(self) -> None:
        """The stop on silence: a zero Twist once commands stopped for command_timeout."""
        with self.lock:
            due = (not self.stopped_for_silence
                   and time.monotonic() - self.last_command_at > self.args.command_timeout)
            if due:
                self.stopped_for_silence = True
        if due:
            self.cmd_vel.put(self.session, command_to_twist(Command(robot=self.robot, tick=0), self.units))

    # --- mirror role -----------------------------------------------------------
    def start_mirror(self) -> None:
        eps = {topic: self.endpoint(topic, ros_type, kind) for topic, ros_type, kind in TOPICS["mirror"]}
        self.odom_out, self.target_scan, self.robot_scan = eps["odom"], eps["target_scan"], eps["robot_scan"]
        self.cmd_vel = eps["cmd_vel"]
        self.bus.subscribe(keys.sensors(self.sid, self.robot), self._mirror_sensors, expect=Sensors)
        self.bus.subscribe(keys.command(self.sid, self.robot), self._mirror_command, expect=Command)

    def _mirror_sensors(self, msg: Sensors, key: str) -> None:
        with self.lock:
            velocity = self.last_command
            self.counts["sensors"] += 1
        self.odom_out.put(self.session, pose_to_odometry(msg.pose, msg.time, self.units, velocity))
        for ep, ring in ((self.target_scan, msg.target_ring), (self.robot_scan, msg.robot_ring)):
            if len(ring) == 16:
                ep.put(self.session, ring_to_scan(ring, msg.sensing_range, msg.time, self.units))

    def _mirror_command(self, msg: Command, key: str) -> None:
        with self.lock:
            self.last_command = (msg.speed, msg.turn_rate)
            self.counts["commands"] += 1
        self.cmd_vel.put(self.session, command_to_twist(msg, self.units))

    def close(self) -> None:
        for t in self.tokens:
            try:
                t.undeclare()
            except Exception:
                pass


def _add_ros2_bridge(sub) -> None:
    p = sub.add_parser("ros2-bridge", description="Map one robot's commands and sensors to and from ROS 2 topics "
                       "over Zenoh (rmw_zenoh key expressions), with no ROS installed.")
    add_arguments(p)
    p.set_defaults(func=bridge_main)


VERBS = {"ros2-bridge": _add_ros2_bridge}


def bridge_main(args) -> int:
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        keys.check_chunk(args.robot, "robot id")
        keys.check_chunk(args.swarm_id, "swarm id")
        rmw.fully_qualified_name(args.namespace, "cmd_vel")
        Units(args.metres_per_unit, args.seconds_per_tick)
        type_hash(TWIST)  # rosbags is there
        options = swarm_bus.options_from_args(args)
    except (ValueError, Ros2Missing) as e:
        print(f"swarm ros2-bridge: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    name = f"driver/{args.robot}" if args.role == "driver" else "cli"
    with swarm_bus.open_bus(options, args.swarm_id, name) as bus:
        bridge = Bridge(args, bus.session, bus)
        try:
            (bridge.start_driver if args.role == "driver" else bridge.start_mirror)()
            log.info("bridging robot %s <-> ROS 2 namespace %s (%s), e.g. %s", args.robot, args.namespace, args.role,
                     bridge.endpoints["cmd_vel"].key)
            while not stop.wait(0.05):
                if args.role == "driver":
                    bridge.watchdog()
        finally:
            log.info("stopping; %s", bridge.counts)
            bridge.close()
    return 0
