"""The profile's per-thread CPU (swarm_bus/_profile.py): precise enough to split a tick of a
few hundred microseconds between the main thread and Zenoh's threads."""

import threading
import time

from swarm_bus._profile import _thread_cpu


def test_thread_cpu_resolves_a_few_milliseconds():
    # /proc's stat counts whole clock ticks (10 ms): a thread that spent 4 ms read as 0 or 10
    spent: dict = {}
    go = threading.Event()

    def spin() -> None:
        t0 = time.thread_time()
        while time.thread_time() - t0 < 0.004:
            pass
        spent["cpu"] = time.thread_time()
        spent["tid"] = threading.get_native_id()
        go.set()
        time.sleep(0.5)  # still alive while the main thread reads its clock

    th = threading.Thread(target=spin, name="spinner")
    th.start()
    try:
        assert go.wait(30)
        _name, cpu = _thread_cpu()[spent["tid"]]
        assert abs(cpu - spent["cpu"]) < 0.002, (cpu, spent["cpu"])
    finally:
        th.join()


def test_the_report_counts_user_and_system_time_and_context_switches_per_tick(tmp_path):
    # a tick of a few hundred microseconds is split between Python, the kernel's futex and socket
    # calls, and the wake-ups between threads: the report says how much of each
    from swarm_bus._profile import TickProfile

    prof = TickProfile("robot/x", tmp_path)
    prof.tick()
    for _ in range(3):
        time.sleep(0.005)  # each sleep gives the CPU up: a voluntary context switch
    prof.tick()
    rusage = prof.report()["rusage_per_tick"]
    assert set(rusage) == {"user_us", "sys_us", "voluntary_switches", "involuntary_switches"}
    assert rusage["voluntary_switches"] >= 3
