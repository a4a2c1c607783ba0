"""The world process: a thin shell that runs a World over the bus.

Follows docs/architecture.md, "Lockstep, tick by tick" and "Realtime". Zenoh
callbacks only record what arrived (under one condition variable) and wake the
main loop; every change to the world happens in the main thread at a tick
boundary, so a lockstep run depends only on what arrived, not on when.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import swarm_bus
from swarm_bus import BarrierAck, ClockMessage, Command, ScenarioError, WorldControl, keys

from ._world import World, make_world

log = logging.getLogger("world_service")


class WorldService:
    def __init__(self, bus, scenario: swarm_bus.Scenario, world: World, *, wall=time.monotonic):
        self.bus = bus
        self.scenario = scenario
        self.world = world
        self.wall = wall
        self.lockstep = scenario.mode == "lockstep"
        self.sid = bus.swarm_id
        self.cond = threading.Condition()  # RLock inside: a signal handler may take it on the main thread
        self.stop = threading.Event()
        self.robot_ids = set(world.possible_agents)
        # written by callbacks, read by the main loop, all under self.cond
        self.commands: dict[str, Command] = {}
        self.live: set[str] = set()
        self.live_events: list[tuple[str, bool]] = []
        self.monitor_alive = False
        self.acks: dict[int, BarrierAck] = {}
        self.controls: list[WorldControl] = []
        # main-loop state
        self.paused_robots: set[str] = set()
        self.run_paused = False
        self.deadline_misses: Counter[str] = Counter()
        self.late_commands: Counter[str] = Counter()
        self.foreign_commands = 0
        self.barrier_timeouts = 0
        self.faults_applied = 0
        self.control_errors = 0
        self.ticks_run = 0
        self.outcome = "not started"
        self.wall_seconds = 0.0

    # --- callbacks (Zenoh threads: record and wake, nothing more) ----------
    def _on_command(self, msg, key: str) -> None:
        rid = keys.parse_robot_id(self.sid, key)
        if rid not in self.robot_ids or msg.robot != rid or msg.src != f"robot/{rid}":
            self.foreign_commands += 1
            return
        with self.cond:
            old = self.commands.get(rid)
            if old is None or msg.tick >= old.tick:
                self.commands[rid] = msg
                self.cond.notify_all()

    def _on_alive(self, name: str, alive: bool) -> None:
        with self.cond:
            if name == "monitor":
                self.monitor_alive = alive
            elif name.startswith("robot/"):
                rid = name[len("robot/"):]
                if rid in self.robot_ids:
                    (self.live.add if alive else self.live.discard)(rid)
                    self.live_events.append((rid, alive))
            self.cond.notify_all()

    def _on_ack(self, msg, key: str) -> None:
        with self.cond:
            self.acks[msg.tick] = msg
            self.cond.notify_all()

    def _on_control(self, msg, key: str) -> None:
        with self.cond:
            self.controls.append(msg)
            self.cond.notify_all()

    def _on_activity(self, msg, key: str) -> None:
        pass  # the bus records the highest seq per sender (Bus.seen); that is all the world needs

    def request_stop(self, *_args) -> None:
        self.stop.set()
        with self.cond:
            self.cond.notify_all()

    # --- set-up ------------------------------------------------------------
    def subscribe(self) -> None:
        b = self.bus
        b.subscribe(keys.all_commands(self.sid), self._on_command, expect=Command)
        b.subscribe(keys.all_activity(self.sid), self._on_activity, expect=swarm_bus.Activity)
        b.subscribe(keys.barrier_ack(self.sid), self._on_ack, expect=BarrierAck)
        b.subscribe(keys.world_control(self.sid), self._on_control, expect=WorldControl)
        b.watch_alive(self._on_alive)
        b.declare_alive("world")

    def wait_for_robots(self) -> None:
        deadline = self.wall() + self.scenario.world["start_timeout"]
        with self.cond:
            while not self.stop.is_set() and not self.robot_ids <= self.live:
                left = deadline - self.wall()
                if left <= 0:
                    break
                self.cond.wait(min(left, 0.5))
        missing = sorted(self.robot_ids - self.live)
        if missing:
            log.warning("world: starting without %s (not alive after %.1fs)", ", ".join(missing),
                        self.scenario.world["start_timeout"])

    # --- applying what arrived ---------------------------------------------
    def apply_pending(self) -> None:
        with self.cond:
            events, self.live_events = self.live_events, []
            controls, self.controls = self.controls, []
        for rid, alive in events:
            if not alive and rid in self.paused_robots:
                continue  # a paused (SIGSTOPped) robot loses its lease; its body keeps the last command
            self.world.set_alive(rid, alive)
        for c in controls:
            self.apply_control(c)

    def apply_control(self, c: WorldControl) -> None:
        try:
            if c.op == "degrade":
                self.world.degrade(c.robot, c.params)
            elif c.op == "restore":
                self.world.restore(c.robot)
            elif c.op in ("pause", "resume"):
                if c.robot:
                    self.world.body(c.robot)  # raises on an unknown robot
                    (self.paused_robots.add if c.op == "pause" else self.paused_robots.discard)(c.robot)
                else:
                    self.run_paused = c.op == "pause"
            elif c.op == "stop":
                self.request_stop()
            self.faults_applied += 1
        except (KeyError, ValueError) as e:
            self.control_errors += 1
            log.warning("world: rejected world_control %s for %r: %s", c.op, c.robot, e)

    def apply_fault(self, f: dict) -> None:
        kind, target, params = f.get("kind"), f.get("target", ""), f.get("params") or {}
        w = self.world
        try:
            if kind in ("kill", "stop"):
                w.set_alive(target, False)
            elif kind == "restart":
                w.set_alive(target, True)
            elif kind == "replace":
                if params.get("body"):
                    w.replace_body(target, params["body"])
                w.set_alive(target, True)
            elif kind == "degrade":
                w.degrade(target, params)
            elif kind == "restore":
                w.restore(target)
            elif kind == "pause":
                self.paused_robots.add(target)
            elif kind == "resume":
                self.paused_robots.discard(target)
            else:
                return  # link faults and the rest are not the world's business
            self.faults_applied += 1
        except (KeyError, ValueError) as e:
            self.control_errors += 1
            log.warning("world: could not apply fault %s on %r: %s", kind, target, e)

    # --- one tick ----------------------------------------------------------
    def publish_clock(self, tick: int, phase: str) -> None:
        self.bus.publish(keys.clock(self.sid), ClockMessage(
            tick=tick, time=tick * self.scenario.tick_seconds, phase=phase,
            mode="lockstep" if self.lockstep else "realtime", ticks_total=self.scenario.ticks))

    def barrier(self, tick: int) -> None:
        self.publish_clock(tick, "barrier")
        deadline = self.wall() + self.scenario.monitor["barrier_timeout"]
        with self.cond:
            while tick not in self.acks and self.monitor_alive and not self.stop.is_set():
                left = deadline - self.wall()
                if left <= 0:
                    break
                self.cond.wait(left)
            ack = self.acks.pop(tick, None)
            for old in [t for t in self.acks if t < tick]:
                del self.acks[old]
        if ack is None:
            if self.monitor_alive and not self.stop.is_set():
                self.barrier_timeouts += 1
                log.warning("world: no barrier ack from the monitor for tick %d", tick)
            return
        self.apply_pending()  # liveliness changes the monitor's faults caused, before its verdict
        for f in ack.applied:
            if isinstance(f, dict):
                self.apply_fault(f)

    def publish_tick(self, tick: int) -> None:
        truth, sensors = self.world.observe()
        seqs = {src[len("robot/"):]: q for src, q in self.bus.seen("activity").items() if src.startswith("robot/")}
        for rid, s in sensors.items():
            s.activity_seqs = seqs
            self.bus.publish(keys.sensors(self.sid, rid), s)
        self.publish_clock(tick, "tick")
        self.bus.publish(keys.truth(self.sid), truth)

    def expected(self) -> set[str]:
        return {r for r in self.world.agents if r in self.live and r not in self.paused_robots}

    def collect_lockstep(self, tick: int) -> dict[str, Command]:
        deadline = self.wall() + self.scenario.world["lockstep_deadline"]
        with self.cond:
            while not self.stop.is_set():
                waiting = [r for r in self.expected() if (c := self.commands.get(r)) is None or c.tick < tick]
                if not waiting:
                    break
                left = deadline - self.wall()
                if left <= 0:
                    break
                self.cond.wait(left)
            got = {r: c for r, c in self.commands.items() if c.tick == tick}
            for r in self.expected() - set(got):
                self.deadline_misses[r] += 1
        return got

    def collect_realtime(self, tick: int, due: float) -> dict[str, Command]:
        with self.cond:
            while not self.stop.is_set():
                left = due - self.wall()
                if left <= 0:
                    break
                self.cond.wait(left)
            got, self.commands = self.commands, {}
        for r in self.expected():
            c = got.get(r)
            if c is None or c.tick < tick:
                self.deadline_misses[r] += 1
            if c is not None and c.tick < tick:
                self.late_commands[r] += 1  # it answered an earlier tick: applied now, one tick late
        return {r: c for r, c in got.items() if c.tick <= tick}

    def wait_while_paused(self, tick: int) -> None:
        if not self.run_paused:
            return
        self.publish_clock(tick, "paused")
        while self.run_paused and not self.stop.is_set():
            with self.cond:
                if not self.controls:
                    self.cond.wait(0.5)
            self.apply_pending()

    # --- the run -----------------------------------------------------------
    def run(self) -> None:
        self.subscribe()
        self.wait_for_robots()
        start = self.wall()
        self.world.reset(self.scenario.seed)
        with self.cond:
            present = set(self.live)
            self.live_events.clear()  # the start state already says who is here
        for rid in self.world.possible_agents:
            if rid not in present:
                self.world.set_alive(rid, False)
        period = 1.0 / self.scenario.world["realtime_hz"]
        self.outcome = "stopped"
        tick = 0
        for tick in range(self.scenario.ticks):
            if self.stop.is_set():
                break
            self.apply_pending()
            self.wait_while_paused(tick)
            if self.lockstep:
                with self.cond:
                    monitor = self.monitor_alive
                if monitor:
                    self.barrier(tick)
                self.apply_pending()
            if self.stop.is_set():
                break
            self.publish_tick(tick)
            if self.lockstep:
                commands = self.collect_lockstep(tick)
            else:
                commands = self.collect_realtime(tick, start + (tick + 1) * period)
            if self.stop.is_set():
                break
            self.world.step(commands)
            self.ticks_run = tick + 1
        else:
            self.outcome = "completed"
        if self.outcome == "completed":
            # the state after the last step, so that the monitor sees tick = ticks too
            self.publish_clock(self.scenario.ticks, "end")
        else:
            self.publish_clock(self.ticks_run, "end")
        self.wall_seconds = self.wall() - start

    def summary(self) -> dict:
        return {
            "outcome": self.outcome,
            "mode": self.scenario.mode,
            "ticks_run": self.ticks_run,
            "ticks_total": self.scenario.ticks,
            "wall_seconds": round(self.wall_seconds, 3),
            "ticks_per_s": round(self.ticks_run / self.wall_seconds, 1) if self.wall_seconds > 0 else None,
            "deadline_misses": sum(self.deadline_misses.values()),
            "deadline_misses_per_robot": dict(self.deadline_misses),
            "late_commands_per_robot": dict(self.late_commands),
            "commands_missing_per_robot": {r: n for r, n in self.world.commands_missing.items() if n},
            "foreign_commands": self.foreign_commands,
            "barrier_timeouts": self.barrier_timeouts,
            "faults_applied": self.faults_applied,
            "control_errors": self.control_errors,
            "bus": self.bus.stats(),
        }


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m world_service", description="The swarm's world: bodies, targets, sensors, box.")
    p.add_argument("--scenario", required=True, help="scenario file (.toml or the launcher's .json)")
    p.add_argument("--swarm-id", required=True, help="swarm id (every key lives under swarm/<id>/)")
    p.add_argument("--out", default=None, help="run folder: world.json is written there at exit")
    swarm_bus.add_session_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        scenario = swarm_bus.load_scenario(args.scenario)
        world = make_world(scenario)
        rules = list(scenario.bus["impairments"]) + swarm_bus.impairment_rules_from_args(args)
        options = swarm_bus.options_from_args(args)
        keys.check_chunk(args.swarm_id, "swarm id")
    except ScenarioError as e:
        print(f"world_service: {e}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"world_service: {e}", file=sys.stderr)
        return 2
    service: WorldService | None = None
    with swarm_bus.open_bus(options, args.swarm_id, "world", lockstep=scenario.mode == "lockstep",
                            seed=scenario.seed, rules=rules) as bus:
        service = WorldService(bus, scenario, world)
        signal.signal(signal.SIGTERM, service.request_stop)
        signal.signal(signal.SIGINT, service.request_stop)
        log.info("world: %s, %s, %d robots, %d ticks", scenario.name, scenario.mode, len(world.possible_agents), scenario.ticks)
        try:
            service.run()
        finally:
            summary = service.summary()
            if args.out:
                out = Path(args.out)
                out.mkdir(parents=True, exist_ok=True)
                (out / "world.json").write_text(json.dumps(summary, indent=2, sort_keys=True))
    log.info("world: %s after %d ticks (%s ticks/s, %d deadline misses)", summary["outcome"], summary["ticks_run"],
             summary["ticks_per_s"], summary["deadline_misses"])
    return 0
