"""The swarm's messages as ROS 2 messages and back, in CDR bytes (pure: no Zenoh).

The wire forms are the ROS 2 standard types, serialised by rosbags (which ships
their definitions and a CDR codec: no ROS installation needed):

- a Command is a ``geometry_msgs/msg/Twist``: ``linear.x`` = speed, ``angular.z`` =
  turn rate, in SI units: our speeds are per tick and our distances arena units,
  so ``Units`` (metres per unit, seconds per tick) converts;
- a Sensors' pose is a ``nav_msgs/msg/Odometry`` (planar: z = 0, the heading as a
  rotation about z), header stamp = the run clock, frame ``odom``, child
  ``base_link``;
- a distance ring (``target_ring``, ``robot_ring``) is a ``sensor_msgs/msg/LaserScan``
  of 16 rays, ray s at the centre of sector s; the sectors are world-frame bearings,
  so the scan's frame is the odometry frame, not the body's; "nothing in the
  sector" (the sensing range) is +inf, as REP 117 says for "no return".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

from swarm_bus import RING_SECTORS, Command

TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
LASER_SCAN = "sensor_msgs/msg/LaserScan"


class Ros2Missing(RuntimeError):
    pass


@lru_cache(maxsize=1)
def typestore():
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise Ros2Missing("the ROS 2 bridge needs rosbags: pip install 'alliance-swarm[ros2]'") from None
    # Jazzy: the distribution rmw_zenoh ships for; these types are the same in every ROS 2 since Humble
    return get_typestore(Stores.ROS2_JAZZY)


def type_hash(ros_type: str) -> str:
    """The REP-2016 type hash (RIHS01_...) that rmw_zenoh puts in its key expressions."""
    return typestore().hash_rihs01(ros_type)


def serialize(msg, ros_type: str) -> bytes:
    return bytes(typestore().serialize_cdr(msg, ros_type))


def deserialize(data: bytes, ros_type: str):
    return typestore().deserialize_cdr(data, ros_type)


@dataclass(frozen=True)
class Units:
    """How our units map to SI: metres per arena unit, seconds per tick."""

    metres_per_unit: float = 1.0
    seconds_per_tick: float = 0.1

    def __post_init__(self) -> None:
        if not (self.metres_per_unit > 0 and self.seconds_per_tick > 0):
            raise ValueError("metres per unit and seconds per tick must be above 0")


def _types():
    return typestore().types


def stamp(seconds: float):
    t = _types()["builtin_interfaces/msg/Time"]
    sec = math.floor(seconds)
    return t(sec=int(sec), nanosec=min(999_999_999, int(round((seconds - sec) * 1e9))))


def header(seconds: float, frame_id: str):
    return _types()["std_msgs/msg/Header"](stamp=stamp(seconds), frame_id=frame_id)


# --- commands <-> Twist -------------------------------------------------------
def command_to_twist(cmd: Command, units: Units):
    T = _types()
    v = T["geometry_msgs/msg/Vector3"]
    return T[TWIST](linear=v(x=cmd.speed * units.metres_per_unit / units.seconds_per_tick, y=0.0, z=0.0),
                    angular=v(x=0.0, y=0.0, z=cmd.turn_rate / units.seconds_per_tick))


def twist_to_command(twist, robot: str, tick: int, units: Units) -> Command:
    return Command(robot=robot, tick=tick, speed=twist.linear.x * units.seconds_per_tick / units.metres_per_unit,
                   turn_rate=twist.angular.z * units.seconds_per_tick)


# --- pose <-> Odometry ----------------------------------------------------------
def yaw_quaternion(heading: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by `heading` about +z."""
    return 0.0, 0.0, math.sin(heading / 2), math.cos(heading / 2)


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def pose_to_odometry(pose, time: float, units: Units, velocity: tuple[float, float] = (0.0, 0.0),
                     frame: str = "odom", child_frame: str = "base_link"):
    """`pose` = [x, y, heading] in arena units; `velocity` = (speed, turn rate) per tick."""
    import numpy as np

    T = _types()
    qx, qy, qz, qw = yaw_quaternion(pose[2])
    p = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](
        x=pose[0] * units.metres_per_unit, y=pose[1] * units.metres_per_unit, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
    v = T["geometry_msgs/msg/Vector3"]
    tw = T[TWIST](linear=v(x=velocity[0] * units.metres_per_unit / units.seconds_per_tick, y=0.0, z=0.0),
                  angular=v(x=0.0, y=0.0, z=velocity[1] / units.seconds_per_tick))
    return T[ODOMETRY](header=header(time, frame), child_frame_id=child_frame,
                       pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
                       twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)))


def odometry_to_pose(odom, units: Units) -> tuple[list[float], float]:
    """([x, y, heading] in arena units, the stamp in seconds)."""
    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    heading = quaternion_yaw(q.x, q.y, q.z, q.w)
    t = odom.header.stamp.sec + odom.header.stamp.nanosec * 1e-9
    return [p.x / units.metres_per_unit, p.y / units.metres_per_unit, heading], t


# --- distance rings <-> LaserScan ----------------------------------------------
def ring_to_scan(ring, sensing_range: float, time: float, units: Units, frame: str = "odom"):
    import numpy as np

    inc = 2 * math.pi / RING_SECTORS
    ranges = np.array([math.inf if r >= sensing_range else r * units.metres_per_unit for r in ring], np.float32)
    return _types()[LASER_SCAN](
        header=header(time, frame), angle_min=inc / 2, angle_max=inc / 2 + inc * (RING_SECTORS - 1),
        angle_increment=inc, time_increment=0.0, scan_time=0.0, range_min=0.0,
        range_max=sensing_range * units.metres_per_unit, ranges=ranges, intensities=np.zeros(0, np.float32))


def scan_to_ring(scan, sensing_range: float, units: Units) -> list[float]:
    """16 distances (arena units) from a scan laid out as ring_to_scan makes one; a
    different layout is an error, since its rays would fall into the wrong sectors."""
    inc = 2 * math.pi / RING_SECTORS
    if len(scan.ranges) != RING_SECTORS or abs(scan.angle_increment - inc) > 1e-6 or abs(scan.angle_min - inc / 2) > 1e-6:
        raise ValueError(f"a ring scan has {RING_SECTORS} rays from {inc / 2:.4f} rad in steps of {inc:.4f} rad")
    out = []
    for r in scan.ranges:
        r = float(r)
        out.append(sensing_range if not math.isfinite(r) else min(sensing_range, max(0.0, r / units.metres_per_unit)))
    return out
