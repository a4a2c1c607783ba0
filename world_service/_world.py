"""World: the message-level API over the cores (PettingZoo's agent names; the real
ParallelEnv, with rewards and spaces, is world_service.rl).

``make_world(scenario)`` builds a CMOMMT or box-pushing world. ``reset(seed)``
and ``step(commands)`` return ``(Truth, {robot_id: Sensors})`` for the new tick,
using the swarm_bus message classes, so that the service, ``swarm sim`` and
training code all see exactly what goes over the wire. No Zenoh here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from swarm_bus import BoxSensing, BoxTruth, Command, Scenario, Sensors, Truth
from swarm_bus import MAX_DEGRADE

from ._boxpush import BoxPushCore
from ._cmommt import CmommtCore, CmommtParams, Readings

# Capability faults the world accepts (World.degrade); value checks per name.
DEGRADE_PARAMS = ("max_speed", "max_turn_rate", "push_strength", "sensing_range", "sensor_noise_range",
                  "sensor_miss_probability", "stuck")


def _check_degrade(params: dict) -> dict:
    if not isinstance(params, dict):
        raise ValueError(f"degrade params must be a map, got {type(params).__name__}")
    out = {}
    for k, v in params.items():
        if k not in DEGRADE_PARAMS:
            raise ValueError(f"degrade param {k!r} is not known; allowed: {', '.join(DEGRADE_PARAMS)}")
        if k == "stuck":
            if not isinstance(v, bool):
                raise ValueError(f"degrade param 'stuck' must be true or false, got {v!r}")
        else:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not 0 <= v <= MAX_DEGRADE:
                raise ValueError(f"degrade param {k!r} must be a number in [0, {MAX_DEGRADE:g}], got {v!r}")
            if k == "sensor_miss_probability" and v > 1:
                raise ValueError(f"degrade param 'sensor_miss_probability' must be in [0, 1], got {v!r}")
            v = float(v)
        out[k] = v
    return out


def msgpack_errors() -> type:
    import msgpack

    return msgpack.UnpackException


# per-robot capabilities of the CMOMMT core: World._apply_body sets them from the bodies and degradations
BODY_ARRAYS = ("max_speed", "max_turn_rate", "sensing_range", "sensor_noise_range", "sensor_miss_probability", "stuck")


def _CoreWithoutParams(core) -> dict:
    """The CMOMMT core's fields for a snapshot, its parameters and capability arrays left out:
    they follow from the scenario, which the resuming world is built from, and from the
    bodies and degradations the world stores."""
    fields = core.__getstate__()
    fields.pop("params", None)
    for name in BODY_ARRAYS:
        fields.pop(name, None)
    return {"_params_from_world": True, "fields": fields}


def _core_from_fields(cls: type, fields: dict, params, fresh) -> Any:
    core = cls.__new__(cls)
    # filled by World._apply_body on load; the fresh core's arrays give their shapes and types
    core.__setstate__(dict({name: getattr(fresh, name).copy() for name in BODY_ARRAYS}, **fields, params=params))
    return core


class World:
    """Base of both worlds. Robots are scenario.robot_ids (possible_agents, fixed);
    ``agents`` are those alive now."""

    kind = ""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.possible_agents: list[str] = list(scenario.robot_ids)
        self._index = {rid: i for i, rid in enumerate(self.possible_agents)}
        self._specs = scenario.robots
        self._body_name = [r.body for r in self._specs]
        self._degraded: list[dict] = [{} for _ in self._specs]
        self._alive = [True] * len(self._specs)
        self._last: dict[str, Command] = {}
        self.tick = 0
        self.seed = scenario.seed
        self._cache: tuple[Truth, dict[str, Sensors]] | None = None
        self.commands_missing: dict[str, int] = {rid: 0 for rid in self.possible_agents}

    # --- the API -----------------------------------------------------------
    @property
    def agents(self) -> list[str]:
        return [rid for rid, a in zip(self.possible_agents, self._alive) if a]

    @property
    def time(self) -> float:
        return self.tick * self.scenario.tick_seconds

    def reset(self, seed: int) -> tuple[Truth, dict[str, Sensors]]:
        self.seed = int(seed)
        self.tick = 0
        self._last.clear()
        self._alive = [True] * len(self._specs)
        for i in range(len(self._specs)):
            self._apply_body(i)
        self._reset_core(self.seed)
        # A robot a join fault starts later is a possible agent without a body in the world yet.
        for rid in self.scenario.joining_ids:
            self._alive[self._index[rid]] = False
            self._set_alive_core(self._index[rid], False)
        self._cache = None
        return self.observe()

    def step(self, commands: dict[str, Command]) -> tuple[Truth, dict[str, Sensors]]:
        """Advance one tick. Robots missing from `commands` hold their last command or
        stop (world.on_missing_command); commands of dead or unknown robots are ignored."""
        hold = self.scenario.world["on_missing_command"] == "hold"
        resolved: list[Command | None] = []
        for rid, alive in zip(self.possible_agents, self._alive):
            cmd = commands.get(rid) if alive else None
            if alive and cmd is None:
                self.commands_missing[rid] += 1
                cmd = self._last.get(rid) if hold else None
                held = True
            else:
                held = False
            if cmd is not None and not held:
                self._last[rid] = cmd
            resolved.append((cmd, held))  # type: ignore[arg-type]
        self._step_core(resolved)  # type: ignore[arg-type]
        self.tick += 1
        self._cache = None
        return self.observe()

    def observe(self) -> tuple[Truth, dict[str, Sensors]]:
        """Truth and sensors of the current tick (cached until the world changes)."""
        if self._cache is None:
            self._cache = self._observe_core()
        return self._cache

    def set_alive(self, robot_id: str, alive: bool) -> None:
        i = self._i(robot_id)
        if self._alive[i] != bool(alive):
            self._alive[i] = bool(alive)
            if not alive:
                self._last.pop(robot_id, None)
            self._set_alive_core(i, bool(alive))
            self._cache = None

    def drop_command(self, robot_id: str) -> None:
        """The body holds no command now: the agent process that gave its last one is gone (a
        restart or replace). The world service gets the same from the old process's liveliness
        loss, so a body whose new agent has no command yet (no sensors delivered) holds nothing."""
        self._last.pop(robot_id, None)

    def place(self, robot_id: str, pose) -> None:
        """Put the body of `robot_id` at `pose` [x, y, heading] in the world's frame: an
        external body (robots[].external) is where its driver says, not where physics took it.
        Its sensing and its teammates' of it follow from there."""
        x, y, heading = (float(v) for v in pose)
        self._place_core(self._i(robot_id), x, y, heading)
        self._cache = None

    def replace_body(self, robot_id: str, body_name: str) -> None:
        i = self._i(robot_id)
        if body_name not in self.scenario.bodies:
            raise ValueError(f"body {body_name!r} is not in the scenario; bodies: {', '.join(sorted(self.scenario.bodies))}")
        self._body_name[i] = body_name
        self._degraded[i] = {}
        self._apply_body(i)
        self._cache = None

    def degrade(self, robot_id: str, params: dict) -> None:
        i = self._i(robot_id)
        self._degraded[i].update(_check_degrade(params))
        self._apply_body(i)
        self._cache = None

    def restore(self, robot_id: str) -> None:
        i = self._i(robot_id)
        self._degraded[i] = {}
        self._apply_body(i)
        self._cache = None

    # --- checkpoints -------------------------------------------------------
    # What the scenario fixes (and the observe() cache, rebuilt from the readings sensed
    # again from the state and the tick's held draws) is not stored: load_snapshot() goes into a world made from the
    # same scenario.
    _NOT_STORED = ("scenario", "_specs", "_index", "possible_agents", "params", "_cache",
                   "_speed", "_turn")  # the last two: per-step scratch arrays of the CMOMMT world

    def snapshot(self) -> bytes:
        """The world's whole mutable state (tick, bodies, degradations, liveness, last
        commands, positions, every random stream's position) as bytes for ``load_snapshot``
        (versioned msgpack, see _state; never a pickle)."""
        from ._state import STATE_VERSION, MessageMap, pack

        state = {k: v for k, v in self.__dict__.items() if k not in self._NOT_STORED}
        if "core" in state and hasattr(state["core"], "params"):
            state["core"] = _CoreWithoutParams(state["core"])
        if isinstance(state.get("_readings"), Readings):
            # the rest is sensed again on load (BatchedCmommt.sense): it was 14.6 of 37 kB at 100 robots
            state["_readings"] = {"_believed": state["_readings"].believed}
        state["_last"] = MessageMap(self._last)
        return pack({"state_version": STATE_VERSION, "kind": self.kind, "robots": self.possible_agents, "state": state})

    def load_snapshot(self, blob: bytes) -> None:
        """Continue from a ``snapshot`` of a world of the same scenario: stepping on with the
        same commands gives exactly what the snapshotted world would have given. Raises
        ValueError for a snapshot of another world, version or format."""
        from ._state import STATE_VERSION, StateError, unpack

        try:
            data = unpack(blob)
        except (StateError, ValueError, TypeError, KeyError, msgpack_errors()) as e:
            raise ValueError(f"not a world snapshot of this version ({type(e).__name__}: {e})") from None
        if not isinstance(data, dict) or data.get("state_version") != STATE_VERSION:
            got = data.get("state_version") if isinstance(data, dict) else None
            raise ValueError(f"world snapshot version {got!r}; this world reads version {STATE_VERSION}")
        if data.get("kind") != self.kind or data.get("robots") != self.possible_agents:
            raise ValueError(f"snapshot of a {data.get('kind')!r} world with robots {data.get('robots')}, "
                             f"not of this {self.kind!r} world with robots {self.possible_agents}")
        state = data["state"]
        core = state.get("core")
        if isinstance(core, dict) and core.get("_params_from_world"):  # see _CoreWithoutParams
            state["core"] = _core_from_fields(type(self.core), core["fields"], self.params, self.core)
        readings = state.get("_readings")
        believed = readings.get("_believed") if isinstance(readings, dict) else None  # see snapshot()
        if believed is not None and (not isinstance(believed, np.ndarray) or believed.shape != (1, len(self._specs), 3)):
            raise ValueError(f"believed poses of shape {getattr(believed, 'shape', None)}, not (1, {len(self._specs)}, 3)")
        before = dict(self.__dict__)
        self.__dict__.update(state)
        try:
            if isinstance(core, dict) and core.get("_params_from_world"):
                for i in range(len(self._specs)):
                    self._apply_body(i)
            if believed is not None:
                self._readings = self.core.sense(believed.astype(float, copy=False))
        except (ValueError, TypeError, KeyError, IndexError, AttributeError) as e:  # a file is input: the world stays as it was
            self.__dict__.clear()
            self.__dict__.update(before)
            raise ValueError(f"the world state does not fit this scenario ({type(e).__name__}: {e})") from None
        self._cache = None

    def body(self, robot_id: str) -> dict:
        """The body in force for a robot: its type's parameters with any degradation applied."""
        i = self._i(robot_id)
        return self._effective(i)

    def body_name(self, robot_id: str) -> str:
        return self._body_name[self._i(robot_id)]

    # --- helpers -----------------------------------------------------------
    def _i(self, robot_id: str) -> int:
        try:
            return self._index[robot_id]
        except KeyError:
            raise KeyError(f"robot {robot_id!r} is not in this world (robots: {', '.join(self.possible_agents)})") from None

    def _effective(self, i: int) -> dict:
        w = self.scenario.world
        b = dict(self.scenario.bodies[self._body_name[i]])
        b.setdefault("sensor_noise_range", -1.0)
        b.setdefault("sensor_miss_probability", -1.0)
        if b["sensing_range"] < 0:
            b["sensing_range"] = w["sensing_range"]
        if b["sensor_noise_range"] < 0:
            b["sensor_noise_range"] = w["sensor_noise_range"]
        if b["sensor_miss_probability"] < 0:
            b["sensor_miss_probability"] = w["sensor_miss_probability"]
        b["stuck"] = False
        b.update(self._degraded[i])
        return b

    def _reset_core(self, seed: int) -> None:
        raise NotImplementedError

    def _step_core(self, commands: list) -> None:
        raise NotImplementedError

    def _observe_core(self) -> tuple[Truth, dict[str, Sensors]]:
        raise NotImplementedError

    def _apply_body(self, i: int) -> None:
        raise NotImplementedError

    def _set_alive_core(self, i: int, alive: bool) -> None:
        raise NotImplementedError

    def _place_core(self, i: int, x: float, y: float, heading: float) -> None:
        raise ValueError(f"a {self.kind} world has no external bodies")


class CmommtWorld(World):
    kind = "cmommt"

    def __init__(self, scenario: Scenario):
        super().__init__(scenario)
        self.params = CmommtParams.from_world_table(scenario.world, len(self.possible_agents))
        self.core = CmommtCore(self.params)
        self._speed = np.zeros((1, self.core.m))
        self._turn = np.zeros((1, self.core.m))
        self._readings = None

    def _reset_core(self, seed: int) -> None:
        self.core.alive[:] = True
        self.core.alive_changed()
        self._readings = self.core.reset(seed, [r.start for r in self._specs])

    def _apply_body(self, i: int) -> None:
        b = self._effective(i)
        c = self.core
        c.max_speed[0, i] = b["max_speed"]
        c.max_turn_rate[0, i] = b["max_turn_rate"]
        c.sensing_range[0, i] = b["sensing_range"]
        c.sensor_noise_range[0, i] = b["sensor_noise_range"]
        c.sensor_miss_probability[0, i] = b["sensor_miss_probability"]
        c.stuck[0, i] = b["stuck"]
        self._readings = None

    def _set_alive_core(self, i: int, alive: bool) -> None:
        self.core.alive[0, i] = alive
        self.core.alive_changed()
        self._readings = None

    def _place_core(self, i: int, x: float, y: float, heading: float) -> None:
        c = self.core
        c.robot_pos[0, i] = complex(x, y)
        c.robot_heading[0, i] = heading
        self._readings = None

    def _step_core(self, commands: list) -> None:
        speed, turn = self._speed, self._turn
        for i, (cmd, _held) in enumerate(commands):
            if cmd is None:
                speed[0, i] = turn[0, i] = 0.0
            else:
                speed[0, i] = cmd.speed
                turn[0, i] = cmd.turn_rate
        self._readings = self.core.step(speed, turn)

    def _observe_core(self) -> tuple[Truth, dict[str, Sensors]]:
        c = self.core
        rd = self._readings
        if rd is None:  # bodies or liveness changed since the last reading: sense again
            rd = self._readings = c.observe()
        n, m = c.n, c.m
        t = self.time
        alive = self._alive
        poses = np.stack([c.robot_pos[0].real, c.robot_pos[0].imag, c.robot_heading[0]], axis=1).tolist()
        targets = np.stack([c.target_pos[0].real, c.target_pos[0].imag], axis=1).tolist()
        # One nonzero over the whole matrix, split per robot in Python: per-robot numpy calls
        # cost ~10 us each (measured: 1.05 ms of messages per tick at 100 robots, now 0.2 ms).
        # Row-major order keeps each robot's objects in column order, targets (j < n) first.
        obs_rows, obs_cols = np.nonzero(rd.observing[0])
        obs_ends = np.cumsum(np.bincount(obs_rows, minlength=m)).tolist()
        obs_cols = obs_cols.tolist()
        observing, start = [], 0
        for a, end in zip(alive, obs_ends):
            observing.append(obs_cols[start:end] if a else [])
            start = end
        truth = Truth(tick=self.tick, time=t, robot_ids=list(self.possible_agents), poses=poses, alive=list(alive),
                      targets=targets, observing=observing)
        sensors: dict[str, Sensors] = {}
        rows, cols = np.nonzero(rd.detected[0])
        z = rd.offsets[0][rows, cols]
        xy = np.stack([z.real, z.imag], axis=1).tolist()
        ends = np.cumsum(np.bincount(rows, minlength=m))
        splits = (ends - np.bincount(rows[cols >= n], minlength=m)).tolist()  # where each one's robots begin in xy
        ends = ends.tolist()
        believed = rd.believed[0].tolist()
        tring = rd.target_ring[0].tolist()
        rring = rd.robot_ring[0].tolist()
        srange = c.sensing_range[0].tolist()
        start = 0
        for i, rid in enumerate(self.possible_agents):
            end, k = ends[i], splits[i]
            if alive[i]:
                sensors[rid] = Sensors(robot=rid, tick=self.tick, time=t, pose=believed[i], sensing_range=srange[i],
                                       targets=xy[start:k], robots=xy[k:end], target_ring=tring[i], robot_ring=rring[i])
            start = end
        return truth, sensors


BOX_HOME_OFFSET = 1000.0  # where a robot away from the box is drawn (Truth poses only)


class BoxPushWorld(World):
    kind = "boxpush"

    def __init__(self, scenario: Scenario):
        super().__init__(scenario)
        self.core = BoxPushCore(len(self.possible_agents), scenario.tick_seconds)

    def _reset_core(self, seed: int) -> None:
        self.core.reset([r.box_end for r in self._specs])

    def _apply_body(self, i: int) -> None:
        b = self._effective(i)
        r = self.core.robots[i]
        r.push_strength = b["push_strength"]
        r.push_duration = b["push_duration"]
        r.can_switch_ends = b["can_switch_ends"]
        r.travel_time = b["travel_time"]
        r.stuck = b["stuck"]

    def _set_alive_core(self, i: int, alive: bool) -> None:
        self.core.set_alive(i, alive)

    def _step_core(self, commands: list) -> None:
        # A held command keeps its motion but not its box action: a box action is one request.
        actions = ["none" if cmd is None or held else cmd.box_action for cmd, held in commands]
        self.core.step(actions)

    def _pose(self, r) -> list[float]:
        half = self.scenario.world["box_length"] / 2.0
        if r.end == "left":
            return [-half, self.core.left, math.pi / 2]
        if r.end == "right":
            return [half, self.core.right, math.pi / 2]
        if r.travelling_to:
            return [0.0, self.core.progress - half, 0.0]
        return [0.0, self.core.progress - BOX_HOME_OFFSET, -math.pi / 2]

    def _observe_core(self) -> tuple[Truth, dict[str, Sensors]]:
        core = self.core
        t = self.time
        poses = [self._pose(r) for r in core.robots]
        box = BoxTruth(left=core.left, right=core.right, progress=core.progress, misalignment=core.misalignment,
                       pushes={rid: dict(r.pushes) for rid, r in zip(self.possible_agents, core.robots)},
                       ends={rid: r.end for rid, r in zip(self.possible_agents, core.robots)},
                       pushing={rid: r.pushing_end for rid, r in zip(self.possible_agents, core.robots) if r.pushing_end})
        truth = Truth(tick=self.tick, time=t, robot_ids=list(self.possible_agents), poses=poses,
                      alive=list(self._alive), targets=[], observing=[[] for _ in poses], box=box)
        sensors = {}
        for i, (rid, r) in enumerate(zip(self.possible_agents, core.robots)):
            if not self._alive[i]:
                continue
            sensing = BoxSensing(end=r.end, travelling=bool(r.travelling_to), pushing=bool(r.pushing_end),
                                 push_completed=r.push_completed)
            sensors[rid] = Sensors(robot=rid, tick=self.tick, time=t, pose=poses[i],
                                   sensing_range=float(self._effective(i)["sensing_range"]), box=sensing)
        return truth, sensors


def make_world(scenario: Scenario) -> World:
    """The world the scenario asks for (scenario.world['kind']: 'cmommt' or 'boxpush')."""
    kind = scenario.world["kind"]
    if kind == "cmommt":
        return CmommtWorld(scenario)
    if kind == "boxpush":
        return BoxPushWorld(scenario)
    raise ValueError(f"world.kind {kind!r}: allowed values are 'cmommt', 'boxpush'")
