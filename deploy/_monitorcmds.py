"""`swarm trace`, `swarm fault` and `swarm plot`: the monitor owns the trace, the faults and
the plots, and parses these verbs' arguments itself; `swarm fault RUN ...` first turns the
run folder into the bus address and credential the monitor's form takes (deploy/_runcmds.py)."""

from __future__ import annotations

from ._verbs import add_handed_over


def _trace(argv: list[str]) -> int:
    from monitor import trace_main

    return int(trace_main(argv) or 0)


def _fault(argv: list[str]) -> int:
    from monitor import fault_main

    from ._runcmds import fault_argv

    own = fault_argv(argv)
    return 2 if own is None else int(fault_main(own) or 0)


def _plot(argv: list[str]) -> int:
    from monitor import plot_main

    return int(plot_main(argv) or 0)


VERBS = {
    "trace": lambda sub: add_handed_over(sub, "trace", _trace),
    "fault": lambda sub: add_handed_over(sub, "fault", _fault),
    "plot": lambda sub: add_handed_over(sub, "plot", _plot),
}
