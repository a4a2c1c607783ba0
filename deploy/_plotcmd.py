"""`swarm plot RUN`: handed to the monitor, which owns the trace and the plots."""

from monitor import plot_main as main  # noqa: F401
