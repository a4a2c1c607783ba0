"""A process fault with no supervisor alive fails after the short liveliness grace, not after
the whole fault_timeout (the grace bound used to be re-read each loop and never expired)."""

import threading
import time

from monitor._service import SUPERVISOR_GRACE_SECONDS, MonitorService
from swarm_bus import ProcessControl, parse_scenario


class RecordingBus:
    """Only what _process_fault touches: publish."""

    def __init__(self):
        self.published = []

    def publish(self, key, msg):
        self.published.append((key, msg))


def service(tmp_path):
    scn = parse_scenario({"name": "grace", "seed": 1, "ticks": 3, "robots": [{"name": "r", "count": 2}],
                          "monitor": {"plots": False, "fault_timeout": 10.0}})
    svc = MonitorService(scn, "s1", tmp_path)
    svc.bus = RecordingBus()
    return svc


def test_no_supervisor_fails_after_the_grace_not_the_fault_timeout(tmp_path):
    svc = service(tmp_path)
    t0 = time.monotonic()
    result, detail, moot = svc._process_fault(ProcessControl(action="kill", target="robot/r1", request=1))
    took = time.monotonic() - t0
    assert result == "failed" and "no supervisor" in detail
    assert SUPERVISOR_GRACE_SECONDS <= took < SUPERVISOR_GRACE_SECONDS + 3.0, took  # fault_timeout is 10 s
    assert svc.bus.published == []


def test_a_supervisor_that_appears_within_the_grace_gets_the_fault(tmp_path):
    svc = service(tmp_path)
    svc.cfg = dict(svc.cfg, fault_timeout=0.5)  # no report will come: end the wait for it soon
    threading.Timer(0.2, lambda: svc.note_alive("supervisor", True)).start()
    svc._process_fault(ProcessControl(action="kill", target="robot/r1", request=1))
    assert [m.target for _, m in svc.bus.published] == ["robot/r1"]
