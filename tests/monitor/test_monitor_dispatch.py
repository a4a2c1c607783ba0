"""The monitor's main thread handles each queued message by its class (MonitorService._HANDLERS):
every class the monitor subscribes to has its handler, and a message goes to it whatever the
queue item's label says."""

from monitor._service import Liveliness, MonitorService
from swarm_bus import ClockMessage, Truth, keys, parse_scenario


class RecordingBus:
    """Takes the monitor's subscriptions and declarations, delivers nothing."""

    def __init__(self):
        self.expects = set()
        self.declared = set()

    def declare_publishers(self, keys_and_kinds):
        self.declared |= {key for key, _ in keys_and_kinds}

    def refusal_report(self, now, force=False):
        return None

    def publish(self, key, msg):
        assert key in self.declared, f"{key} published before it was declared"

    def subscribe(self, key, handler, expect=None, **kw):
        self.expects.add(expect)

    def watch_forgeries(self, *a, **kw):
        pass

    def watch_alive(self, on_change, role=None):
        self.on_alive = on_change

    def declare_alive(self, *a, **kw):
        pass


def service(tmp_path, record_io=False):
    scn = parse_scenario({"name": "dispatch", "seed": 1, "ticks": 3, "robots": [{"name": "r", "count": 2}],
                          "monitor": {"plots": False, "record_io_every": 1 if record_io else 0}})
    return MonitorService(scn, "s1", tmp_path)


def test_every_class_the_monitor_subscribes_to_has_a_handler(tmp_path):
    svc = service(tmp_path, record_io=True)
    bus = RecordingBus()
    try:
        svc.attach(bus)
        assert bus.expects and None not in bus.expects
        assert bus.expects | {Liveliness} <= set(MonitorService._HANDLERS)
        bus.on_alive("robot/r0", True)  # liveliness is queued as a message of its own class
        kind, msg, _, _ = svc.queue.get_nowait()
        assert type(msg) is Liveliness and msg == ("robot/r0", True)
    finally:
        svc.writer.close()


def test_a_message_is_handled_by_its_class(tmp_path):
    svc = service(tmp_path)
    try:
        svc.handle("truth", Truth(tick=0, time=0.0, robot_ids=["r0", "r1"], poses=[[0, 0, 0], [1, 1, 0]],
                                  alive=[True, True]), "truth", 0.0)
        svc.handle("alive", Liveliness("robot/r1", False), "", 0.0)
        assert svc.observer.last_tick == 0
        svc.writer.sync()
        from monitor import read_records

        recs = [r["rec"] for r in read_records(tmp_path / "trace.rec")]
        assert "truth" in recs and "alive" in recs
    finally:
        svc.writer.close()


def test_every_key_the_monitor_publishes_on_is_declared_when_it_attaches(tmp_path):
    """Declared up front: none is declared later on Zenoh's thread (the first barrier answer)."""
    svc = service(tmp_path)
    bus = RecordingBus()
    try:
        svc.attach(bus)
        assert {keys.barrier_ack("s1"), keys.impairment("s1"), keys.world_control("s1"), keys.supervisor_control("s1"),
                keys.monitor_status("s1"), keys.event("s1", "monitor")} <= bus.declared
        svc.publish_status()
        svc.record_refusals()
        assert svc.answer_barrier_now(ClockMessage(tick=0, time=0.0, phase="barrier"), "clock")
    finally:
        svc.writer.close()
