"""A child for test_runtime: CPython 3.11's queue.SimpleQueue.get(timeout=0.05), interrupted by
a signal whose handler outlasts the timeout, waits until the next put instead of raising Empty
(the time left, negative, is taken for "forever"). Prints what get() did and after how long.

    python simplequeue_child.py [put]   (put: another thread puts an item after 1.5 s)"""

import queue
import signal
import sys
import threading
import time

q: queue.SimpleQueue = queue.SimpleQueue()
signal.signal(signal.SIGUSR2, lambda signum, frame: time.sleep(0.1))  # longer than the timeout
main = threading.get_ident()
threading.Timer(0.01, lambda: signal.pthread_kill(main, signal.SIGUSR2)).start()
if sys.argv[1:] == ["put"]:
    threading.Timer(1.5, lambda: q.put("item")).start()
else:
    # without a put it would wait for good: end the child after 3 s, saying so
    threading.Timer(3.0, lambda: (print("still waiting", flush=True), sys.stdout.flush(),
                                  __import__("os")._exit(0))).start()
t0 = time.monotonic()
try:
    got = q.get(timeout=0.05)
except queue.Empty:
    got = "Empty"
print(got, round(time.monotonic() - t0, 1), flush=True)
