"""Link impairments: loss, burst loss, latency with jitter, duplication, partitions.

Every message a process receives passes through ``ImpairmentEngine.decide``;
the bus drops it (no delays returned) or delivers one copy per delay returned.

A rule is a map (docs/protocol.md, "Impairment rules"):
``id, src, dst, key, loss, burst{p_enter, p_exit, loss_bad, loss_good},
latency, jitter, duplicate, block``. The receiver keeps only the rules whose
``dst`` matches itself, so a message that no rule concerns costs one dict
lookup.

Two sources of randomness, chosen per run:
- lockstep: every draw is a hash of (seed, rule id, src, dst, key, seq, copy),
  so a rerun with the same seed drops, duplicates and delays exactly the same
  messages whatever the arrival order; delays are whole ticks.
- realtime: a numpy Generator seeded from (seed, receiver); delays in seconds.

This module is pure (no Zenoh).
"""

from __future__ import annotations

import fnmatch
import hashlib
import math
import struct
import zlib
from collections import Counter
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

# Messages of these kinds, from these roles, are never impaired: a partition must
# never block its own heal, nor a kill its confirmation. The world's clock (its barriers,
# holds and end of run) and events (run_ended, each process's bus_stats at exit) steer and
# account for the run rather than model a radio: a loss rule still in force at the end must
# not hide the end from the launcher or from a robot that should exit on it.
EXEMPT_KINDS = frozenset({"impairment", "process_control", "process_report", "barrier_ack", "fault", "world_control",
                          "monitor_status", "clock", "event"})
EXEMPT_ROLES = frozenset({"monitor", "supervisor", "cli", "node"})

RULE_FIELDS = ("id", "src", "dst", "key", "loss", "burst", "latency", "jitter", "duplicate", "block")
BURST_FIELDS = ("p_enter", "p_exit", "loss_bad", "loss_good")
OPS = ("set", "add", "remove", "clear")
MAX_DELAY = 1e6  # latency and jitter of a rule (the scenario schema reads it from here)
_DELAY_TEXT = f"{MAX_DELAY:.0e}".replace("e+0", "e")  # "1e6"

# How many rule-set versions (lockstep, by start tick) are kept for late messages.
_HISTORY = 16
_TICK_CACHE = 8192  # decide_tick's decisions kept (a repeat comes within a few ticks of the first copy)
_UNIT = 2.0 ** -53
_QUAD = struct.Struct("<4Q")


def is_exempt(kind: str, src: str) -> bool:
    return kind in EXEMPT_KINDS or src.split("/", 1)[0] in EXEMPT_ROLES


# --- rules -----------------------------------------------------------------
def _patterns(rule_id: str, name: str, value: Any) -> tuple[str, ...]:
    if value is None:
        return ("*",)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value:
        raise ValueError(f"impairment rule {rule_id!r} field {name!r}: expected a process name, a glob or a non-empty list of them, got {value!r}")
    for v in value:
        if not isinstance(v, str) or not v or len(v) > 256:
            raise ValueError(f"impairment rule {rule_id!r} field {name!r}: {v!r} is not a process name or glob (e.g. 'robot/r3', 'robot/*', 'r3')")
    return tuple(value)


def _probability(rule_id: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not 0.0 <= value <= 1.0:
        raise ValueError(f"impairment rule {rule_id!r} field {name!r}: {value!r} is not a probability; allowed values are numbers in [0, 1]")
    return float(value)


def _duration(rule_id: str, name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not 0.0 <= value <= MAX_DELAY:
        raise ValueError(f"impairment rule {rule_id!r} field {name!r}: {value!r}; allowed values are numbers in [0, {_DELAY_TEXT}] (ticks in lockstep, seconds in realtime)")
    return float(value)


def _name_matches(name: str, patterns: tuple[str, ...]) -> bool:
    # A bare robot id ('r3', 'r*') also names the robot process 'robot/r3'.
    bare = name[6:] if name.startswith("robot/") else None
    for p in patterns:
        if fnmatch.fnmatchcase(name, p) or (bare is not None and fnmatch.fnmatchcase(bare, p)):
            return True
    return False


def relative_key(key: str) -> str:
    """'swarm/<sid>/robot/r1/activity' -> 'robot/r1/activity' (rules and hashes never see the swarm id)."""
    if key.startswith("swarm/"):
        parts = key.split("/", 2)
        if len(parts) == 3:
            return parts[2]
    return key


@dataclass(frozen=True)
class Rule:
    """A validated impairment rule (see module doc). Built by :func:`validate_rule`."""

    id: str
    src: tuple[str, ...] = ("*",)
    dst: tuple[str, ...] = ("*",)
    key: str = "*"
    loss: float = 0.0
    burst: tuple[float, float, float, float] | None = None  # p_enter, p_exit, loss_bad, loss_good
    latency: float = 0.0
    jitter: float = 0.0
    duplicate: float = 0.0
    block: bool = False

    def matches_dst(self, receiver: str) -> bool:
        return _name_matches(receiver, self.dst)

    def matches(self, src: str, rel_key: str) -> bool:
        return _name_matches(src, self.src) and (self.key == "*" or fnmatch.fnmatchcase(rel_key, self.key))

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"id": self.id, "src": list(self.src), "dst": list(self.dst), "key": self.key}
        if self.loss:
            out["loss"] = self.loss
        if self.burst is not None:
            out["burst"] = dict(zip(BURST_FIELDS, self.burst))
        if self.latency:
            out["latency"] = self.latency
        if self.jitter:
            out["jitter"] = self.jitter
        if self.duplicate:
            out["duplicate"] = self.duplicate
        if self.block:
            out["block"] = True
        return out


def validate_rule(raw: Any, default_id: str = "") -> Rule:
    """A rule map -> Rule. Raises ValueError naming the rule, the field and the allowed values."""
    if isinstance(raw, Rule):
        return raw
    if not isinstance(raw, dict):
        raise ValueError(f"impairment rule: expected a map with fields {', '.join(RULE_FIELDS)}, got {type(raw).__name__}")
    rule_id = raw.get("id", default_id)
    if not isinstance(rule_id, str) or len(rule_id) > 128:
        raise ValueError(f"impairment rule field 'id': {rule_id!r}; allowed values are strings up to 128 characters")
    unknown = sorted(set(raw) - set(RULE_FIELDS))
    if unknown:
        raise ValueError(f"impairment rule {rule_id!r}: unknown field {unknown[0]!r}; allowed fields are {', '.join(RULE_FIELDS)}")
    key = raw.get("key", "*")
    if not isinstance(key, str) or not key or len(key) > 512:
        raise ValueError(f"impairment rule {rule_id!r} field 'key': {key!r}; allowed values are key globs like 'robot/*/activity' or '*'")
    burst = raw.get("burst")
    burst_t = None
    if burst is not None:
        if not isinstance(burst, dict):
            raise ValueError(f"impairment rule {rule_id!r} field 'burst': expected a map with {', '.join(BURST_FIELDS)}")
        extra = sorted(set(burst) - set(BURST_FIELDS))
        if extra:
            raise ValueError(f"impairment rule {rule_id!r} field 'burst.{extra[0]}': unknown; allowed fields are {', '.join(BURST_FIELDS)}")
        for need in ("p_enter", "p_exit"):
            if need not in burst:
                raise ValueError(f"impairment rule {rule_id!r} field 'burst.{need}': is required")
        burst_t = (
            _probability(rule_id, "burst.p_enter", burst["p_enter"]),
            _probability(rule_id, "burst.p_exit", burst["p_exit"]),
            _probability(rule_id, "burst.loss_bad", burst.get("loss_bad", 1.0)),
            _probability(rule_id, "burst.loss_good", burst.get("loss_good", 0.0)),
        )
    block = raw.get("block", False)
    if not isinstance(block, bool):
        raise ValueError(f"impairment rule {rule_id!r} field 'block': {block!r}; allowed values are true, false")
    return Rule(
        id=rule_id,
        src=_patterns(rule_id, "src", raw.get("src")),
        dst=_patterns(rule_id, "dst", raw.get("dst")),
        key=key,
        loss=_probability(rule_id, "loss", raw.get("loss", 0.0)),
        burst=burst_t,
        latency=_duration(rule_id, "latency", raw.get("latency", 0.0)),
        jitter=_duration(rule_id, "jitter", raw.get("jitter", 0.0)),
        duplicate=_probability(rule_id, "duplicate", raw.get("duplicate", 0.0)),
        block=block,
    )


def validate_rules(rules: Iterable[Any]) -> list[Rule]:
    """Validate every rule (all or nothing); rules without an id get 'rule<index>'."""
    if isinstance(rules, (str, bytes, dict)) or not isinstance(rules, Iterable):
        raise ValueError("impairment rules: expected a list of rule maps")
    return [validate_rule(r, f"rule{i}") for i, r in enumerate(rules)]


def partition_rules(rule_id: str, groups: Sequence[Sequence[str]], oneway: bool = False) -> list[dict]:
    """Rules that cut the swarm into `groups` (process names or robot ids).

    Members of different groups cannot hear each other; with ``oneway`` only the
    first group is deaf to the rest (the rest still hear it). Processes in no
    group are not affected. All rules share `rule_id`, so one heal removes them."""
    groups = [list(g) for g in groups]
    if len(groups) < 2 or any(not g for g in groups):
        raise ValueError(f"partition {rule_id!r} field 'groups': expected two or more non-empty lists of process names")
    receivers = groups[:1] if oneway else groups
    out = []
    for i, g in enumerate(receivers):
        others = [m for j, h in enumerate(groups) if j != i for m in h]
        out.append({"id": rule_id, "src": others, "dst": g, "block": True})
    return out


# --- the engine -------------------------------------------------------------
class ImpairmentEngine:
    """Decides, per received message, how many copies to deliver and after what delay.

    ``lockstep=True``: every draw is a seeded hash of (seed, rule id, src, dst, key,
    seq) and delays are whole ticks; otherwise a numpy Generator seeded from
    (seed, receiver) and delays in seconds.
    """

    def __init__(self, receiver: str, seed: int = 0, lockstep: bool = False, rules: list[dict] | None = None):
        self.receiver = receiver
        self.seed = int(seed)
        self.lockstep = lockstep
        # (start tick, all rules, rules whose dst is this receiver); newest last. In realtime
        # only the last entry is used; in lockstep a message of tick t uses the newest
        # version starting at or before t, so a change at tick t never touches an older
        # message still in flight.
        self._versions: list[tuple[int, list[Rule], list[Rule]]] = [(0, [], [])]
        self._cache: dict[tuple[int, str, str], tuple] = {}
        self._tick_cache: dict[tuple[str, str, int], tuple] = {}  # decide_tick's, by (src, key, tick)
        self._active = False
        self._burst_bad: dict[tuple, bool] = {}
        self.dropped_by_rule: Counter[str] = Counter()
        self.decisions = 0
        salt = zlib.crc32(receiver.encode())
        self._rng = np.random.default_rng([self.seed & (2**63 - 1), salt])
        self._uniforms: list[float] = []
        if rules:
            self.apply("set", list(rules))

    # --- rule changes ---------------------------------------------------------
    @property
    def rules(self) -> list[dict]:
        """The rules in force now (all of them, as maps), whatever their dst."""
        return [r.to_dict() for r in self._versions[-1][1]]

    def apply(self, op: str, rules: list[Any] | tuple = (), tick: int = 0) -> None:
        """set (replace all), add, remove (by id; rule maps or bare ids), clear.

        All rules are validated before anything changes. In lockstep the change holds
        for messages of tick >= `tick` (ImpairmentControl.tick)."""
        if op not in OPS:
            raise ValueError(f"impairment op {op!r}: allowed values are {', '.join(OPS)}")
        current = self._versions[-1][1]
        if op == "set":
            new = validate_rules(rules)
        elif op == "add":
            added = [validate_rule(r, f"rule{len(current) + i}") for i, r in enumerate(rules)]
            new = current + added
        elif op == "remove":
            ids = set()
            for r in rules:
                rid = r if isinstance(r, str) else (r.get("id") if isinstance(r, dict) else None)
                if not isinstance(rid, str):
                    raise ValueError(f"impairment op 'remove': {r!r} is not a rule id or a map with an 'id'")
                ids.add(rid)
            new = [r for r in current if r.id not in ids]
        else:
            new = []
        mine = [r for r in new if r.matches_dst(self.receiver)]
        start = int(tick) if self.lockstep else 0
        kept = [v for v in self._versions if v[0] < start][-(_HISTORY - 1):]
        self._versions = kept + [(start, new, mine)]
        self._cache.clear()
        # a decision of a tick the new version covers was made under the old one: draw it again
        self._tick_cache = {k: v for k, v in self._tick_cache.items() if k[2] < start}
        self._active = any(v[2] for v in self._versions)
        live_ids = {r.id for v in self._versions for r in v[2]}
        self._burst_bad = {k: v for k, v in self._burst_bad.items() if k[0] in live_ids}

    @property
    def active(self) -> bool:
        """False when no rule concerns this receiver: the bus then skips decide()."""
        return self._active

    # --- decisions ------------------------------------------------------------
    def _version(self, tick: int | None) -> int:
        if not self.lockstep or tick is None or len(self._versions) == 1:
            return len(self._versions) - 1
        for i in range(len(self._versions) - 1, -1, -1):
            if self._versions[i][0] <= tick:
                return i
        return 0

    def _matching(self, vi: int, src: str, key: str) -> tuple:
        ck = (vi, src, key)
        hit = self._cache.get(ck)
        if hit is None:
            rel = relative_key(key)
            found = []
            for r in self._versions[vi][2]:
                if r.matches(src, rel):
                    prefix = f"{self.seed}\x1f{r.id}\x1f{src}\x1f{self.receiver}\x1f{rel}\x1f".encode()
                    found.append((r, prefix))
            hit = tuple(found)
            if len(self._cache) > 50_000:
                self._cache.clear()
            self._cache[ck] = hit
        return hit

    def _hashed(self, prefix: bytes, seq: int, copy: int) -> tuple[float, float, float, float]:
        d = hashlib.blake2b(prefix + b"%d\x1f%d" % (seq, copy), digest_size=32).digest()
        a, b, c, e = _QUAD.unpack(d)
        return (a >> 11) * _UNIT, (b >> 11) * _UNIT, (c >> 11) * _UNIT, (e >> 11) * _UNIT

    def _drawn(self) -> tuple[float, float, float, float]:
        u = self._uniforms
        if len(u) < 4:
            u.extend(self._rng.random(4096).tolist())
        return u.pop(), u.pop(), u.pop(), u.pop()

    def decide(self, src: str, key: str, seq: int, now: float = 0.0, tick: int | None = None) -> list[float]:
        """Delays of the copies to deliver ([] = drop): whole ticks in lockstep, seconds otherwise.

        `tick` (lockstep) is the message's own tick when it has one: it picks the
        rule version in force for it. `now` is unused by the maths (delays are
        relative) and kept for callers."""
        vi = self._version(tick)
        if not self._versions[vi][2]:
            return [0.0]
        matched = self._matching(vi, src, key)
        if not matched:
            return [0.0]
        self.decisions += 1
        delays = [0.0]
        for rule, prefix in matched:
            if rule.block:
                self.dropped_by_rule[rule.id] += 1
                return []
            u_loss, u_burst, u_dup, u_jit = self._hashed(prefix, seq, 0) if self.lockstep else self._drawn()
            if rule.burst is not None:
                p_enter, p_exit, loss_bad, loss_good = rule.burst
                bk = (rule.id, src, key)
                bad = self._burst_bad.get(bk, False)
                # Transition first, then lose with the new state's probability; u_burst
                # drives the transition, u_loss the loss, so the two are independent.
                bad = (u_burst >= p_exit) if bad else (u_burst < p_enter)
                self._burst_bad[bk] = bad
                if u_loss < (loss_bad if bad else loss_good):
                    self.dropped_by_rule[rule.id] += 1
                    return []
            elif u_loss < rule.loss:
                self.dropped_by_rule[rule.id] += 1
                return []
            if rule.duplicate and u_dup < rule.duplicate:
                delays.append(delays[0])  # the copy has had the same delays so far
            if rule.latency or rule.jitter:
                for c in range(len(delays)):
                    u = u_jit if c == 0 else (self._hashed(prefix, seq, c)[3] if self.lockstep else self._drawn()[3])
                    delays[c] += rule.latency + rule.jitter * (2.0 * u - 1.0)
        if self.lockstep:
            return [float(max(0, math.floor(d + 0.5))) for d in delays]
        return [max(0.0, d) for d in delays]

    def decide_tick(self, src: str, key: str, tick: int) -> list[float]:
        """Lockstep, for a link that carries one message per tick (sensors, commands): the
        delays of `tick`'s message, drawn from the tick rather than the seq, and decided once
        per (src, key, tick). A resent or repeated message of a tick (a world resending
        sensors, a robot answering a repeated tick, a world restarted from its checkpoint)
        then fares as the first copy did, and a Gilbert-Elliott state steps once per tick."""
        ck = (src, key, tick)
        hit = self._tick_cache.get(ck)
        if hit is None:
            hit = self._tick_cache[ck] = tuple(self.decide(src, key, tick, tick=tick))
            if len(self._tick_cache) > _TICK_CACHE:
                oldest = tick - _TICK_CACHE // 4
                self._tick_cache = {k: v for k, v in self._tick_cache.items() if k[2] >= oldest}
        return list(hit)

    def stats(self) -> dict:
        return {"rules": len(self._versions[-1][1]), "rules_here": len(self._versions[-1][2]),
                "decisions": self.decisions, "dropped_by_rule": dict(self.dropped_by_rule)}
