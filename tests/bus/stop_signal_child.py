"""A child for test_runtime's signal tests: a SIGTERM that the kernel hands to a thread other
than the main one (the main thread blocks it, as happens when Zenoh's threads take one),
while that thread runs Python. Prints whether the stop was seen within 3 s.

    python stop_signal_child.py plain|stop_signals|context"""

import os
import signal
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from swarm_bus.runtime import install_stop_signals, stop_signals  # noqa: E402

stop = threading.Event()
calls: list[int] = []


def on_stop(signum: int) -> None:
    calls.append(signum)
    stop.set()


def busy() -> None:
    until = time.monotonic() + 5
    while time.monotonic() < until and not stop.is_set():
        pass


mode = sys.argv[1]
if mode == "plain":
    signal.signal(signal.SIGTERM, lambda signum, frame: on_stop(signum))
elif mode == "stop_signals":
    install_stop_signals(on_stop)
threading.Thread(target=busy, daemon=True).start()
signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGTERM)).start()
if mode == "context":
    with stop_signals(on_stop):
        seen = stop.wait(3.0)
    print(seen, calls, signal.getsignal(signal.SIGTERM) == signal.SIG_DFL, signal.set_wakeup_fd(-1))
else:
    print(stop.wait(3.0), calls)
