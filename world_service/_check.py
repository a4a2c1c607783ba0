"""check_world: a conformance check for World implementations, in the spirit of
Gymnasium's check_env. It resets the world (more than once); leave it reset after."""

from __future__ import annotations

import msgspec
import numpy as np
from swarm_bus import Command, Sensors, Truth, decode, encode


class WorldCheckError(AssertionError):
    """A World broke its contract; the message says which rule."""


def _require(ok: bool, rule: str) -> None:
    if not ok:
        raise WorldCheckError(f"check_world: {rule}")


def _wire(msg) -> dict:
    """The message as it goes over the wire (envelope seq/src aside)."""
    back = decode(encode(msg))
    _require(type(back) is type(msg), f"{type(msg).__name__} decodes as {type(back).__name__}")
    a, b = msg.to_fields(), back.to_fields()
    _require(_same(a, b), f"{type(msg).__name__} does not survive an encode/decode round trip: {a} != {b}")
    return b


def _same(a, b) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return float(a) == float(b)
    return a == b


def _check_observation(world, truth, sensors, where: str) -> None:
    _require(isinstance(truth, Truth), f"{where}: truth is a {type(truth).__name__}, not a swarm_bus.Truth")
    _require(isinstance(sensors, dict), f"{where}: sensors must be a dict robot id -> Sensors")
    _require(truth.tick == world.tick, f"{where}: Truth.tick {truth.tick} != world.tick {world.tick}")
    _require(list(truth.robot_ids) == list(world.possible_agents), f"{where}: Truth.robot_ids must be possible_agents")
    n = len(world.possible_agents)
    _require(len(truth.poses) == n and len(truth.alive) == n and len(truth.observing) == n,
             f"{where}: Truth.poses/alive/observing need one entry per robot")
    alive = [rid for rid, a in zip(truth.robot_ids, truth.alive) if a]
    _require(alive == list(world.agents), f"{where}: Truth.alive {alive} disagrees with world.agents {world.agents}")
    _require(set(world.agents) <= set(world.possible_agents), f"{where}: agents must be a subset of possible_agents")
    _require(set(sensors) == set(world.agents),
             f"{where}: sensors must go to exactly the alive robots; got {sorted(sensors)}, alive {sorted(world.agents)}")
    for i, (rid, a) in enumerate(zip(truth.robot_ids, truth.alive)):
        if not a:
            _require(truth.observing[i] == [], f"{where}: dead robot {rid} observes targets in Truth")
        for j in truth.observing[i]:
            _require(0 <= j < len(truth.targets), f"{where}: Truth.observing[{i}] has target index {j} out of range")
    _wire(truth)
    truth_fields = {f.name for f in msgspec.structs.fields(Truth)} - {f.name for f in msgspec.structs.fields(Sensors)}
    for rid, s in sensors.items():
        _require(isinstance(s, Sensors), f"{where}: sensors[{rid!r}] is a {type(s).__name__}, not Sensors")
        _require(s.robot == rid and s.tick == world.tick, f"{where}: sensors[{rid!r}] names robot {s.robot!r} tick {s.tick}")
        leaked = [k for k in truth_fields if hasattr(s, k)]
        _require(not leaked, f"{where}: sensors of {rid} carry ground-truth fields {leaked}")
        # readings are bounded by the robot's own range: nothing beyond it can be known
        for kind, offsets in (("targets", s.targets), ("robots", s.robots)):
            for dx, dy in offsets:
                _require(np.hypot(dx, dy) <= s.sensing_range * (1 + 1e-9) + 1e-9,
                         f"{where}: {rid} senses {kind} beyond its range {s.sensing_range}")
        _require(len(s.targets) <= len(truth.targets), f"{where}: {rid} senses more targets than exist")
        for ring in (s.target_ring, s.robot_ring):
            _require(all(0 <= v <= s.sensing_range * (1 + 1e-9) for v in ring), f"{where}: {rid} ring values out of [0, range]")
        _wire(s)


def _random_commands(world, rng: np.random.Generator, tick: int) -> dict[str, Command]:
    out = {}
    for rid in world.agents:
        out[rid] = Command(robot=rid, tick=tick, speed=float(rng.uniform(-100, 100)),
                           turn_rate=float(rng.uniform(-4, 4)),
                           box_action=str(rng.choice(["none", "push", "push", "goto_left", "goto_right"])))
    return out


def _trace(world, seed: int, steps: int) -> list[tuple[dict, dict]]:
    rng = np.random.default_rng(12345)
    truth, sensors = world.reset(seed)
    _require(world.tick == 0 and truth.tick == 0, "reset must return the observation of tick 0")
    _check_observation(world, truth, sensors, "reset")
    out = [(truth.to_fields(), {k: v.to_fields() for k, v in sensors.items()})]
    for t in range(steps):
        truth, sensors = world.step(_random_commands(world, rng, world.tick))
        _require(world.tick == t + 1, f"step must advance world.tick by one (got {world.tick} after {t + 1} steps)")
        _check_observation(world, truth, sensors, f"step {t + 1}")
        out.append((truth.to_fields(), {k: v.to_fields() for k, v in sensors.items()}))
    return out


def check_world(world, seed: int = 0, steps: int = 12) -> None:
    """Raise WorldCheckError (an AssertionError) naming the first broken rule."""
    for attr in ("possible_agents", "agents", "reset", "step", "set_alive", "replace_body", "degrade", "restore", "tick"):
        _require(hasattr(world, attr), f"a World needs {attr!r}")
    pa = list(world.possible_agents)
    _require(len(pa) == len(set(pa)) and all(isinstance(r, str) for r in pa), "possible_agents must be unique strings")
    a = _trace(world, seed, steps)
    b = _trace(world, seed, steps)
    _require(_same(a, b), "the same seed and commands must give the same trajectory (reset is not deterministic)")
    _require(list(world.possible_agents) == pa, "possible_agents must not change")
    if not pa:
        return
    # a robot that dies stays where it is, gets no sensors, and comes back with its body
    world.reset(seed)
    victim = pa[0]
    world.step({})
    world.set_alive(victim, False)
    truth, sensors = world.observe() if hasattr(world, "observe") else world.step({})
    _require(victim not in world.agents, "set_alive(False) must remove the robot from agents")
    _require(victim not in sensors, "a dead robot must get no sensors")
    pose = truth.poses[0]
    for t in range(3):
        truth, sensors = world.step({victim: Command(robot=victim, tick=world.tick, speed=50.0, turn_rate=1.0)})
        _check_observation(world, truth, sensors, f"dead robot, step {t}")
        _require(truth.alive[0] is False, "Truth.alive must be False for a dead robot")
        _require(_same(truth.poses[0], pose), "a dead body must stay where it is")
    world.set_alive(victim, True)
    truth, sensors = world.step({})
    _require(victim in sensors and victim in world.agents, "set_alive(True) must bring the robot back")
    body = world.body(victim) if hasattr(world, "body") else None
    world.degrade(victim, {"max_speed": 0.0})
    world.restore(victim)
    if body is not None:
        _require(world.body(victim) == body, "restore must give back the body as it was")
    try:
        world.degrade(victim, {"no_such_param": 1})
    except ValueError:
        pass
    else:
        raise WorldCheckError("check_world: degrade must reject unknown params with ValueError")
    world.reset(seed)
