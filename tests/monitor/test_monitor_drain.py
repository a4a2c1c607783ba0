"""After a stop (SIGTERM, or the run's end and its drain time), the monitor handles what was
queued then and goes on to write its report, however fast messages keep arriving: a swarm
still broadcasting must not keep a stopped monitor draining forever."""

import threading

import pytest

from monitor._service import MonitorService
from swarm_bus import Activity, parse_scenario

BACKLOG = 10
REFILLS = 20_000  # what a drain that follows arrivals would handle before the feed runs dry


@pytest.mark.parametrize("how", ["signal", "end"])
def test_the_drain_after_a_stop_handles_the_backlog_not_every_later_arrival(tmp_path, how):
    scn = parse_scenario({"name": "drain", "seed": 1, "ticks": 3, "robots": [{"name": "r", "count": 2}],
                          "monitor": {"plots": False}})
    svc = MonitorService(scn, "s1", tmp_path)
    svc.end_drain = 0.0
    item = ("activity", Activity(robot="r0", tick=0, time=0.0, task="", src="robot/r0", seq=1), "k", 0.0)
    handled = [0]
    plain = svc.handle

    def handle_and_refill(*args):  # each message handled, another arrives: the queue never runs dry
        plain(*args)
        handled[0] += 1
        if handled[0] < REFILLS:
            svc.queue.put(item)

    svc.handle = handle_and_refill
    for _ in range(BACKLOG):
        svc.queue.put(item)
    stop = threading.Event()
    if how == "signal":
        stop.set()
    else:
        svc.stop_reason = "end"
    try:
        assert svc.run(stop) == how
    finally:
        svc.writer.close()
    assert handled[0] == BACKLOG
