"""`swarm live`: a real WebSocket client speaking Foxglove's protocol connects to the
live view of a swarm (the test publishes truth, activity and an event as the world
and a robot would), subscribes and receives the messages."""

from __future__ import annotations

import asyncio
import io
import json
import struct
import threading

import pytest

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

import swarm_bus  # noqa: E402
from deploy._live import observed_fraction, scene_spheres  # noqa: E402
from swarm_bus import Activity, Event, Truth, keys  # noqa: E402
from tests.helpers import free_port  # noqa: E402

pytestmark = pytest.mark.integration


def truth(tick: int) -> Truth:
    return Truth(tick=tick, time=tick * 0.1, robot_ids=["r0", "r1"], poses=[[100.0, 0.0, 0.0], [0.0, 200.0, 1.0]],
                 alive=[True, False], targets=[[1.0, 1.0], [2000.0, 0.0]], observing=[[0], [1]])


def test_the_pure_parts():
    t = truth(0)
    assert observed_fraction(t) == 0.5  # r1 is dead: its target does not count
    spheres = scene_spheres(t, 0.001)
    assert [s[0] for s in spheres] == ["robot/r0", "robot/r1", "target/0", "target/1"]
    assert spheres[0][1:3] == (0.1, 0.0) and spheres[1][3][3] < 1.0  # metres; the dead robot faded


async def client(url: str, topics: set[str], got: dict, publish_more: threading.Event) -> None:
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=20) as ws:
        channels: dict[int, str] = {}
        subs: dict[int, str] = {}
        deadline = asyncio.get_running_loop().time() + 40
        while asyncio.get_running_loop().time() < deadline and not topics <= set(got):
            frame = await asyncio.wait_for(ws.recv(), timeout=40)
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg.get("op") == "advertise":
                    new = []
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch["topic"]
                        if ch["topic"] in topics:
                            sub_id = len(subs) + 1
                            subs[sub_id] = ch["topic"]
                            new.append({"id": sub_id, "channelId": ch["id"]})
                    if new:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                        publish_more.set()
            elif frame[0] == 0x01:  # message data: op, subscription id, log time, payload
                sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
                got.setdefault(subs[sub_id], []).append(frame[13:])


def test_a_websocket_client_subscribes_and_receives(spawn, port, swarm_id):
    hub = f"tcp/127.0.0.1:{port}"
    ws_port = free_port()
    with swarm_bus.open_bus(swarm_bus.SessionOptions(mode="router", listen=[hub]), swarm_id, "world") as bus:
        live = spawn("deploy.cli", "live", "--swarm-id", swarm_id, "--port", str(ws_port), "--zenoh-mode", "client",
                     "--connect", hub, name="live")
        subscribed = threading.Event()
        stop = threading.Event()

        # each message under the name of the process whose key it goes on: the view refuses others
        robot = swarm_bus.Bus(bus.session, swarm_id, "robot/r0")
        monitor = swarm_bus.Bus(bus.session, swarm_id, "monitor")

        def world() -> None:  # keeps publishing until the client has what it wants
            tick = 0
            while not stop.is_set():
                bus.publish(keys.truth(swarm_id), truth(tick))
                robot.publish(keys.activity(swarm_id, "r0"), Activity(robot="r0", tick=tick, time=tick * 0.1,
                                                                       motivation={"track": 0.5}))
                monitor.publish(keys.event(swarm_id, "monitor"), Event(source="monitor", name="fault_accepted",
                                                                        tick=tick, fields={"fault": {"kind": "kill"}}))
                tick += 1
                stop.wait(0.1)

        thread = threading.Thread(target=world, daemon=True)
        thread.start()
        got: dict = {}
        topics = {"/scene", "/observed_fraction", "/motivation", "/faults"}
        try:
            for _ in range(100):  # the server is up once its port accepts
                try:
                    asyncio.run(client(f"ws://127.0.0.1:{ws_port}", topics, got, subscribed))
                    break
                except (OSError, asyncio.TimeoutError):
                    assert live.poll() is None, spawn.log(live)
                    stop.wait(0.2)
        finally:
            stop.set()
            thread.join(5)
        assert topics <= set(got), (sorted(got), spawn.log(live)[-2000:])
        frac = json.loads(got["/observed_fraction"][0])
        assert frac["fraction"] == 0.5 and frac["robots_alive"] == 1
        assert json.loads(got["/motivation"][0])["motivation"] == {"track": 0.5}
        assert json.loads(got["/faults"][0])["name"] == "fault_accepted"
        assert len(got["/scene"][0]) > 50  # a SceneUpdate (protobuf) with four spheres and the rim


@pytest.mark.slow
def test_a_realtime_run_served_live_then_recorded(tmp_path):
    """`swarm up --live PORT`: the launcher starts the live view beside the run and a client
    sees the run's observed fraction while it runs; the run still ends cleanly. Then the
    recording of that same run: `swarm trace --mcap` (every kind a channel, the trace's
    counts) and `swarm plot` (the plots from the trace alone, with the report's A)."""
    import subprocess
    import sys
    from collections import Counter

    from mcap.reader import make_reader

    from monitor._record import scan
    from monitor._replot import observer_from_run, plot_main
    from monitor._trace import trace_main
    from tests.helpers import REPO, kill_tree

    ws_port = free_port()
    out = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "deploy.cli", "up", "cmommt-paper", "--scale", "r=2", "--ticks", "80",
                          "--time-mode", "realtime", "--live", str(ws_port), "--out", str(out), "--no-progress"],
                         cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    got: dict = {}
    try:
        for _ in range(150):
            try:
                asyncio.run(client(f"ws://127.0.0.1:{ws_port}", {"/observed_fraction", "/scene"}, got,
                                   threading.Event()))
                break
            except (OSError, asyncio.TimeoutError, websockets.exceptions.InvalidStatus):
                assert p.poll() is None, p.stdout.read().decode(errors="replace")[-3000:]
                threading.Event().wait(0.2)
        text, _ = p.communicate(timeout=120)
        text = text.decode(errors="replace")
    finally:
        kill_tree(p)
    assert {"/observed_fraction", "/scene"} <= set(got), text[-3000:]
    frac = json.loads(got["/observed_fraction"][0])
    assert 0.0 <= frac["fraction"] <= 1.0 and frac["tick"] >= 0
    assert p.returncode == 0 and "live view" in text, text[-3000:]

    # the recording of the same run, as MCAP
    assert trace_main([str(out), "--mcap", str(tmp_path / "run.mcap")], out=io.StringIO()) == 0
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        topics = {c.topic for c in reader.get_summary().channels.values()}
        counts = Counter(ch.topic[1:] for _, ch, _ in reader.iter_messages())
    want = Counter(r["rec"] for r in scan(out / "trace.rec").records)
    live = {t: counts.pop(t) for t in ("scene", "observed_fraction", "motivation")}  # the live view's topics
    assert {"/truth", "/activity", "/event"} <= topics and counts == want and want["truth"] >= 70
    assert live["scene"] == live["observed_fraction"] == want["truth"] and live["motivation"] == want["activity"]
    # and the plots again from the trace alone, with the score the monitor reported
    report = json.loads((out / "report.json").read_text())
    assert observer_from_run(out).cmommt.A == pytest.approx(report["cmommt"]["A"])
    assert plot_main([str(out), "--out", str(tmp_path / "again")]) == 0
    assert sorted(x.name for x in (tmp_path / "again" / "plots").iterdir()) == \
        ["motivation.png", "observed_fraction.png", "trajectories.png"]
