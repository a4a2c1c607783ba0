"""A small robot driver for the check-driver tests: a unicycle body that publishes
sensors at a rate and follows commands, correct unless a flag breaks one part of
the contract.

python -m tests.porting.broken_driver --robot r0 --swarm-id S --connect tcp/... [flags]

--bad-schema      every 4th sensors message has a NaN in its pose
--slow            publishes at half the --rate
--jitter          periods alternate 0.3 and 1.7 x the period (the mean rate is right)
--ignore-stop     a command of speed 0 and turn 0 is ignored (the last moving command holds)
--no-silence-stop holds the last command forever when commands cease
--no-restart      publishes no more once the agent's token came back after a loss (it never serves a new incarnation)
--no-token        declares no liveliness token of its own
--ignore-agent-gone  keeps the last command when the agent's token goes (only its silence watchdog stops it)
--first-tick N    its tick counter starts at N (a driver that booted N ticks before another)
"""

from __future__ import annotations

import argparse
import math
import signal
import threading
import time

import msgspec

import swarm_bus
from swarm_bus import Command, Sensors, keys


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--robot", required=True)
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--rate", type=float, default=10.0)
    p.add_argument("--command-timeout", type=float, default=0.5)
    p.add_argument("--first-tick", type=int, default=0)
    for flag in ("--bad-schema", "--slow", "--jitter", "--ignore-stop", "--no-silence-stop", "--no-restart", "--no-token",
                 "--ignore-agent-gone"):
        p.add_argument(flag, action="store_true")
    swarm_bus.add_session_arguments(p)
    a = p.parse_args()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    lock = threading.Lock()
    state = {"cmd": (0.0, 0.0), "at": 0.0, "agent": False, "agent_lost": False}

    def on_command(msg: Command, key: str) -> None:
        with lock:
            state["at"] = time.monotonic()  # heard from the agent: the silence watchdog is fed either way
            if a.ignore_stop and msg.speed == 0 and msg.turn_rate == 0:
                return
            state["cmd"] = (msg.speed, msg.turn_rate)

    def on_alive(name: str, alive: bool) -> None:
        if name == f"robot/{a.robot}":
            with lock:
                state["agent"] = alive
                if not alive:
                    state["agent_lost"] = True
                    if not a.ignore_agent_gone:
                        state["cmd"] = (0.0, 0.0)  # no agent: stand still

    x, y, heading = 100.0, -50.0, 0.3
    period = 1.0 / a.rate * (2.0 if a.slow else 1.0)
    with swarm_bus.open_bus(swarm_bus.options_from_args(a), a.swarm_id, f"driver/{a.robot}") as bus:
        bus.subscribe(keys.command(a.swarm_id, a.robot), on_command, expect=Command)
        bus.watch_alive(on_alive, "robot")
        # kept referenced while it runs; the session's close undeclares it
        token = None if a.no_token else bus.session.liveliness().declare_token(
            f"{keys.prefix(a.swarm_id)}/alive/driver/{a.robot}")
        sensors_key = keys.sensors(a.swarm_id, a.robot)
        pub = bus.session.declare_publisher(sensors_key)
        tick, t0 = a.first_tick, time.monotonic()
        due = t0
        while not stop.is_set():
            with lock:
                speed, turn = state["cmd"]
                silent = time.monotonic() - state["at"] > a.command_timeout
                agent, lost = state["agent"], state["agent_lost"]
            if silent and not a.no_silence_stop:
                speed, turn = 0.0, 0.0
            heading = (heading + turn + math.pi) % (2 * math.pi) - math.pi
            x += speed * math.cos(heading)
            y += speed * math.sin(heading)
            # sensors go out with or without an agent (check-driver watches the robot stop when it goes)
            if not (lost and agent and a.no_restart):
                pose = [x, y, heading]
                if a.bad_schema and tick % 4 == 3:
                    pose = [x, float("nan"), heading]
                m = Sensors(robot=a.robot, tick=tick, time=time.monotonic() - t0, pose=[x, y, heading],
                            sensing_range=1000.0)
                raw = msgspec.to_builtins(m, enc_hook=lambda o: int(o))
                raw.update(v=swarm_bus.SCHEMA_VERSION, k="sensors", src=f"driver/{a.robot}", seq=tick + 1, pose=pose)
                pub.put(msgspec.msgpack.encode(raw))
            tick += 1
            step = period * ((0.3 if tick % 2 else 1.7) if a.jitter else 1.0)
            due += step
            stop.wait(max(0.0, due - time.monotonic()))
        del token


if __name__ == "__main__":
    main()
