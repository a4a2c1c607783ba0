"""swarm_bus.counters.Telemetry: the counters' log lines a killed process leaves behind, on
an injected clock (no wall time), and the final map at exit."""

from __future__ import annotations

import logging

from swarm_bus import counters


class _Log:
    def __init__(self):
        self.lines = []

    def info(self, fmt, *args):
        self.lines.append(fmt % args)


def test_a_line_every_stats_log_seconds_of_the_clock_and_one_at_exit():
    now = [100.0]
    stats = {"sent": 3, "received": 7, "dropped_by_impairment": 2, "invalid": 1}
    log = _Log()
    t = counters.Telemetry(lambda: stats, lambda: 4, log, clock=lambda: now[0])
    t.log_if_due()                        # the first call logs at once
    t.log_if_due()                        # nothing more before STATS_LOG_SECONDS have passed
    now[0] += counters.STATS_LOG_SECONDS - 0.001
    t.log_if_due()
    assert len(log.lines) == 1
    now[0] += 0.002
    t.log_if_due()
    assert len(log.lines) == 2
    c = t.final()
    assert len(log.lines) == 3 and c["final"] and c["incarnation"] == 4 and c["dropped"] == 3
    # the launcher reads the last line of each incarnation back: it must parse to the same map
    assert counters.from_log("| --- start incarnation 4\n" + log.lines[-1])[4] == dict(c, incarnation=4)
    assert counters.final_text(c) == "received 7, dropped 3 (2 by impairment)"


def test_it_logs_through_a_real_logger(caplog):
    with caplog.at_level(logging.INFO, logger="t"):
        counters.Telemetry(lambda: {}, lambda: 0, logging.getLogger("t")).log_if_due()
    assert caplog.records and caplog.records[0].getMessage().startswith(counters.LOG_MARK)
