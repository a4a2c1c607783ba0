"""An ImpairmentControl holds for every message that arrives after it, whatever the threads.

zenoh-python runs each callback subscriber on a Python thread of its own by default, so a
control handled on its thread could be applied after the main thread had already polled
messages that arrived after it. Seen in the past-the-lease replay test: a robot resumed
past its lease got the resume's resync (every link rule in force, a loss of its teammates'
broadcasts among them) just before its resume tick's sensors, and still heard its
teammates' broadcasts of that tick (false suspicions the in-process run does not have)."""

from __future__ import annotations

import time

import swarm_bus
from swarm_bus import Activity, Bus, ImpairmentControl, keys
from tests.helpers import free_port, wait_until

LATE = 0.3  # wall seconds the receiver takes to get to the control: a loaded machine's scheduling


class LateControlBus(Bus):
    def _check_impairment_control(self, msg, key):
        time.sleep(LATE)
        return super()._check_impairment_control(msg, key)


def test_a_control_holds_for_what_arrives_after_it_even_when_its_handling_is_late(swarm_id):
    port = free_port()
    sender = swarm_bus.SessionOptions(mode="peer", listen=[f"tcp/127.0.0.1:{port}"])
    receiver = swarm_bus.SessionOptions(mode="peer", connect=[f"tcp/127.0.0.1:{port}"])
    with swarm_bus.open_session(sender) as tx_session, swarm_bus.open_session(receiver) as rx_session, \
            LateControlBus(rx_session, swarm_id, "robot/r1", lockstep=True, sole=True) as rx, \
            Bus(tx_session, swarm_id, "monitor", listen_impairment_control=False) as monitor, \
            Bus(tx_session, swarm_id, "robot/r2", listen_impairment_control=False) as r2:
        heard = []
        poll = rx.subscribe_polled(keys.all_activity(swarm_id), lambda m, k: heard.append(m.tick), expect=Activity)

        def arrived(seq: int) -> bool:
            poll()
            return rx.seen("activity").get("robot/r2", 0) >= seq

        def broadcast(tick: int) -> int:
            msg = Activity(robot="r2", tick=tick, time=tick * 0.1)
            r2.publish(keys.activity(swarm_id, "r2"), msg)
            return msg.seq

        # until the link is up (the sender learns of the subscription a moment after it is declared):
        # any broadcast heard, not the one just sent, which a loaded machine may not have delivered yet
        wait_until(lambda: broadcast(1) and arrived(1), 10, what="a broadcast before the control")
        cut = ImpairmentControl(op="add", rules=[{"id": "cut", "src": "robot/r2", "loss": 1.0}], tick=5)
        monitor.publish(keys.impairment(swarm_id), cut)
        after = broadcast(5)  # sent after the control, on the same link: the loss rule holds for it
        wait_until(lambda: arrived(after), 10, what="the broadcast after the control")
        assert 5 not in heard and rx.dropped["activity"] == 1
        assert [r["id"] for r in rx.impairment.rules] == ["cut"]
