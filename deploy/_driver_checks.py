"""The driver contract as checks over what a driver was seen to do (pure: no Zenoh).

`swarm check-driver` (deploy/_check_driver.py) plays the robot's agent against a
live driver through a fixed script of phases and records every sensors message
it hears; this module turns that record into one verdict per check. Keeping the
judgement here means every threshold is tested on made-up timelines in
milliseconds, and the shell only does input and output.

The script, in order (each phase begins when the previous one ends):

- ``wait``: the agent's token is up; it waits (bounded) for the first sensors message;
- ``listen``: the agent is alive and answers every sensors message with a stop;
  the rate, jitter and schema are judged over the phases that follow up to ``gap``;
- ``move``: it commands a small forward speed and turn; the first pose that moved
  gives the command-to-effect latency;
- ``stop``: it commands a stop; the robot must be still within ``stop_timeout``
  and stay still;
- ``move2`` then ``silence``: it moves the robot again, then sends nothing: the
  driver must stop by itself within ``command_timeout`` of the last command
  (the agent's safety timeout stops a robot whose sensors go quiet; this is the
  other direction: a robot whose agent goes quiet);
- ``move3`` then ``gap``: it moves the robot again and, while it moves, closes the
  agent's session (its liveliness token goes, as in a crash): the driver must be still
  within ``stop_timeout`` of the token's loss (``agent-gone``; an observer session,
  which holds no token, keeps listening). A driver that stops publishing while no agent
  is there is judged by where its robot is when sensors come back;
- ``restart``: a new session (the next incarnation: seqs above the old ones)
  declares the token again; sensors must come back within ``restart_timeout``;
- ``restart_move``: a move that must take effect within ``max_latency``;
- ``end``: a stop, then the check closes its session.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

PHASES = ("wait", "listen", "move", "stop", "move2", "silence", "move3", "gap", "restart", "restart_move", "end")
CHECKS = ("schema", "rate", "jitter", "latency", "stop", "silence", "liveliness", "agent-gone", "restart")


@dataclass(frozen=True)
class Limits:
    """What the driver is held to. Times are wall seconds."""

    rate_hz: float = 10.0  # the declared sensor rate
    rate_tolerance: float = 0.1  # measured mean rate within +-10 percent of it
    # p90 of |interval - mean interval| / mean interval: a steady driver with a missed
    # deadline now and then passes; one whose every period wanders does not
    jitter_tolerance: float = 0.4
    max_latency: float = 0.5  # first command -> first sensed pose that moved
    stop_timeout: float = 0.5  # stop command -> still
    command_timeout: float = 1.0  # last command -> still, when commands cease
    restart_timeout: float = 5.0  # the agent's new token -> sensors again
    position_noise: float = 1e-3  # a pose change within these counts as still
    heading_noise: float = 1e-3
    min_messages: int = 5  # fewer sensors messages than this in a phase proves nothing
    speed: float = 10.0  # the test speed, distance per tick: what a robot may cover before it stops


@dataclass
class Sample:
    """One sensors message as it arrived: `t` wall seconds (monotonic), `phase` of the
    script then, and either the decoded fields or the reason decoding failed."""

    t: float
    phase: str
    robot: str = ""
    tick: int = -1
    pose: tuple[float, float, float] | None = None
    error: str | None = None


@dataclass
class Observation:
    robot: str
    samples: list[Sample] = field(default_factory=list)
    phase_starts: dict[str, float] = field(default_factory=dict)  # phase -> wall time it began
    last_command: dict[str, float] = field(default_factory=dict)  # phase -> wall time of its last command
    # driver-side liveliness: (t, process name, alive); tokens present at the start come first
    tokens: list[tuple[float, str, bool]] = field(default_factory=list)
    finished: float = 0.0  # wall time the script ended


@dataclass
class CheckResult:
    name: str
    passed: bool
    detail: str
    value: float | None = None
    limit: float | None = None

    def to_json(self) -> dict:
        return asdict(self)


# --- small named pieces -------------------------------------------------------
def angle_difference(a: float, b: float) -> float:
    """b - a wrapped into [-pi, pi)."""
    return (b - a + math.pi) % (2 * math.pi) - math.pi


def moved(a: tuple, b: tuple, limits: Limits) -> bool:
    """Whether pose b differs from pose a by more than the still-noise."""
    return (math.hypot(b[0] - a[0], b[1] - a[1]) > limits.position_noise
            or abs(angle_difference(a[2], b[2])) > limits.heading_noise)


def percentile(values: list[float], q: float) -> float:
    """The q-quantile (0..1) by linear interpolation; values non-empty."""
    s = sorted(values)
    pos = q * (len(s) - 1)
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(s) - 1)
    return s[lo] + (s[hi] - s[lo]) * (pos - lo)


def _span(obs: Observation, first: str, until: str) -> tuple[float, float]:
    start = obs.phase_starts.get(first, math.inf)
    end = obs.phase_starts.get(until, obs.finished)
    return start, end


def _valid(obs: Observation, start: float, end: float) -> list[Sample]:
    return [s for s in obs.samples if s.error is None and s.pose is not None and start <= s.t < end]


def settle_time(samples: list[Sample], limits: Limits) -> float | None:
    """The arrival time of the sample from which on every later one is still; None when
    the last two still differ (never settled) or there are fewer than two samples."""
    if len(samples) < 2 or moved(samples[-2].pose, samples[-1].pose, limits):
        return None
    k = len(samples) - 1
    while k > 0 and not moved(samples[k - 1].pose, samples[k].pose, limits):
        k -= 1
    return samples[k].t


def first_effect(samples: list[Sample], reference: tuple, limits: Limits) -> float | None:
    """Arrival time of the first sample whose pose moved from `reference`."""
    for s in samples:
        if moved(reference, s.pose, limits):
            return s.t
    return None


# --- the checks ---------------------------------------------------------------
def check_schema(obs: Observation, limits: Limits) -> CheckResult:
    bad = [s for s in obs.samples if s.error is not None]
    valid = [s for s in obs.samples if s.error is None]
    wrong_robot = [s for s in valid if s.robot != obs.robot]
    backwards = sum(1 for a, b in zip(valid, valid[1:]) if b.tick <= a.tick and b.phase == a.phase)
    problems = []
    if bad:
        reasons = sorted({s.error for s in bad})
        problems.append(f"{len(bad)} of {len(obs.samples)} messages invalid ({'; '.join(reasons[:3])})")
    if wrong_robot:
        problems.append(f"{len(wrong_robot)} messages name robot {wrong_robot[0].robot!r}, not {obs.robot!r}")
    if backwards:
        problems.append(f"{backwards} messages did not advance the tick")
    if len(valid) < limits.min_messages:
        problems.append(f"only {len(valid)} valid messages")
    if problems:
        return CheckResult("schema", False, "; ".join(problems), float(len(bad)), 0.0)
    return CheckResult("schema", True, f"{len(valid)} messages valid, ticks increasing", 0.0, 0.0)


def _intervals(obs: Observation) -> list[float]:
    # every arrival counts, invalid ones too: timing is judged apart from content
    start, end = _span(obs, "listen", "gap")
    ts = [s.t for s in obs.samples if start <= s.t < end]
    return [b - a for a, b in zip(ts, ts[1:])]


def check_rate(obs: Observation, limits: Limits) -> CheckResult:
    iv = _intervals(obs)
    if len(iv) + 1 < limits.min_messages:
        return CheckResult("rate", False, f"only {len(iv) + 1} sensors messages before the restart", None, limits.rate_hz)
    rate = len(iv) / sum(iv) if sum(iv) > 0 else math.inf
    ok = abs(rate - limits.rate_hz) <= limits.rate_tolerance * limits.rate_hz
    return CheckResult("rate", ok, f"{rate:.2f} Hz measured, {limits.rate_hz:g} Hz declared "
                       f"(+-{100 * limits.rate_tolerance:g}%)", rate, limits.rate_hz)


def check_jitter(obs: Observation, limits: Limits) -> CheckResult:
    iv = _intervals(obs)
    if len(iv) < limits.min_messages:
        return CheckResult("jitter", False, f"only {len(iv)} intervals", None, limits.jitter_tolerance)
    mean = sum(iv) / len(iv)
    jitter = percentile([abs(x - mean) / mean for x in iv], 0.9)
    ok = jitter <= limits.jitter_tolerance
    return CheckResult("jitter", ok, f"p90 |interval - mean| = {100 * jitter:.0f}% of the mean interval "
                       f"{1000 * mean:.1f} ms (limit {100 * limits.jitter_tolerance:g}%)", jitter, limits.jitter_tolerance)


def _effect_latency(obs: Observation, phase: str, until: str, limits: Limits) -> tuple[float | None, str]:
    start, end = _span(obs, phase, until)
    before = [s for s in obs.samples if s.error is None and s.pose is not None and s.t < start]
    during = _valid(obs, start, end)
    if not before:
        return None, f"no sensors before the {phase} phase to compare with"
    if len(during) < 2:
        return None, f"{len(during)} sensors messages during {phase}"
    t = first_effect(during, before[-1].pose, limits)
    if t is None:
        return None, f"the pose did not change during {phase} ({end - start:.1f} s of commands)"
    return t - start, ""


def check_latency(obs: Observation, limits: Limits) -> CheckResult:
    lat, why = _effect_latency(obs, "move", "stop", limits)
    if lat is None:
        return CheckResult("latency", False, why, None, limits.max_latency)
    ok = lat <= limits.max_latency
    return CheckResult("latency", ok, f"first command -> pose moved in {1000 * lat:.0f} ms "
                       f"(limit {1000 * limits.max_latency:.0f} ms)", lat, limits.max_latency)


def _still_within(obs: Observation, name: str, phase: str, until: str, since: float | None, limit: float,
                  what: str, limits: Limits) -> CheckResult:
    start, end = _span(obs, phase, until)
    during = _valid(obs, start, end)
    if since is None:
        return CheckResult(name, False, f"the script sent no command before {phase}", None, limit)
    if len(during) < limits.min_messages:
        return CheckResult(name, False, f"only {len(during)} sensors messages during {phase}", None, limit)
    t = settle_time(during, limits)
    if t is None:
        return CheckResult(name, False, f"still moving {end - since:.2f} s after {what}", None, limit)
    took = max(0.0, t - since)
    ok = took <= limit
    return CheckResult(name, ok, f"still {took:.2f} s after {what} (limit {limit:g} s)", took, limit)


def check_stop(obs: Observation, limits: Limits) -> CheckResult:
    return _still_within(obs, "stop", "stop", "move2", obs.phase_starts.get("stop"), limits.stop_timeout,
                         "the first stop command", limits)


def check_silence(obs: Observation, limits: Limits) -> CheckResult:
    return _still_within(obs, "silence", "silence", "move3", obs.last_command.get("move2"), limits.command_timeout,
                         "the last command", limits)


def check_liveliness(obs: Observation, limits: Limits) -> CheckResult:
    # tokens already declared arrive (as history) a moment after the watch begins
    start = obs.phase_starts.get("move", obs.finished)
    present_at_start = {n for t, n, alive in obs.tokens if alive and t <= start}
    lost = sorted({n for t, n, alive in obs.tokens if not alive and n in present_at_start})
    if not present_at_start:
        return CheckResult("liveliness", False, "no driver liveliness token (alive/driver/<id> or alive/world) "
                           "during the listen phase")
    if lost:
        return CheckResult("liveliness", False, f"token {', '.join(lost)} went away during the test")
    return CheckResult("liveliness", True, f"token {', '.join(sorted(present_at_start))} present throughout")


def check_agent_gone(obs: Observation, limits: Limits) -> CheckResult:
    """The robot is still within stop_timeout of its agent's token going away while it moved."""
    gone = obs.phase_starts.get("gap")
    if gone is None:
        return CheckResult("agent-gone", False, "the script did not reach the agent's exit", None, limits.stop_timeout)
    end = obs.phase_starts.get("restart", obs.finished)
    during = _valid(obs, gone, end)
    if len(during) >= limits.min_messages:
        t = settle_time(during, limits)
        if t is None:
            return CheckResult("agent-gone", False, f"still moving {end - gone:.2f} s after the agent's token went away",
                               None, limits.stop_timeout)
        took = max(0.0, t - gone)
        return CheckResult("agent-gone", took <= limits.stop_timeout, f"still {took:.2f} s after the agent's token "
                           f"went away (limit {limits.stop_timeout:g} s)", took, limits.stop_timeout)
    # a driver that falls silent without its agent: judge by where the robot is when it speaks again
    before = [s for s in obs.samples if s.error is None and s.pose is not None and s.t < gone]
    after = _valid(obs, end, obs.finished)
    if not before or not after:
        return CheckResult("agent-gone", False, f"{len(during)} sensors messages after the agent's token went away and "
                           "none after it came back: nothing tells whether the robot stopped", None, limits.stop_timeout)
    a, b = before[-1].pose, after[0].pose
    covered = math.hypot(b[0] - a[0], b[1] - a[1])
    # at the test speed for stop_timeout, one tick more for the new token's first command
    allowed = limits.speed * (limits.rate_hz * limits.stop_timeout + 1) + limits.position_noise
    return CheckResult("agent-gone", covered <= allowed, f"moved {covered:.1f} while its agent was gone and its sensors "
                       f"silent (at most {allowed:.1f}: --speed for --stop-timeout)", covered, allowed)


def check_restart(obs: Observation, limits: Limits) -> CheckResult:
    up = obs.phase_starts.get("restart")
    if up is None:
        return CheckResult("restart", False, "the script did not reach the restart", None, limits.restart_timeout)
    back = _valid(obs, up, obs.finished)
    if not back:
        return CheckResult("restart", False, f"no sensors within {limits.restart_timeout:g} s of the agent's "
                           "new liveliness token", None, limits.restart_timeout)
    resumed = back[0].t - up
    if resumed > limits.restart_timeout:
        return CheckResult("restart", False, f"sensors resumed {resumed:.2f} s after the new token "
                           f"(limit {limits.restart_timeout:g} s)", resumed, limits.restart_timeout)
    lat, why = _effect_latency(obs, "restart_move", "end", limits)
    if lat is None:
        return CheckResult("restart", False, f"sensors resumed after {resumed:.2f} s, but {why}", resumed,
                           limits.restart_timeout)
    if lat > limits.max_latency:
        return CheckResult("restart", False, f"the new incarnation's command took {1000 * lat:.0f} ms to act "
                           f"(limit {1000 * limits.max_latency:.0f} ms)", resumed, limits.restart_timeout)
    return CheckResult("restart", True, f"sensors resumed {resumed:.2f} s after the new token; its commands act "
                       f"in {1000 * lat:.0f} ms", resumed, limits.restart_timeout)


_CHECK_FUNCTIONS = {
    "schema": check_schema, "rate": check_rate, "jitter": check_jitter, "latency": check_latency,
    "stop": check_stop, "silence": check_silence, "liveliness": check_liveliness, "agent-gone": check_agent_gone,
    "restart": check_restart,
}


def evaluate(obs: Observation, limits: Limits) -> list[CheckResult]:
    return [_CHECK_FUNCTIONS[name](obs, limits) for name in CHECKS]


def report(obs: Observation, limits: Limits, results: list[CheckResult]) -> dict:
    """The machine-readable report (`--json`)."""
    return {
        "robot": obs.robot,
        "passed": all(r.passed for r in results),
        "failed": [r.name for r in results if not r.passed],
        "checks": [r.to_json() for r in results],
        "limits": asdict(limits),
        "messages": {"sensors": len(obs.samples), "invalid": sum(1 for s in obs.samples if s.error is not None)},
        "phases": {p: round(t - obs.phase_starts.get("listen", t), 3) for p, t in obs.phase_starts.items()},
    }
