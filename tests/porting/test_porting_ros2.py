"""The ROS 2 bridge: rmw_zenoh's key format against its design document's examples,
CDR round trips through rosbags' own deserialiser, byte layouts worked out by hand
from the CDR rules, and the bridge process between a swarm agent and a stand-in ROS
robot over real Zenoh."""

from __future__ import annotations

import math
import queue
import struct
import time

import pytest

pytest.importorskip("rosbags")

import swarm_bus  # noqa: E402
from deploy import _rmw_keys as rmw  # noqa: E402
from deploy._ros2 import (LASER_SCAN, ODOMETRY, TWIST, Units, command_to_twist, deserialize,  # noqa: E402
                          odometry_to_pose, pose_to_odometry, quaternion_yaw, ring_to_scan, scan_to_ring, serialize,
                          twist_to_command, type_hash, yaw_quaternion)
from swarm_bus import Command, Sensors, keys  # noqa: E402
from tests.helpers import wait_until  # noqa: E402

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"
UNITS = Units(metres_per_unit=0.01, seconds_per_tick=0.1)  # 1 unit = 1 cm, 10 ticks a second


# --- key expressions: rmw_zenoh docs/design.md's examples ------------------------------
def test_topic_keys_match_the_documented_examples():
    assert type_hash("std_msgs/msg/String") == STRING_HASH  # rosbags computes REP-2016 hashes as rosidl does
    assert rmw.topic_key(0, "", "chatter", "std_msgs/msg/String", STRING_HASH) == \
        f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert rmw.topic_key(0, "/robot1", "chatter", "std_msgs/msg/String", STRING_HASH) == \
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    assert rmw.topic_key(2, "", "add_two_ints", "example_interfaces/srv/AddTwoInts", ADD_TWO_INTS_HASH) == \
        f"2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}"


def test_liveliness_tokens_match_the_documented_examples():
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    assert rmw.liveliness_key(2, zid, 0, 0, "NN", "", "listener") == f"@ros2_lv/2/{zid}/0/0/NN/%/%/listener"
    assert rmw.liveliness_key(2, zid, 0, 10, "MS", "", "listener", topic="chatter", ros_type="std_msgs/msg/String",
                              type_hash=STRING_HASH) == \
        f"@ros2_lv/2/{zid}/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,10:,:,:,,"
    talker = "8b20917502ee955ac4476e0266340d5c"
    assert rmw.liveliness_key(2, talker, 0, 10, "MP", "", "talker", topic="chatter", ros_type="std_msgs/msg/String",
                              type_hash=STRING_HASH, qos=rmw.qos_key(depth=7)) == \
        f"@ros2_lv/2/{talker}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    # a namespace is mangled in both places it appears
    key = rmw.liveliness_key(0, zid, 0, 3, "MP", "/robot1", "bridge", topic="cmd_vel", ros_type=TWIST,
                             type_hash="RIHS01_x")
    assert "/%robot1/bridge/%robot1%cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_x/" in key


def test_bad_names_are_refused():
    for bad in ("a//b", "a b", "a*"):
        with pytest.raises(ValueError):
            rmw.fully_qualified_name(bad, "cmd_vel")
    with pytest.raises(ValueError):
        rmw.dds_type_name("Twist")
    with pytest.raises(ValueError):
        rmw.topic_key(300, "", "x", TWIST, "h")
    assert rmw.fully_qualified_name("/r1", "/abs") == "/abs"
    assert len(rmw.attachment(1, 2, bytes(16))) == 33


# --- CDR round trips through rosbags --------------------------------------------------
def test_a_command_as_twist_bytes_decodes_to_the_same_command():
    cmd = Command(robot="r0", tick=7, speed=12.5, turn_rate=-0.25)
    data = serialize(command_to_twist(cmd, UNITS), TWIST)
    twist = deserialize(data, TWIST)
    assert twist.linear.x == pytest.approx(1.25) and twist.angular.z == pytest.approx(-2.5)  # m/s, rad/s
    back = twist_to_command(twist, "r0", 7, UNITS)
    assert back.speed == pytest.approx(cmd.speed) and back.turn_rate == pytest.approx(cmd.turn_rate)


def test_a_pose_as_odometry_bytes_decodes_to_the_same_pose():
    pose = [1234.5, -678.25, 2.5]
    data = serialize(pose_to_odometry(pose, 12.75, UNITS, velocity=(10.0, 0.1)), ODOMETRY)
    odom = deserialize(data, ODOMETRY)
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == (12, 750_000_000)
    back, stamp = odometry_to_pose(odom, UNITS)
    assert back == pytest.approx(pose) and stamp == pytest.approx(12.75)
    assert odom.twist.twist.linear.x == pytest.approx(1.0)  # 10 cm per 0.1 s


def test_yaw_survives_the_quaternion_for_every_heading():
    for h in [-3.1, -1.0, 0.0, 0.5, 3.1]:
        assert quaternion_yaw(*yaw_quaternion(h)) == pytest.approx(h)


def test_a_ring_as_a_laser_scan_and_back():
    ring = [float(60 * s) for s in range(15)] + [1000.0]  # the last sector sees nothing
    scan = deserialize(serialize(ring_to_scan(ring, 1000.0, 1.0, UNITS), LASER_SCAN), LASER_SCAN)
    assert math.isinf(scan.ranges[15]) and scan.ranges[3] == pytest.approx(1.8)  # metres
    assert scan.angle_min == pytest.approx(math.pi / 16) and scan.angle_increment == pytest.approx(math.pi / 8)
    assert scan_to_ring(scan, 1000.0, UNITS) == pytest.approx(ring)
    scan.angle_min = 0.0
    with pytest.raises(ValueError):
        scan_to_ring(scan, 1000.0, UNITS)


# --- byte layouts worked out from the CDR rules ---------------------------------------
def test_twist_bytes_by_hand():
    """XCDR1 little-endian: the 4-byte encapsulation header 00 01 00 00, then six float64
    (linear x y z, angular x y z). Alignment counts from after the header, so the first
    double is at body offset 0: no padding, 4 + 48 bytes."""
    data = serialize(command_to_twist(Command(robot="r", tick=0, speed=3.0, turn_rate=0.5), UNITS), TWIST)
    assert data[:4] == b"\x00\x01\x00\x00" and len(data) == 52
    assert struct.unpack_from("<6d", data, 4) == pytest.approx((0.3, 0.0, 0.0, 0.0, 0.0, 5.0))


def test_odometry_bytes_by_hand():
    """Header: stamp sec (int32) at body 0, nanosec (uint32) at 4, frame_id at 8 as a
    uint32 length counting the NUL (5) and 'odom\\0' (to 17); child_frame_id's length
    aligns to 4 (20), 'base_link\\0' runs 24..34; the first float64 (position.x) aligns
    to 8: body offset 40, buffer offset 44. Then position (3), orientation (4), 36
    covariances, twist (6), 36 covariances: 85 doubles in all, ending at 44 + 680."""
    data = serialize(pose_to_odometry([100.0, 200.0, 0.0], 3.5, UNITS), ODOMETRY)
    body = data[4:]
    assert struct.unpack_from("<iI", body, 0) == (3, 500_000_000)
    assert struct.unpack_from("<I", body, 8) == (5,) and body[12:17] == b"odom\x00"
    assert body[17:20] == b"\x00\x00\x00"  # padding to 4
    assert struct.unpack_from("<I", body, 20) == (10,) and body[24:34] == b"base_link\x00"
    assert body[34:40] == bytes(6)  # padding to 8
    assert struct.unpack_from("<3d", body, 40) == pytest.approx((1.0, 2.0, 0.0))  # metres
    assert struct.unpack_from("<4d", body, 64) == pytest.approx((0.0, 0.0, 0.0, 1.0))  # identity rotation
    assert len(data) == 4 + 40 + 85 * 8


# --- the bridge process ------------------------------------------------------------------
@pytest.mark.integration
def test_the_bridge_carries_commands_to_cmd_vel_and_odometry_to_sensors(spawn, port, swarm_id):
    hub = f"tcp/127.0.0.1:{port}"
    ns = "/robot1"
    cmd_key = rmw.topic_key(0, ns, "cmd_vel", TWIST, type_hash(TWIST))
    odom_key = rmw.topic_key(0, ns, "odom", ODOMETRY, type_hash(ODOMETRY))
    twists: queue.Queue = queue.Queue()
    sensors: queue.Queue = queue.Queue()
    with swarm_bus.open_session(swarm_bus.SessionOptions(mode="router", listen=[hub])) as ros, \
            swarm_bus.open_bus(swarm_bus.SessionOptions(mode="client", connect=[hub]), swarm_id, "robot/r0") as agent:
        ros.declare_subscriber(cmd_key, lambda s: twists.put((bytes(s.payload.to_bytes()),
                                                             bytes(s.attachment.to_bytes()) if s.attachment else b"")))
        agent.subscribe(keys.sensors(swarm_id, "r0"), lambda m, k: sensors.put(m), expect=Sensors)
        agent.declare_alive("robot", "r0")
        bridge = spawn("deploy.cli", "ros2-bridge", "--robot", "r0", "--swarm-id", swarm_id, "--namespace", ns,
                       "--metres-per-unit", "0.01", "--command-timeout", "0.5", "--zenoh-mode", "client", "--connect", hub,
                       name="bridge")
        alive = agent.alive_set()
        wait_until(lambda: "driver/r0" in alive or bridge.poll() is not None, 30, what="the bridge's token")
        assert bridge.poll() is None, spawn.log(bridge)
        # ROS 2's graph tools would see the node and its endpoints
        tokens = [str(r.ok.key_expr) for r in ros.liveliness().get("@ros2_lv/0/**", timeout=5) if r.ok]
        assert any("/NN/%/%robot1/alliance_bridge" in t for t in tokens), tokens
        assert any("/MP/%/%robot1/alliance_bridge/%robot1%cmd_vel/" in t for t in tokens), tokens
        assert any("/MS/%/%robot1/alliance_bridge/%robot1%odom/" in t for t in tokens), tokens

        # agent command -> Twist on the rmw_zenoh key, with rmw_zenoh's attachment
        agent.publish(keys.command(swarm_id, "r0"), Command(robot="r0", tick=0, speed=20.0, turn_rate=0.1))
        data, att = twists.get(timeout=10)
        t = deserialize(data, TWIST)
        assert t.linear.x == pytest.approx(2.0) and t.angular.z == pytest.approx(1.0)
        assert len(att) == 33 and int.from_bytes(att[:8], "little") == 1 and att[16] == 16
        # silence -> a zero Twist from the bridge's watchdog
        data, _ = twists.get(timeout=5)
        t = deserialize(data, TWIST)
        assert t.linear.x == 0.0 and t.angular.z == 0.0

        # ROS odometry -> the agent's sensors
        for i in range(3):
            ros.put(odom_key, serialize(pose_to_odometry([100.0 + i, 50.0, 0.5], time.time(), UNITS), ODOMETRY))
            time.sleep(0.05)
        got = [sensors.get(timeout=10) for _ in range(3)]
        assert [m.tick for m in got] == [0, 1, 2]
        assert got[2].pose == pytest.approx([102.0, 50.0, 0.5]) and got[0].robot == "r0"
