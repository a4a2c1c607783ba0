"""A stand-in robot for the world tests: answers each Sensors with a Command.

python -m tests.world.standin_robot --id r0 --swarm-id S --connect tcp/... [--die-at TICK]
It publishes an Activity every 5 ticks (before its command, as a robot does)
and crashes (os._exit, no goodbye) on the sensors of --die-at. --delay S
sleeps S seconds before each command (a robot slower than the world's rate).
--drop-at TICK --drop-copies N ignores the first N sensors messages of that tick (as if
the bus lost them; the world resends to a robot that has not answered).
"""

import argparse
import os
import queue
import signal
import time

import swarm_bus
from swarm_bus import Activity, Command, Sensors, keys


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--id", required=True)
    p.add_argument("--swarm-id", required=True)
    p.add_argument("--die-at", type=int, default=-1)
    p.add_argument("--delay", type=float, default=0.0)
    p.add_argument("--drop-at", type=int, default=-1)
    p.add_argument("--drop-copies", type=int, default=0)
    swarm_bus.add_session_arguments(p)
    args = p.parse_args()
    inbox: queue.Queue = queue.Queue()
    stop = []
    # only a flag: a Queue.put in the handler can deadlock on the lock the interrupted get() holds
    signal.signal(signal.SIGTERM, lambda *a: stop.append(1))
    with swarm_bus.open_bus(swarm_bus.options_from_args(args), args.swarm_id, f"robot/{args.id}") as bus:
        bus.subscribe(keys.sensors(args.swarm_id, args.id), lambda m, k: inbox.put(m), expect=Sensors)
        bus.declare_alive("robot", args.id)
        while not stop:
            try:
                s = inbox.get(timeout=0.1)
            except queue.Empty:
                continue
            if s.tick == args.die_at:
                os._exit(3)
            if s.tick == args.drop_at and args.drop_copies > 0:
                args.drop_copies -= 1
                continue
            if s.tick % 5 == 0:
                bus.publish(keys.activity(args.swarm_id, args.id), Activity(robot=args.id, tick=s.tick, time=s.time))
            if args.delay > 0:
                time.sleep(args.delay)
            # steer by the readings only: toward the first sensed target, else circle
            speed, turn = 30.0, 0.2
            if s.box is not None:
                bus.publish(keys.command(args.swarm_id, args.id), Command(robot=args.id, tick=s.tick, box_action="push"))
                continue
            bus.publish(keys.command(args.swarm_id, args.id), Command(robot=args.id, tick=s.tick, speed=speed, turn_rate=turn))


if __name__ == "__main__":
    main()
