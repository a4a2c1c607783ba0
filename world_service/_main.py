"""`python -m world_service`: the world process's command line around WorldService."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import swarm_bus
from swarm_bus import ScenarioError, keys
from swarm_bus.disk import DISK_FULL_EXIT, describe_space, is_disk_full
from swarm_bus.runtime import calm_gc, install_stop_signals, stacks_on_signal, write_json_atomic

from ._service import ResumeRefused, WorldService
from ._world import make_world

log = logging.getLogger("world_service")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m world_service", description="The swarm's world: bodies, targets, sensors, box.")
    p.add_argument("--scenario", required=True, help="scenario file (.toml or the launcher's .json)")
    p.add_argument("--swarm-id", required=True, help="swarm id (every key lives under swarm/<id>/)")
    p.add_argument("--out", default=None,
                   help="run folder: world.json at exit, world.ckpt (the checkpoint a restart resumes from) every tick")
    p.add_argument("--no-resume", action="store_true", help="start at tick 0 even if --out holds an unfinished run's checkpoint")
    p.add_argument("--checkpoint-every", type=int, default=1, metavar="K",
                   help="checkpoint at every K-th tick (default 1); a restart resumes from the latest one")
    p.add_argument("--checkpoint-sync", type=float, default=1.0, metavar="S",
                   help="fsync a checkpoint at most every S wall seconds (default 1; 0 = every one): the others "
                        "survive a kill of the world, not a machine crash")
    p.add_argument("--monitor-timeout", type=float, default=None, metavar="S",
                   help="wall seconds to wait for the monitor before tick 0, so that it records from the first tick "
                        "(default: the scenario's world.start_timeout; 0 = a run without a monitor)")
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
        if args.checkpoint_every < 1:
            raise ValueError(f"--checkpoint-every must be >= 1, got {args.checkpoint_every}")
        if not args.checkpoint_sync >= 0:
            raise ValueError(f"--checkpoint-sync must be >= 0 seconds, got {args.checkpoint_sync}")
        if args.monitor_timeout is not None and not args.monitor_timeout >= 0:
            raise ValueError(f"--monitor-timeout must be >= 0 seconds, got {args.monitor_timeout}")
    except (ScenarioError, ValueError) as e:
        print(f"world_service: {e}", file=sys.stderr)
        return 2
    service: WorldService | None = None
    with swarm_bus.open_bus(options, args.swarm_id, "world", lockstep=scenario.mode == "lockstep",
                            seed=scenario.seed, rules=rules) as bus:
        service = WorldService(bus, scenario, world, out=args.out, resume=not args.no_resume,
                               checkpoint_every=args.checkpoint_every, checkpoint_sync=args.checkpoint_sync,
                               monitor_timeout=args.monitor_timeout)
        stacks_on_signal()  # kill -USR1: where a hung process is
        install_stop_signals(service.request_stop)
        calm_gc()
        log.info("world: %s, %s, %d robots, %d ticks", scenario.name, scenario.mode, len(world.possible_agents), scenario.ticks)
        refused = disk_full = False
        try:
            service.run()
        except ResumeRefused as e:  # the folder is another run's: leave every file of it as it is
            refused = True
            print(f"world_service: {e}", file=sys.stderr)
            return 2
        finally:
            if bus.prof is not None:
                bus.prof.dump()
            summary = service.summary()
            service.checkpoints.close()
            if args.out and service.outcome != "already completed" and not refused:  # keep the report of the run that completed
                out = Path(args.out)
                try:
                    out.mkdir(parents=True, exist_ok=True)
                    write_json_atomic(out / "world.json", summary)
                except OSError as e:
                    if not is_disk_full(e):
                        raise
                    log.error("world: cannot write %s: %s (%s)", out / "world.json", e, describe_space(out))
                    disk_full = True
    log.info("world: %s after %d ticks (%s ticks/s, %d deadline misses)", summary["outcome"], summary["ticks_run"],
             summary["ticks_per_s"], summary["deadline_misses"])
    return DISK_FULL_EXIT if disk_full or service.disk_full else 0
