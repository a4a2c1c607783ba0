"""`swarm check-driver --robot ID`: play the robot's agent against a live driver and
say, check by check, whether the driver meets the contract of docs/porting.md.

The shell of deploy/_driver_checks.py: it opens a session as the agent would
(name `robot/<id>`, its liveliness token, one command per sensors message),
runs the script of phases described there, records every sensors message with
its arrival time, then hands the record to the pure checks. Sensors are read
from a raw subscriber rather than through Bus.subscribe, because the bus drops
an invalid message silently; here each rejection and its reason is the point.

Sensors are heard on an observer session of their own (no token, nothing published),
so the robot is still watched after the agent's session closes (``agent-gone``).

Exit code: 0 every check passed, 1 a check failed (each failed one is named on
stderr), no sensors came, or the bus could not be reached (one line saying so), 2 bad
arguments.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import queue
import sys
import time
from typing import Callable

import zenoh

import swarm_bus
from swarm_bus import Command, InvalidMessage, Sensors, keys

from ._driver_checks import Limits, Observation, Sample, evaluate, report

RESTART_SEQ_BASE = 1 << 32  # the agent's second incarnation numbers its messages above the first's


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", required=True, help="the robot id whose driver is checked")
    p.add_argument("--swarm-id", default="default", help="swarm id (keys live under swarm/<id>/; default: default)")
    p.add_argument("--duration", type=float, default=3.0, help="seconds of watching before the scripted test (default 3)")
    p.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the first sensors message (default 30)")
    p.add_argument("--rate", type=float, default=Limits.rate_hz, help="the driver's declared sensor rate in Hz (default 10)")
    p.add_argument("--rate-tolerance", type=float, default=Limits.rate_tolerance, help="allowed relative error of the rate")
    p.add_argument("--jitter-tolerance", type=float, default=Limits.jitter_tolerance,
                   help="allowed p90 |interval - mean| / mean interval")
    p.add_argument("--max-latency", type=float, default=Limits.max_latency, help="seconds from a command to a sensed effect")
    p.add_argument("--stop-timeout", type=float, default=Limits.stop_timeout, help="seconds from a stop command to still")
    p.add_argument("--command-timeout", type=float, default=Limits.command_timeout,
                   help="seconds without commands after which the driver must have stopped")
    p.add_argument("--restart-timeout", type=float, default=Limits.restart_timeout,
                   help="seconds from the agent's new liveliness token to sensors again")
    p.add_argument("--speed", type=float, default=10.0, help="test speed, distance per tick (keep it small on hardware)")
    p.add_argument("--turn-rate", type=float, default=0.1, help="test turn rate, radians per tick")
    p.add_argument("--position-noise", type=float, default=Limits.position_noise,
                   help="odometry change that still counts as standing still, distance units")
    p.add_argument("--heading-noise", type=float, default=Limits.heading_noise, help="the same for the heading, radians")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    swarm_bus.add_session_arguments(p)


def limits_from_args(args) -> Limits:
    return Limits(rate_hz=args.rate, rate_tolerance=args.rate_tolerance, jitter_tolerance=args.jitter_tolerance,
                  max_latency=args.max_latency, stop_timeout=args.stop_timeout, command_timeout=args.command_timeout,
                  restart_timeout=args.restart_timeout, position_noise=args.position_noise,
                  heading_noise=args.heading_noise, speed=abs(args.speed))


class NoSensors(Exception):
    """Nothing to check: no sensors message came within --wait."""


def to_sample(t: float, phase: str, payload: bytes) -> Sample:
    try:
        m = swarm_bus.decode(payload, Sensors)
    except InvalidMessage as e:
        return Sample(t, phase, error=e.reason)
    return Sample(t, phase, robot=m.robot, tick=m.tick, pose=(m.pose[0], m.pose[1], m.pose[2]))


class AgentStandIn:
    """One incarnation of the agent: a session, its token, its commands."""

    def __init__(self, options, sid: str, robot: str, seq_base: int, on_token: Callable[[str, bool], None] | None):
        self.sid, self.robot = sid, robot
        self._stack = contextlib.ExitStack()
        session = self._stack.enter_context(swarm_bus.open_session(options))
        self.bus = swarm_bus.Bus(session, sid, keys.process_name("robot", robot), seq_base=seq_base)
        self._stack.callback(self.bus.close)
        if on_token is not None:
            self.bus.watch_alive(on_token)
        self.bus.declare_alive("robot", robot)
        self.key = keys.command(sid, robot)

    def command(self, tick: int, speed: float, turn: float) -> None:
        self.bus.publish(self.key, Command(robot=self.robot, tick=max(0, tick), speed=speed, turn_rate=turn))

    def close(self) -> None:
        self._stack.close()


class SensorsObserver:
    """A session that only listens to the robot's sensors: it outlives each agent incarnation."""

    def __init__(self, options, sid: str, robot: str, arrivals: queue.Queue):
        self._stack = contextlib.ExitStack()
        session = self._stack.enter_context(swarm_bus.open_session(options))

        def on_sensors(sample) -> None:  # microseconds: stamp and hand over (ZENOH_NOTES)
            arrivals.put((time.monotonic(), bytes(sample.payload.to_bytes())))

        self._stack.callback(session.declare_subscriber(keys.sensors(sid, robot), on_sensors).undeclare)

    def close(self) -> None:
        self._stack.close()


class Script:
    def __init__(self, args, limits: Limits):
        self.args, self.limits = args, limits
        self.options = swarm_bus.options_from_args(args)
        self.obs = Observation(robot=args.robot)
        self.arrivals: queue.Queue = queue.Queue()
        self.phase = "listen"
        self.last_tick = 0

    def on_token(self, name: str, alive: bool) -> None:
        if name == "world" or name == f"driver/{self.args.robot}":
            self.obs.tokens.append((time.monotonic(), name, alive))

    def run_phase(self, agent: AgentStandIn | None, phase: str, seconds: float, mode: str,
                  until: Callable[[], bool] | None = None) -> None:
        """Answer every sensors message for `seconds` as `mode` says (stop, move, or
        none = send nothing); `until` ends the phase early."""
        self.phase = phase
        self.obs.phase_starts[phase] = start = time.monotonic()
        speed, turn = (self.args.speed, self.args.turn_rate) if mode == "move" else (0.0, 0.0)
        if agent is not None and mode != "none":
            # the first command goes out at once: latency counts from the phase's start
            agent.command(self.last_tick, speed, turn)
            self.obs.last_command[phase] = time.monotonic()
        while True:
            left = start + seconds - time.monotonic()
            if left <= 0 or (until is not None and until()):
                return
            try:
                t, payload = self.arrivals.get(timeout=min(left, 0.05))
            except queue.Empty:
                continue
            s = to_sample(t, phase, payload)
            self.obs.samples.append(s)
            if s.error is None:
                self.last_tick = s.tick
            if agent is not None and mode != "none":
                agent.command(self.last_tick, speed, turn)
                self.obs.last_command[phase] = time.monotonic()

    def run(self) -> dict:
        a, lim = self.args, self.limits
        move_time = max(1.0, lim.max_latency + 0.5)
        observer = SensorsObserver(self.options, a.swarm_id, a.robot, self.arrivals)
        agent = None
        try:
            agent = AgentStandIn(self.options, a.swarm_id, a.robot, 0, self.on_token)
            # the clock starts with the first sensors: a driver (or world) that is still starting up
            # when the check begins is not judged on its start-up
            self.run_phase(agent, "wait", a.wait, "stop", until=lambda: any(s.error is None for s in self.obs.samples))
            if not self.obs.samples:
                raise NoSensors(f"no sensors from {a.robot} on swarm {a.swarm_id!r} in {a.wait:g} s: is its driver "
                                "running, on this swarm id and router?")
            self.run_phase(agent, "listen", max(0.5, a.duration), "stop")
            self.run_phase(agent, "move", move_time, "move")
            self.run_phase(agent, "stop", max(1.0, lim.stop_timeout + 0.6), "stop")
            self.run_phase(agent, "move2", 0.6, "move")
            self.run_phase(agent, "silence", lim.command_timeout + 1.0, "none")
            self.run_phase(agent, "move3", 0.6, "move")
            agent.close()  # while the robot moves: its driver must stop on the token's loss
            agent = None
            self.run_phase(None, "gap", max(1.0, lim.stop_timeout + 0.6), "none")
            agent = AgentStandIn(self.options, a.swarm_id, a.robot, RESTART_SEQ_BASE, None)
            n = len(self.obs.samples)
            self.run_phase(agent, "restart", lim.restart_timeout, "stop",
                           until=lambda: any(s.error is None for s in self.obs.samples[n:]))
            self.run_phase(agent, "restart_move", move_time, "move")
            self.run_phase(agent, "end", 0.5, "stop")
        finally:
            self.obs.finished = time.monotonic()
            if agent is not None:
                agent.close()
            observer.close()
        results = evaluate(self.obs, lim)
        return report(self.obs, lim, results)


def format_report(rep: dict) -> str:
    lines = [f"check-driver robot {rep['robot']}: {rep['messages']['sensors']} sensors messages"]
    for c in rep["checks"]:
        lines.append(f"  {'PASS' if c['passed'] else 'FAIL'}  {c['name']:<10} {c['detail']}")
    lines.append("all checks passed" if rep["passed"] else f"failed: {', '.join(rep['failed'])}")
    return "\n".join(lines)


def _add_check_driver(sub) -> None:
    p = sub.add_parser("check-driver", description="Check a live robot driver against the driver contract "
                       "(docs/porting.md) by playing its agent through a short script.")
    add_arguments(p)
    p.set_defaults(func=check_driver_main)


VERBS = {"check-driver": _add_check_driver}


def check_driver_main(args) -> int:
    try:
        keys.check_chunk(args.robot, "robot id")
        keys.check_chunk(args.swarm_id, "swarm id")
        limits = limits_from_args(args)
        if args.duration <= 0 or args.rate <= 0:
            raise ValueError("--duration and --rate must be above 0")
        swarm_bus.options_from_args(args)
    except ValueError as e:
        print(f"swarm check-driver: {e}", file=sys.stderr)
        return 2
    try:
        rep = Script(args, limits).run()
    except NoSensors as e:
        print(f"swarm check-driver: {e}", file=sys.stderr)
        return 1
    except zenoh.ZError as e:
        where = " ".join(args.connect or []) or "the default endpoints"
        print(f"swarm check-driver: cannot reach the bus at {where}: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(rep, indent=2, sort_keys=True))
    else:
        print(format_report(rep))
    if not rep["passed"]:
        print(f"swarm check-driver: failed checks: {', '.join(rep['failed'])}", file=sys.stderr)
        return 1
    return 0
