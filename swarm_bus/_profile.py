"""Per-tick time accounting of a process's loop, off unless asked for (bench/scale.py).

``SWARM_PROFILE=DIR`` turns it on: a process whose bus name matches
``SWARM_PROFILE_ONLY`` (comma-separated globs, default ``*``) keeps, per named section
of its loop, the wall seconds spent and the calls, counts its ticks, and writes
``DIR/<name>.json`` when it stops (``robot/r0`` -> ``robot-r0.json``): microseconds per
tick per section, the process's CPU per tick (every thread: zenoh's included), the
main thread's, the garbage collector's passes (section ``cpu:gc``), and its memory. ``SWARM_PROFILE_CPROFILE=1`` adds cProfile's top
functions of the main thread (slower; for finding where a section's time goes, not
for its size).

Off (the default) ``profiler_for`` returns None and the loops test one local for None:
a production run pays nothing else.
"""

from __future__ import annotations

import fnmatch
import gc
import os
import resource
import time
from pathlib import Path

from .runtime import write_json_atomic

ENV_DIR = "SWARM_PROFILE"
ENV_ONLY = "SWARM_PROFILE_ONLY"
ENV_CPROFILE = "SWARM_PROFILE_CPROFILE"
MAX_SAMPLES = 200_000  # values kept per sample series (a 2-minute realtime run of 100 robots: 120,000)


def profiler_for(name: str) -> "TickProfile | None":
    folder = os.environ.get(ENV_DIR)
    if not folder:
        return None
    only = [p.strip() for p in os.environ.get(ENV_ONLY, "*").split(",") if p.strip()]
    if not any(fnmatch.fnmatchcase(name, p) for p in only):
        return None
    return TickProfile(name, Path(folder), cprofile=os.environ.get(ENV_CPROFILE) == "1")


def _memory() -> dict:
    out = {"max_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)}
    try:  # shared pages (a forked template's) count once in pss, not at all in uss
        for line in Path("/proc/self/smaps_rollup").read_text().splitlines():
            parts = line.split()
            if parts[0] in ("Rss:", "Pss:", "Private_Clean:", "Private_Dirty:"):
                out[parts[0][:-1].lower() + "_mb"] = round(int(parts[1]) / 1024, 1)
        out["uss_mb"] = round(out.pop("private_clean_mb", 0) + out.pop("private_dirty_mb", 0), 1)
    except (OSError, ValueError, IndexError):
        pass
    return out


class TickProfile:
    def __init__(self, name: str, folder: Path, cprofile: bool = False):
        self.name = name
        self.folder = folder
        self.sections: dict[str, list] = {}  # name -> [seconds, calls]
        self.samples: dict[str, list[float]] = {}
        self.counts: dict[str, int] = {}
        self.ticks = 0
        self.started = time.time()
        self._first: tuple[float, float, float] | None = None  # wall, process cpu, thread cpu at the first tick
        self._last: tuple[float, float, float] | None = None
        self.first_tick_wall: float | None = None  # unix time
        self._cprofile = None
        self._gc_started = 0.0
        gc.callbacks.append(self._on_gc)  # the collector's passes: section cpu:gc, counts gc_gen<n>
        if cprofile:
            import cProfile

            # CPU of the main thread, not wall: a wall timer puts the idle waits (the inbox, the GIL) on top
            self._cprofile = cProfile.Profile(time.thread_time)

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._gc_started = time.thread_time()
            return
        self.add("cpu:gc", time.thread_time() - self._gc_started)
        self.count(f"gc_gen{info.get('generation')}")

    def add(self, section: str, seconds: float) -> None:
        s = self.sections.get(section)
        if s is None:
            s = self.sections[section] = [0.0, 0]
        s[0] += seconds
        s[1] += 1

    def count(self, name: str, n: int = 1) -> None:
        self.counts[name] = self.counts.get(name, 0) + n

    def sample(self, series: str, value: float) -> None:
        s = self.samples.setdefault(series, [])
        if len(s) < MAX_SAMPLES:
            s.append(value)

    def tick(self) -> None:
        now = (time.perf_counter(), time.process_time(), time.thread_time())
        if self._first is None:
            self._first = now
            self._threads_first = _thread_cpu()
            self._rusage_first = resource.getrusage(resource.RUSAGE_SELF)
            self.first_tick_wall = time.time()
            if self._cprofile is not None:
                self._cprofile.enable()
        else:
            self.ticks += 1  # ticks counted between the first and the last: the window the CPU covers
        self._last = now

    def report(self) -> dict:
        ticks = max(1, self.ticks)
        out: dict = {"process": self.name, "ticks": self.ticks, "pid": os.getpid(),
                     "first_tick_unix": self.first_tick_wall, "started_unix": self.started}
        if self._first is not None and self._last is not None:
            wall = self._last[0] - self._first[0]
            out["wall_us_per_tick"] = round(1e6 * wall / ticks, 1)
            out["cpu_us_per_tick"] = round(1e6 * (self._last[1] - self._first[1]) / ticks, 1)
            out["main_thread_cpu_us_per_tick"] = round(1e6 * (self._last[2] - self._first[2]) / ticks, 1)
            # every thread's CPU (user + system) since the first tick, summed by thread name (the
            # main thread is "python"; zenoh's runtime threads are net-0, rx-0, tx-0, app-0, ...)
            before = getattr(self, "_threads_first", {})
            by_name: dict[str, float] = {}
            for tid, (name, cpu) in _thread_cpu().items():
                by_name[name] = by_name.get(name, 0.0) + cpu - before.get(tid, (name, 0.0))[1]
            out["threads_cpu_us_per_tick"] = {k: round(1e6 * v / ticks, 1) for k, v in
                                              sorted(by_name.items(), key=lambda kv: -kv[1])}
            out["rusage_per_tick"] = _rusage_per_tick(self._rusage_first, ticks)
        out["sections_us_per_tick"] = {k: round(1e6 * v[0] / ticks, 1) for k, v in
                                       sorted(self.sections.items(), key=lambda kv: -kv[1][0])}
        out["section_calls_per_tick"] = {k: round(v[1] / ticks, 2) for k, v in self.sections.items()}
        out["counts_per_tick"] = {k: round(v / ticks, 2) for k, v in self.counts.items()}
        out["memory"] = _memory()
        if self.samples:
            out["samples"] = {k: _quantiles(v) for k, v in self.samples.items()}
        if self._cprofile is not None:
            self._cprofile.disable()
            out["cprofile_top"] = _top(self._cprofile, ticks)
        return out

    def dump(self) -> None:
        """Write DIR/<name>.json (never raises: a profile is a report, not a reason to fail)."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            path = self.folder / (self.name.replace("/", "-") + ".json")
            write_json_atomic(path, self.report(), indent=1, sort_keys=False)
        except Exception:
            pass


def _thread_cpu() -> dict[int, tuple[str, float]]:
    """thread id -> (name, CPU seconds so far), from /proc/self/task (empty elsewhere). The
    thread's own CPU clock where Linux has it (nanoseconds); /proc's stat counts whole clock
    ticks, 25 us per robot-tick over a 400-tick run: the size of the sections being split."""
    out: dict[int, tuple[str, float]] = {}
    hz = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    try:
        for tid in os.listdir("/proc/self/task"):
            try:
                stat = Path(f"/proc/self/task/{tid}/stat").read_text()
                name = stat[stat.index("(") + 1:stat.rindex(")")]
                try:  # Linux's clock id of thread `tid`: CPUCLOCK_PERTHREAD | CPUCLOCK_SCHED over ~tid
                    out[int(tid)] = (name, time.clock_gettime(((~int(tid)) << 3) | 6))
                    continue
                except OSError:
                    pass
                fields = stat[stat.rindex(")") + 2:].split()
                out[int(tid)] = (name, (int(fields[11]) + int(fields[12])) / hz)
            except (OSError, ValueError, IndexError):
                continue
    except OSError:
        pass
    return out


def _rusage_per_tick(first, ticks: int) -> dict:
    """The process's user and system CPU and its context switches per tick since `first` (every
    thread: a wake-up of an idle thread is a voluntary switch of the one that slept)."""
    now = resource.getrusage(resource.RUSAGE_SELF)
    return {"user_us": round(1e6 * (now.ru_utime - first.ru_utime) / ticks, 1),
            "sys_us": round(1e6 * (now.ru_stime - first.ru_stime) / ticks, 1),
            "voluntary_switches": round((now.ru_nvcsw - first.ru_nvcsw) / ticks, 2),
            "involuntary_switches": round((now.ru_nivcsw - first.ru_nivcsw) / ticks, 2)}


def _quantiles(values: list[float]) -> dict:
    if not values:
        return {"n": 0}
    v = sorted(values)

    def q(p: float) -> float:
        return round(v[min(len(v) - 1, int(p * len(v)))], 3)

    return {"n": len(v), "p50": q(0.5), "p90": q(0.9), "p99": q(0.99), "max": round(v[-1], 3),
            "mean": round(sum(v) / len(v), 3)}


def _top(prof, ticks: int, n: int = 25) -> list:
    import pstats

    st = pstats.Stats(prof)
    rows = []
    for (file, line, fn), (cc, nc, tt, ct, callers) in st.stats.items():  # type: ignore[attr-defined]
        rows.append((tt, ct, nc, f"{Path(file).name}:{line}({fn})"))
    rows.sort(reverse=True)
    return [{"fn": r[3], "tottime_us_per_tick": round(1e6 * r[0] / ticks, 1),
             "cumtime_us_per_tick": round(1e6 * r[1] / ticks, 1), "calls_per_tick": round(r[2] / ticks, 2)}
            for r in rows[:n]]


class SectionTimer:
    """Splits one tick of a loop into named sections of a TickProfile: ``start()`` at the top of
    the tick, then ``cpu(name)`` or ``wait(name)`` at the end of each section adds the thread's
    CPU or the wall time since the previous mark. With no profile (SWARM_PROFILE unset) every
    call is one test."""

    def __init__(self, prof: "TickProfile | None"):
        self.prof = prof
        self._wall = self._cpu = 0.0

    def start(self) -> None:
        if self.prof is not None:
            self.prof.tick()
            self._mark()

    def _mark(self) -> None:
        self._wall, self._cpu = time.perf_counter(), time.thread_time()

    def cpu(self, section: str) -> None:
        if self.prof is not None:
            self.prof.add(section, time.thread_time() - self._cpu)
            self._mark()

    def wait(self, section: str) -> None:
        if self.prof is not None:
            self.prof.add(section, time.perf_counter() - self._wall)
            self._mark()

