"""`python -m monitor`: the monitor process's command line around MonitorService."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
from pathlib import Path

import swarm_bus
from swarm_bus import Bus
from swarm_bus.disk import DISK_FULL_EXIT, describe_space, is_disk_full
from swarm_bus.runtime import install_stop_signals, stacks_on_signal

from ._faults import FaultError
from ._record import TraceLocked
from ._resume import TraceMismatch
from ._service import MonitorService

log = logging.getLogger("monitor")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m monitor", description="Score, record and inject faults into a swarm run")
    ap.add_argument("--scenario", required=True, help="scenario file (.toml or the run folder's .json)")
    ap.add_argument("--swarm-id", required=True)
    ap.add_argument("--out", required=True, help="run folder: trace.rec, report.json, plots/")
    ap.add_argument("--log-level", default="INFO")
    swarm_bus.add_session_arguments(ap)
    args = ap.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s monitor %(levelname)s %(message)s")
    try:
        scenario = swarm_bus.load_scenario(args.scenario)
        service = MonitorService(scenario, args.swarm_id, args.out)
    except (swarm_bus.ScenarioError, FaultError, TraceLocked, TraceMismatch) as e:
        print(f"monitor: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        if not is_disk_full(e):
            raise
        return _stop_for_full_disk(None, Path(args.out), e)
    stacks_on_signal()  # kill -USR1: where a hung process is
    stop = threading.Event()

    def on_stop(signum: int) -> None:
        log.info("monitor: %s: stopping", signal.Signals(signum).name)
        stop.set()
        service.wake()

    install_stop_signals(on_stop)
    opts = swarm_bus.options_from_args(args)
    reason = "error"
    try:
        with swarm_bus.open_session(opts) as session:
            bus = Bus(session, args.swarm_id, "monitor", lockstep=scenario.mode == "lockstep",
                      listen_impairment_control=False, sole=True)
            try:
                service.attach(bus)
                log.info("monitor up: swarm %s, scenario %s, %d scheduled faults%s", args.swarm_id, scenario.name,
                         len(scenario.faults), " (restarted: appending to the trace)" if service.restarted else "")
                reason = service.run(stop)
                # writing the report now: a stop asked for meanwhile (the launcher's, once the world
                # has ended) must not kill the process half-way or turn its clean exit into a signal
                for sig in (signal.SIGTERM, signal.SIGINT):
                    signal.signal(sig, signal.SIG_IGN)
                report = service.finish(reason)
                if isinstance(report.get("box"), dict):  # a box run has no targets: A = 0 says nothing
                    log.info("report written: box progress=%s ticks=%d", report["box"].get("progress"), report["ticks"])
                else:
                    log.info("report written: A=%.3f observed=%.3f ticks=%d", report["cmommt"]["A"],
                             report["cmommt"]["observed_fraction"], report["ticks"])
            finally:
                if bus.prof is not None:
                    bus.prof.dump()
                bus.close()
    except Exception as e:
        if is_disk_full(e) or is_disk_full(service.writer.failed):
            return _stop_for_full_disk(service, service.out, e)
        log.exception("monitor failed")
        if not service.writer.closed:
            try:
                service.finish("error")
            except Exception:
                log.exception("could not write the report")
        return 1
    return 0


def _stop_for_full_disk(service: MonitorService | None, out: Path, e: OSError) -> int:
    """The run folder is full: stop recording (the trace ends with its last whole record) and
    exit DISK_FULL_EXIT, which the launcher does not restart into the same full disk."""
    tick = service.observer.last_tick if service is not None else -1
    if service is not None:
        try:
            service.writer.close()
        except OSError:
            pass
    why = e if is_disk_full(e) else service.writer.failed  # type: ignore[union-attr]
    try:
        print(f"monitor: disk full: the run folder {out} is full ({describe_space(out)}): {why}; recording stopped "
              f"at tick {tick}", file=sys.stderr)
    except OSError:
        pass  # stderr on that same disk: the exit code says it
    return DISK_FULL_EXIT
