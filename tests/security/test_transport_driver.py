"""A real robot's driver and a ROS 2 bridge at a secured hub: each gets exactly its own keys.

`driver-<id>` (docs/porting.md) may put its own body's sensors and hold alive/driver/<id>;
`ros2-<id>` (`swarm credentials --ros2-bridge ID:NS`) may in addition put and read exactly
its own rmw_zenoh keys, which lie outside swarm/<sid>/** and are denied to everyone else.
Real processes (tests/security/attacker.py, `swarm ros2-bridge`) over real Zenoh; the hub is
a router configured as `swarm up`'s, whose own session stands in for the agent and the ROS
robot (a router's own session is local: its puts pass unfiltered)."""

from __future__ import annotations

import queue
import threading
import time

import pytest

import swarm_bus
from swarm_bus import Command, SessionOptions, Sensors, keys, open_session, security
from tests.helpers import wait_until
from tests.security.test_transport_refusal import ROBOTS, client, run_attacker, secured  # noqa: F401 (fixture)

SID = "s1"


# --- the grants as data ---------------------------------------------------------------------
def grant(principal: str, extra=()) -> security.Grant:
    return next(g for g in [*security.grants(SID, ROBOTS), *extra] if g.principal == principal)


def test_a_driver_may_put_only_its_own_bodys_sensors_and_token():
    g = grant("driver-r1")
    # its sensors (a whole robot) or its pose (an external body among simulated ones), nothing else
    assert g.puts == (keys.sensors(SID, "r1"), keys.body_pose(SID, "r1"))
    assert g.tokens == (keys.liveliness(SID, "driver", "r1"),)
    assert security.principal_for("driver/r1") == "driver-r1"
    assert {"driver-r0", "driver-r1", "driver-r2"} <= set(security.principals(ROBOTS))
    # nobody else holds a driver's token; the world keeps every body's sensors (simulated bodies)
    for o in security.grants(SID, ROBOTS):
        if o.principal != "driver-r1":
            assert keys.liveliness(SID, "driver", "r1") not in o.tokens
    assert keys.all_sensors(SID) in grant("world").puts


def test_a_bridge_grant_is_its_own_ros_keys_and_what_a_driver_may():
    pytest.importorskip("rosbags")
    from deploy import _rmw_keys as rmw
    from deploy._ros2 import ODOMETRY, TWIST, type_hash
    from deploy._ros2_bridge import bridge_grant

    g = bridge_grant(SID, "r1", "/robot1")
    cmd = rmw.topic_key(0, "/robot1", "cmd_vel", TWIST, type_hash(TWIST))
    odom = rmw.topic_key(0, "/robot1", "odom", ODOMETRY, type_hash(ODOMETRY))
    assert g.principal == "ros2-r1" and g.puts == (keys.sensors(SID, "r1"), cmd)
    assert odom in g.reads and cmd not in g.reads
    assert g.tokens[0] == keys.liveliness(SID, "driver", "r1")
    assert all(t.startswith("@ros2_lv/0/*/0/*/") and "%robot1" in t for t in g.tokens[1:])
    mirror = bridge_grant(SID, "r1", "/robot1", "mirror")
    assert keys.sensors(SID, "r1") not in mirror.puts and odom in mirror.puts and not mirror.reads
    acl = security.access_control(SID, ROBOTS, "usernames", extra=[g])
    rules = {r["id"]: r for r in acl["rules"]}
    assert rules["receive-ros2-r1"]["key_exprs"] == list(g.reads) and rules["receive-ros2-r1"]["flows"] == ["egress"]
    # subscriptions to its own cmd_vel must reach it (a session puts only where it knows a subscriber)
    assert rules["read-ros2-r1"]["key_exprs"] == [*g.reads, cmd]
    with pytest.raises(ValueError, match="already one of the swarm's own"):
        security.access_control(SID, ROBOTS, "usernames", extra=[security.Grant("driver-r1", (), ())])


def test_credentials_cli_writes_a_bridge_credential_and_refuses_a_bad_spec(tmp_path, capsys):
    pytest.importorskip("rosbags")
    import json

    from deploy.cli import main

    out = tmp_path / "c"
    assert main(["credentials", "cmommt-paper", "--scale", "r=2", "--swarm-id", SID, "--out", str(out), "--no-tls",
                 "--ros2-bridge", "r1:/robot1"]) == 0
    assert (out / "ros2-r1.password").is_file() and (out / "driver-r0.password").is_file()
    acl = json.loads((out / "acl.json").read_text())
    assert any(s.get("usernames") == ["ros2-r1"] for s in acl["subjects"])
    for bad in ("r9:/robot9", "r1", "r1:/robot1:boss"):
        assert main(["credentials", "cmommt-paper", "--scale", "r=2", "--swarm-id", SID, "--out", str(tmp_path / "d"),
                     "--ros2-bridge", bad]) == 2
        assert "--ros2-bridge" in capsys.readouterr().err


# --- a driver at a secured hub (real processes) ---------------------------------------------------
@pytest.mark.integration
def test_a_driver_gets_only_its_sensors_and_token_through(secured):
    hub, creds, ep = secured
    first, last = run_attacker(client(ep) + creds.session_flags("driver-r0"), hub.sid, "--as", "r0",
                               *[f"--attack={a}" for a in ("own_sensors", "sensors", "command", "activity", "truth",
                                                           "clock_end", "kill", "fault")],
                               "--token", keys.liveliness(hub.sid, "driver", "r0"),
                               "--token", keys.liveliness(hub.sid, "driver", "r1"),
                               "--token", keys.liveliness(hub.sid, "world"))
    assert first["connected"] is True and last["sent"] > 50
    wait_until(lambda: "robot/r0/sensors" in hub.keys_seen("world"), 5, what="the driver's own sensors")
    time.sleep(0.3)
    for who in ("hub", "world"):
        assert hub.keys_seen(who) == {"robot/r0/sensors", "alive/driver/r0"}, who


@pytest.mark.integration
def test_ablation_a_robots_agent_credential_cannot_put_its_bodys_sensors(secured):
    """The same attack under the agent's credential: the sensors grant is the driver's alone."""
    hub, creds, ep = secured
    first, _ = run_attacker(client(ep) + creds.session_flags("robot-r0"), hub.sid, "--as", "r0",
                            "--attack=own_sensors", "--attack=own_activity",
                            "--token", keys.liveliness(hub.sid, "driver", "r0"))
    assert first["connected"] is True
    wait_until(lambda: "robot/r0/activity" in hub.keys_seen("world"), 5, what="the agent's own activity")
    time.sleep(0.3)
    assert hub.keys_seen("world") == {"robot/r0/activity"}


# --- a ros2 bridge at a secured hub (real processes) -----------------------------------------------
class RosHub:
    """A router session with the swarm's ACL (principal `supervisor`, unfiltered: it is the
    agent and the ROS robot here) recording every key that reaches it, ROS keys included."""

    def __init__(self, ep: str, creds, ros_keys=()):
        opts = security.with_identity(SessionOptions(mode="router", listen=[ep]), creds, "supervisor", router=True)
        self._ctx = open_session(opts)
        self.s = self._ctx.__enter__()
        self.lock = threading.Lock()
        self.keys: set[str] = set()
        self.samples: queue.Queue = queue.Queue()

        def on(sample):
            k = str(sample.key_expr)
            with self.lock:
                self.keys.add(k)
            self.samples.put((k, bytes(sample.payload.to_bytes())))
        # `**` does not match a verbatim chunk such as rmw_zenoh's "@ros2_lv": that needs its own
        self.subs = [self.s.declare_subscriber("**", on), self.s.liveliness().declare_subscriber("**", on),
                     self.s.liveliness().declare_subscriber("@ros2_lv/**", on)]
        # The exact subscriptions the real peers declare (a ROS robot's to its cmd_vel, the agent's
        # to its sensors): a session puts only where it has heard of a subscriber, and whether
        # the router passes on a `**` subscription through the ACL is not what is tested here
        self.subs += [self.s.declare_subscriber(k, on) for k in ros_keys]

    def seen(self) -> set[str]:
        with self.lock:
            return set(self.keys)

    def close(self):
        for s in self.subs:
            s.undeclare()
        self._ctx.__exit__(None, None, None)


@pytest.fixture
def ros_secured(tmp_path, port, swarm_id):
    pytest.importorskip("rosbags")
    from deploy._ros2_bridge import bridge_grant

    creds = security.make_credentials(tmp_path / "credentials", swarm_id, ROBOTS, tls=False,
                                      extra=[bridge_grant(swarm_id, "r0", "/robot1")])
    ep = f"tcp/127.0.0.1:{port}"
    from deploy import _rmw_keys as rmw
    from deploy._ros2 import TWIST, type_hash

    hub = RosHub(ep, creds, [rmw.topic_key(0, "/robot1", "cmd_vel", TWIST, type_hash(TWIST)),
                             keys.sensors(swarm_id, "r0")])
    try:
        yield hub, creds, ep, swarm_id
    finally:
        hub.close()


def _bridge(spawn, ep, sid, flags):
    return spawn("deploy.cli", "ros2-bridge", "--robot", "r0", "--swarm-id", sid, "--namespace", "/robot1",
                 "--metres-per-unit", "0.01", "--command-timeout", "30", "--mode", "client", "--connect", ep, *flags,
                 name="bridge")


def _live_bridge(hub: RosHub, spawn, ep, sid, flags):
    """A bridge started with `flags`, once its driver token is on the hub."""
    bridge = _bridge(spawn, ep, sid, flags)
    wait_until(lambda: f"swarm/{sid}/alive/driver/r0" in hub.seen() or bridge.poll() is not None, 30,
               what="the bridge's driver token")
    assert bridge.poll() is None, spawn.log(bridge)
    return bridge


def _round_trip(hub: RosHub, sid: str, bridge, spawn, timeout: float) -> tuple[bool, bool]:
    """The hub as agent and ROS robot: a command in, is a Twist out on cmd_vel? An odometry
    message in, are sensors out? Returns (twist seen, sensors seen) within `timeout`."""
    from deploy import _rmw_keys as rmw
    from deploy._ros2 import ODOMETRY, TWIST, Units, pose_to_odometry, serialize, type_hash

    cmd_key = rmw.topic_key(0, "/robot1", "cmd_vel", TWIST, type_hash(TWIST))
    odom_key = rmw.topic_key(0, "/robot1", "odom", ODOMETRY, type_hash(ODOMETRY))
    token = hub.s.liveliness().declare_token(keys.liveliness(sid, "robot", "r0"))  # the agent is there
    try:
        deadline = time.monotonic() + timeout
        twist = sensors = False
        seq = 0
        while time.monotonic() < deadline and not (twist and sensors) and bridge.poll() is None:
            seq += 1
            hub.s.put(keys.command(sid, "r0"), swarm_bus.encode(Command(robot="r0", tick=seq, speed=20.0), src="robot/r0",
                                                                 seq=seq))
            hub.s.put(odom_key, serialize(pose_to_odometry([100.0, 50.0, 0.5], time.time(), Units(0.01, 0.1)), ODOMETRY))
            time.sleep(0.1)
            seen = hub.seen()
            twist, sensors = cmd_key in seen, keys.sensors(sid, "r0") in seen
        return twist, sensors
    finally:
        token.undeclare()


@pytest.mark.integration
def test_a_ros2_bridge_with_its_credential_carries_both_ways_through_the_acl(ros_secured, spawn):
    hub, creds, ep, sid = ros_secured
    bridge = _live_bridge(hub, spawn, ep, sid, creds.session_flags("ros2-r0"))
    twist, sensors = _round_trip(hub, sid, bridge, spawn, 20)
    assert twist and sensors, (twist, sensors, spawn.log(bridge))
    ros_tokens = {k for k in hub.seen() if k.startswith("@ros2_lv/")}
    assert any("/NN/%/%robot1/alliance_bridge" in k for k in ros_tokens)
    assert sum("/alliance_bridge/%robot1%" in k for k in ros_tokens) == 4  # cmd_vel, odom and the two scans
    got = [d for k, d in list(hub.samples.queue) if k == keys.sensors(sid, "r0")]
    assert isinstance(swarm_bus.decode(got[0]), Sensors)


@pytest.mark.integration
def test_ablation_the_bridge_under_a_driver_credential_reaches_no_ros_key(ros_secured, spawn):
    """The same bridge with `driver-r0`'s credential (no ROS grant): its swarm side passes (its
    token), but no Twist reaches the ROS side and no odometry reaches it, so no sensors."""
    hub, creds, ep, sid = ros_secured
    bridge = _live_bridge(hub, spawn, ep, sid, creds.session_flags("driver-r0"))
    twist, sensors = _round_trip(hub, sid, bridge, spawn, 3)
    assert (twist, sensors) == (False, False)
    assert not {k for k in hub.seen() if k.startswith("@ros2_lv/")}


@pytest.mark.integration
def test_a_bridge_credential_gets_nothing_but_its_own_keys_through(ros_secured):
    from deploy import _rmw_keys as rmw
    from deploy._ros2 import ODOMETRY, TWIST, type_hash

    hub, creds, ep, sid = ros_secured
    own = rmw.topic_key(0, "/robot1", "cmd_vel", TWIST, type_hash(TWIST))
    foreign = [rmw.topic_key(0, "/robot2", "cmd_vel", TWIST, type_hash(TWIST)),  # another robot's base
               rmw.topic_key(1, "/robot1", "cmd_vel", TWIST, type_hash(TWIST)),  # another ROS domain
               rmw.topic_key(0, "/robot1", "odom", ODOMETRY, type_hash(ODOMETRY)),  # a topic it only reads
               "0/robot1/cmd_vel/anything", "elsewhere/key"]
    tokens = [rmw.liveliness_key(0, "ab12", 0, 7, "NN", "/robot1", "other_node"),
              rmw.liveliness_key(0, "ab12", 0, 8, "MP", "/robot2", "alliance_bridge", topic="cmd_vel", ros_type=TWIST,
                                 type_hash=type_hash(TWIST)),
              keys.liveliness(sid, "driver", "r1")]
    mine = rmw.liveliness_key(0, "ab12", 0, 1, "MP", "/robot1", "alliance_bridge", topic="cmd_vel", ros_type=TWIST,
                              type_hash=type_hash(TWIST), qos=rmw.qos_key(depth=10))
    flags = [f"--put={k}" for k in (own, *foreign)] + [f"--token={k}" for k in (*tokens, mine)]
    first, _ = run_attacker(client(ep) + creds.session_flags("ros2-r0"), sid, "--as", "r0", "--attack=sensors",
                            "--attack=truth", "--attack=command", "--attack=own_sensors", *flags)
    assert first["connected"] is True
    wait_until(lambda: own in hub.seen(), 5, what="the bridge's own cmd_vel")
    time.sleep(0.3)
    assert hub.seen() == {own, mine, keys.sensors(sid, "r0")}
