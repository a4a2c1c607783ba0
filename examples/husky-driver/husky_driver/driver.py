"""husky-driver: the driver contract of alliance-swarm's docs/porting.md, kept by a Husky in PyBullet.

    husky-driver --robot r0 --swarm-id S --zenoh-mode client --connect tcp/ROUTER:7447

Every tick (1 / --rate s of wall time) it steps the physics by one tick toward the twist
the agent's last command asks for, then publishes `robot/<id>/sensors` with the pose.
The body is told to stop (and ramps down at the Husky's deceleration) when the last
command is older than --command-timeout, and while the agent's liveliness token
`alive/robot/<id>` is absent. It holds `alive/driver/<id>` while it runs. Its sensing is
its odometry only: no target or teammate detector, so `targets` and `robots` are empty.

--ignore-stop (for the tests only): it keeps obeying the last command when the agent's
token goes, as a driver that forgot that rule would; only its command timeout stops it.

Exit code: 0 on SIGTERM or Ctrl-C, 1 when the bus cannot be reached, 2 on bad arguments
or without pybullet.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time

import swarm_bus
from swarm_bus import BodyPose, Command, Sensors, keys

from ._drive import Units, command_to_twist, from_arena_pose, to_arena_pose

PROG = "husky-driver"


def parse_start(text: str) -> tuple[float, float, float]:
    try:
        x, y, heading = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--start {text!r}: expected X,Y,HEADING (arena units, radians)") from None
    return x, y, heading


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="A robot driver for alliance-swarm: a Clearpath Husky "
                                "simulated by PyBullet, commanded by the robot's agent over Zenoh.")
    p.add_argument("--robot", required=True, help="the robot id this body is")
    p.add_argument("--swarm-id", default="default", help="swarm id (keys live under swarm/<id>/; default: default)")
    p.add_argument("--rate", type=float, default=10.0, help="sensors per second, the tick of the agent's "
                   "per-tick commands (default 10)")
    p.add_argument("--metres-per-unit", type=float, default=0.001, help="the arena unit in metres (default 0.001: "
                   "1 unit = 1 mm)")
    p.add_argument("--start", default="0,0,0", help="start pose X,Y,HEADING in arena units and radians, in the "
                   "swarm's world frame (default 0,0,0)")
    p.add_argument("--pose", choices=("odometry", "tracked"), default="odometry",
                   help="odometry: dead reckoning from the wheels (default); tracked: where the body really "
                   "is, as a motion-capture system would report it")
    p.add_argument("--sensing-range", type=float, default=1000.0, help="reported sensing_range, arena units "
                   "(default 1000; it has no detector)")
    p.add_argument("--command-timeout", type=float, default=0.5, help="seconds without a command after "
                   "which the body stops (default 0.5)")
    p.add_argument("--external-body", action="store_true",
                   help="a body among simulated ones: publish its pose (BodyPose, robot/<id>/body) to the world, "
                        "which places it and senses for its agent, instead of sensors to the agent")
    p.add_argument("--ignore-stop", action="store_true", help="for tests: do not stop when the agent's token goes")
    swarm_bus.add_session_arguments(p)
    return p


class Inbox:
    """What the Zenoh threads tell the physics loop: the last command and whether an agent is there."""

    def __init__(self, robot: str, ignore_agent: bool = False):
        self.robot, self.ignore_agent = robot, ignore_agent
        self.lock = threading.Lock()
        self.command = (0.0, 0.0)
        self.command_at = -float("inf")
        self.agent = False
        self.commands = 0

    def on_command(self, msg: Command, key: str) -> None:
        with self.lock:
            # a command that overtook its agent's token loss, or came before its token: no agent, no orders
            if not (self.agent or self.ignore_agent):
                return
            self.command = (msg.speed, msg.turn_rate)
            self.command_at = time.monotonic()
            self.commands += 1

    def on_alive(self, name: str, alive: bool) -> None:
        if name == f"robot/{self.robot}":
            with self.lock:
                self.agent = alive
                if not (alive or self.ignore_agent):
                    self.command = (0.0, 0.0)  # a new incarnation starts from standing, not from the old's last order

    def wanted(self, now: float, timeout: float) -> tuple[float, float]:
        """The command the body should follow now, in arena units per tick."""
        with self.lock:
            if now - self.command_at <= timeout and (self.agent or self.ignore_agent):
                return self.command
            return 0.0, 0.0


def run(args, units: Units, start: tuple[float, float, float], stop: threading.Event) -> int:
    from ._body import Husky

    husky = Husky(from_arena_pose(start, units), args.pose, tick=units.seconds_per_tick)
    inbox = Inbox(args.robot, args.ignore_stop)
    period = units.seconds_per_tick
    ticks = late = 0
    physics_seconds = 0.0
    try:
        with swarm_bus.open_bus(swarm_bus.options_from_args(args), args.swarm_id, f"driver/{args.robot}") as bus:
            bus.subscribe(keys.command(args.swarm_id, args.robot), inbox.on_command, expect=Command)
            bus.watch_alive(inbox.on_alive, "robot")
            bus.declare_alive("driver", args.robot)
            # an external body among simulated ones reports its pose to the world, which senses for it
            out_key = (keys.body_pose if args.external_body else keys.sensors)(args.swarm_id, args.robot)
            print(f"{PROG}: robot {args.robot} on swarm {args.swarm_id!r}: a Husky in PyBullet at {args.rate:g} Hz "
                  f"({round(period / husky.dt)} physics steps a tick), 1 unit = {units.metres_per_unit:g} m, "
                  f"pose: {args.pose}", file=sys.stderr, flush=True)
            t0 = due = time.monotonic()
            while not stop.is_set():
                speed, turn = inbox.wanted(time.monotonic(), args.command_timeout)
                began = time.monotonic()
                husky.advance(command_to_twist(speed, turn, units), period)
                physics_seconds += time.monotonic() - began
                pose = to_arena_pose(husky.pose(), units)
                if args.external_body:
                    bus.publish(out_key, BodyPose(robot=args.robot, tick=ticks, pose=pose))
                else:
                    bus.publish(out_key, Sensors(robot=args.robot, tick=ticks, time=time.monotonic() - t0, pose=pose,
                                                 sensing_range=args.sensing_range))
                ticks += 1
                due += period
                if due < time.monotonic() - period:
                    late += 1
                    due = time.monotonic()  # a stall is not made up by a burst of ticks
                stop.wait(max(0.0, due - time.monotonic()))
    finally:
        husky.close()
        rate = husky.steps / physics_seconds if physics_seconds > 0 else 0.0
        print(f"{PROG}: stopping after {ticks} ticks ({late} late), {inbox.commands} commands, "
              f"{husky.odometry.distance:.2f} m driven; physics {rate:.0f} steps/s ({rate * husky.dt:.0f}x real time)",
              file=sys.stderr, flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        keys.check_chunk(args.robot, "robot id")
        keys.check_chunk(args.swarm_id, "swarm id")
        units = Units(args.metres_per_unit, 1.0 / args.rate if args.rate > 0 else -1.0)
        start = parse_start(args.start)
        if not args.command_timeout > 0:
            raise ValueError("--command-timeout must be above 0")
        swarm_bus.options_from_args(args)
    except ValueError as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    from ._body import SimulatorMissing, import_pybullet

    try:
        import_pybullet()
    except SimulatorMissing as e:
        print(f"{PROG}: {e}", file=sys.stderr)
        return 2
    import zenoh

    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        return run(args, units, start, stop)
    except zenoh.ZError as e:
        where = " ".join(args.connect or []) or "the default endpoints"
        print(f"{PROG}: cannot reach the bus at {where}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
