"""The CMOMMT physics and sensing core: pure numpy, no Zenoh, vectorised.

State is held for K worlds at once (``BatchedCmommt``); ``CmommtCore`` is the
one-world case. Positions are complex numbers (x + iy), which keeps the
per-tick work to a few dozen numpy calls whatever the team size.

Physics, per tick, in this order:
1. Robots (unicycle): heading += clip(turn_rate, +-max_turn_rate), then move
   clip(speed, +-max_speed) along the new heading. A robot that would leave
   the disc is put back on its edge; one that would enter an obstacle is put
   back on the obstacle's edge (robots slide, they do not bounce). Dead or
   stuck robots do not move.
2. Targets move target_speed along their heading. "random": with probability
   heading_change_probability the heading first becomes uniform in [0, 2pi).
   "linear": straight. "evasive": if an alive robot is within evasion_range the
   heading becomes "straight away from the nearest one". Targets reflect
   (mirror image of position and velocity) at the wall and at obstacles.

Sensing (after the physics): robot i detects object j (a target or another
alive robot) when |p_j - p_i| <= sensing_range_i, 360 degrees. Truth's
``observing`` is that geometric test (the paper's B(t)). Readings then lose
each detection with sensor_miss_probability_i and add Gaussian noise to range
(std sensor_noise_range_i, the result clipped to [0, sensing_range_i]) and
bearing (std sensor_noise_bearing). Readings are world-frame offsets; the rings
hold, for each of 16 sectors (sector s covers bearings [s, s+1) * 2pi/16 from
+x), the distance of the nearest detected object, or sensing_range when none.
Dead robots sense nothing and are not sensed (a dead body is taken to be out
of the game, though Truth still shows where it stopped).
The believed pose is the true pose plus Gaussian noise of std odometry_noise
on x and y, drawn afresh each tick (no drift).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._rng import ChunkedDraws, generator

try:  # the clip ufunc itself: np.clip's Python wrapper costs more than the clipping at this size
    from numpy._core.umath import clip as _clip
except ImportError:  # pragma: no cover - older numpy
    _clip = np.clip

# np.count_nonzero is a thin C call; ndarray.any() goes through Python-level reduction set-up
_count = np.count_nonzero

SECTORS = 16
TWO_PI = 2.0 * math.pi
MOTIONS = ("random", "linear", "evasive")


@dataclass(frozen=True)
class CmommtParams:
    """World-wide parameters (the scenario's [world] table)."""

    robots: int
    targets: int
    arena_radius: float = 5000.0
    target_speed: float = 20.0
    target_motion: str = "random"
    heading_change_probability: float = 0.05
    evasion_range: float = 1000.0
    obstacles: tuple = ()  # ((x, y, radius), ...)
    sensor_noise_bearing: float = 0.0
    odometry_noise: float = 0.0

    def __post_init__(self) -> None:
        if self.target_motion not in MOTIONS:
            raise ValueError(f"target_motion {self.target_motion!r}: allowed values are {', '.join(MOTIONS)}")
        if self.robots < 0 or self.targets < 0:
            raise ValueError("robots and targets must be >= 0")

    @classmethod
    def from_world_table(cls, world: dict, robots: int) -> "CmommtParams":
        return cls(
            robots=robots,
            targets=int(world["targets"]),
            arena_radius=float(world["arena_radius"]),
            target_speed=float(world["target_speed"]),
            target_motion=world["target_motion"],
            heading_change_probability=float(world["heading_change_probability"]),
            evasion_range=float(world["evasion_range"]),
            obstacles=tuple((float(o["x"]), float(o["y"]), float(o["radius"])) for o in world["obstacles"]),
            sensor_noise_bearing=float(world["sensor_noise_bearing"]),
            odometry_noise=float(world["odometry_noise"]),
        )


@dataclass
class Readings:
    """What step()/observe() produce for K worlds, m robots, n targets (arrays, no messages).

    ``offsets[k, i, j]`` is the sensed world-frame offset (complex dx + i dy) from
    robot i to object j, where objects 0..n-1 are targets and n+r is robot r;
    ``detected[k, i, j]`` says whether it was sensed. ``observing`` is B(t) (true
    geometry, no noise or misses)."""

    offsets: np.ndarray  # (K, m, n+m) complex
    detected: np.ndarray  # (K, m, n+m) bool
    target_ring: np.ndarray  # (K, m, 16)
    robot_ring: np.ndarray  # (K, m, 16)
    observing: np.ndarray  # (K, m, n) bool
    believed: np.ndarray  # (K, m, 3): x, y, heading


class BatchedCmommt:
    """K CMOMMT worlds stepped together (for training and fast evaluation).

    Per-robot capabilities are arrays of shape (K, m) that the caller may change
    between steps (heterogeneous teams, capability faults): max_speed,
    max_turn_rate, sensing_range, sensor_noise_range, sensor_miss_probability,
    stuck, alive. After changing `alive`, call ``alive_changed()``.
    """

    def __init__(self, params: CmommtParams, worlds: int = 1, chunk: int = 256):
        if worlds < 1:
            raise ValueError("worlds must be >= 1")
        self.params = params
        self.K = worlds
        self.m = params.robots
        self.n = params.targets
        self.chunk = chunk
        K, m, n = self.K, self.m, self.n
        shape = (K, m)
        self.max_speed = np.full(shape, 40.0)
        self.max_turn_rate = np.full(shape, math.pi)
        self.sensing_range = np.full(shape, 1000.0)
        self.sensor_noise_range = np.zeros(shape)
        self.sensor_miss_probability = np.zeros(shape)
        self.stuck = np.zeros(shape, bool)
        self.alive = np.ones(shape, bool)
        self.robot_pos = np.zeros(shape, complex)
        self.robot_heading = np.zeros(shape)
        self.target_pos = np.zeros((K, n), complex)
        self.target_vel = np.zeros((K, n), complex)  # unit vectors
        self.tick = 0
        self._build_fixed()
        self.alive_changed()

    def _build_fixed(self) -> None:
        """Arrays that follow from the parameters alone (rebuilt, not stored, by a checkpoint)."""
        K, m, n = self.K, self.m, self.n
        obs = np.asarray(self.params.obstacles, float).reshape(-1, 3)
        self._obs_c = obs[:, 0] + 1j * obs[:, 1]
        self._obs_r = obs[:, 2]
        # pairs (i, j) that can ever be sensed: not oneself
        not_self = np.ones((m, n + m), bool)
        not_self[np.arange(m), n + np.arange(m)] = False
        self._not_self = not_self
        kind = (np.arange(n + m) >= n).astype(np.int64)  # 0 = target, 1 = robot
        self._ring_base = (((np.arange(K * m) * 2)[:, None] + kind[None, :]) * SECTORS).ravel()
        self._sector_scale = SECTORS / TWO_PI

    # Checkpoints pickle the core: what follows from params and `alive` is rebuilt on load.
    _DERIVED = ("_obs_c", "_obs_r", "_not_self", "_ring_base", "_sector_scale", "_pair_ok")

    def __getstate__(self) -> dict:
        state = {k: v for k, v in self.__dict__.items() if k not in self._DERIVED}
        held = state.get("_held_draws")
        if held:
            # A held block is the last one its stream handed out: stored as that (None), the
            # stream's chunk being drawn again on load anyway (it was 264 of a noisy 100-robot
            # snapshot's 300 kB).
            state["_held_draws"] = {name: (tick, None if self._last_handed_out(name, block) else block)
                                    for name, (tick, block) in held.items()}
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        held = self.__dict__.get("_held_draws")
        if held:
            self._held_draws = {name: (tick, self._stream(name)._buf[self._stream(name)._next - 1] if block is None
                                       else block) for name, (tick, block) in held.items()}
        self._build_fixed()
        self.alive_changed()

    def _stream(self, name: str) -> ChunkedDraws:
        return self._miss_draws if name == "miss" else self._noise_draws

    def _last_handed_out(self, name: str, block: np.ndarray) -> bool:
        draws = self._stream(name)
        buf = draws._buf
        if buf is None or draws._next < 1:
            return False
        last = buf[draws._next - 1]
        return (block.shape == last.shape and block.dtype == last.dtype
                and block.__array_interface__["data"][0] == last.__array_interface__["data"][0])

    # --- set-up ------------------------------------------------------------
    def reset(self, seeds, start_poses: list | None = None) -> Readings:
        """Start positions uniform in the disc (outside obstacles) from each world's seed;
        `start_poses[i]` = [x, y] or [x, y, heading] fixes robot i in every world."""
        seeds = [int(s) for s in np.broadcast_to(np.asarray(seeds), (self.K,))]
        if len(seeds) != self.K:
            raise ValueError(f"expected {self.K} seeds, got {len(seeds)}")
        K, m, n = self.K, self.m, self.n
        for k, seed in enumerate(seeds):
            g = generator(seed, "start")
            rp = self._uniform_points(g, m)
            rh = g.uniform(0.0, TWO_PI, m)
            tp = self._uniform_points(g, n)
            th = g.uniform(0.0, TWO_PI, n)
            for i, pose in enumerate(start_poses or []):
                if pose is None or i >= m:
                    continue
                rp[i] = complex(pose[0], pose[1])
                if len(pose) > 2:
                    rh[i] = pose[2]
            self.robot_pos[k] = rp
            self.robot_heading[k] = rh
            self.target_pos[k] = tp
            self.target_vel[k] = np.exp(1j * th)
        self._target_draws = _HeadingChanges([generator(s, "targets") for s in seeds], n,
                                             self.params.heading_change_probability, self.chunk)
        sensor_gens = [generator(s, "sensors") for s in seeds]
        self._miss_draws = ChunkedDraws(sensor_gens, (m, n + m), "uniform", self.chunk // 4 or 1)
        self._noise_draws = ChunkedDraws(sensor_gens, (m, n + m, 2), "normal", self.chunk // 4 or 1)
        self._held_draws: dict[str, tuple[int, np.ndarray]] = {}  # stream -> (tick, block): _sensor_draws
        self._odo_draws = ChunkedDraws([generator(s, "odometry") for s in seeds], (m, 2), "normal", self.chunk)
        self.tick = 0
        return self.observe()

    def _uniform_points(self, g: np.random.Generator, count: int) -> np.ndarray:
        """Uniform in the disc, outside every obstacle (rejection sampling)."""
        R = self.params.arena_radius
        out = np.empty(count, complex)
        filled = 0
        for _ in range(10_000):
            if filled >= count:
                break
            want = count - filled
            r = R * np.sqrt(g.random(want))
            a = g.uniform(0.0, TWO_PI, want)
            p = r * np.exp(1j * a)
            if len(self._obs_r):
                ok = (np.abs(p[:, None] - self._obs_c[None, :]) > self._obs_r[None, :]).all(axis=1)
                p = p[ok]
            out[filled:filled + len(p)] = p
            filled += len(p)
        if filled < count:
            raise ValueError("obstacles cover (nearly) the whole arena: cannot place robots and targets")
        return out

    def alive_changed(self) -> None:
        K, m, n = self.K, self.m, self.n
        other_ok = np.concatenate([np.ones((K, n), bool), self.alive], axis=1)  # (K, n+m)
        self._pair_ok = self.alive[:, :, None] & other_ok[:, None, :] & self._not_self[None]

    # --- stepping ----------------------------------------------------------
    def step(self, speed: np.ndarray, turn_rate: np.ndarray) -> Readings:
        """Advance every world one tick. speed, turn_rate: (K, m) as commanded."""
        self.move_robots(speed, turn_rate)
        self.move_targets()
        self.tick += 1
        return self.observe()

    def move_robots(self, speed: np.ndarray, turn_rate: np.ndarray) -> None:
        frozen = self.stuck | ~self.alive
        v = _clip(speed, -self.max_speed, self.max_speed)
        w = _clip(turn_rate, -self.max_turn_rate, self.max_turn_rate)
        if _count(frozen):
            v = np.where(frozen, 0.0, v)
            w = np.where(frozen, 0.0, w)
        h = self.robot_heading + w
        h = np.mod(h, TWO_PI)
        p = self.robot_pos + v * np.exp(1j * h)
        R = self.params.arena_radius
        r = np.abs(p)
        out = r > R
        if _count(out):
            p = np.where(out, p * (R / np.maximum(r, 1e-12)), p)
        if len(self._obs_r):
            p = self._push_out_of_obstacles(p)
        self.robot_pos = p
        self.robot_heading = h

    def _push_out_of_obstacles(self, p: np.ndarray) -> np.ndarray:
        for c, rad in zip(self._obs_c, self._obs_r):
            d = p - c
            r = np.abs(d)
            inside = r < rad
            if _count(inside):
                # the centre itself has no direction: push along +x
                unit = np.where(r > 1e-12, d / np.maximum(r, 1e-12), 1.0)
                p = np.where(inside, c + unit * rad, p)
        return p

    def move_targets(self) -> None:
        prm = self.params
        if self.n == 0:
            return
        change, new_vel = self._target_draws.next()
        vel = self.target_vel
        if prm.target_motion == "random":
            vel = np.where(change, new_vel, vel)
        elif prm.target_motion == "evasive" and self.m:
            d = self.target_pos[:, :, None] - self.robot_pos[:, None, :]  # (K, n, m): robot -> target
            dist = np.where(self.alive[:, None, :], np.abs(d), np.inf)
            nearest = dist.argmin(axis=2)
            nd = np.take_along_axis(dist, nearest[..., None], 2)[..., 0]
            away = np.take_along_axis(d, nearest[..., None], 2)[..., 0]
            flee = (nd <= prm.evasion_range) & (nd > 1e-12)
            vel = np.where(flee, away / np.where(flee, nd, 1.0), vel)
        p = self.target_pos + prm.target_speed * vel
        R = prm.arena_radius
        r = np.abs(p)
        out = r > R
        if _count(out):
            p, vel = _reflect_outside(p, vel, r, out, R)
        if len(self._obs_r):
            for c, rad in zip(self._obs_c, self._obs_r):
                d = p - c
                rr = np.abs(d)
                inside = rr < rad
                if _count(inside):
                    p, vel = _reflect_inside(p, vel, d, rr, inside, c, rad)
        self.target_pos = p
        self.target_vel = vel

    # --- sensing -----------------------------------------------------------
    def _sensor_draws(self, stream: str) -> np.ndarray:
        """The tick's block of one sensor stream ("miss" or "noise"), drawn once per tick.
        Sensing again within a tick (a fault changed a body or who is alive) re-reads the same
        block: how often a world senses again differs between a live world (which re-senses for
        each control at a barrier) and `swarm sim`, and must not move the stream of later ticks."""
        held = self.__dict__.setdefault("_held_draws", {})
        block = held.get(stream)
        if block is None or block[0] != self.tick:
            block = held[stream] = (self.tick, self._stream(stream).next())
        return block[1]

    def observe(self) -> Readings:
        return self.sense(self.believed_poses())

    def believed_poses(self) -> np.ndarray:
        """(K, m, 3) x, y, heading as odometry has them: a new draw at every call."""
        believed = np.empty((self.K, self.m, 3))
        pos = self.robot_pos
        if self.params.odometry_noise > 0:
            pos = pos + self.params.odometry_noise * (self._odo_draws.next() @ np.array([1.0, 1j]))
        believed[..., 0] = pos.real
        believed[..., 1] = pos.imag
        believed[..., 2] = self.robot_heading
        return believed

    def sense(self, believed: np.ndarray) -> Readings:
        """The readings of this tick with `believed` poses: within a tick, the same whenever taken
        (the tick's sensor draws are held), so a checkpoint stores only `believed`."""
        K, m, n = self.K, self.m, self.n
        others = np.concatenate([self.target_pos, self.robot_pos], axis=1)  # (K, n+m)
        diff = others[:, None, :] - self.robot_pos[:, :, None]  # (K, m, n+m)
        dist = np.abs(diff)
        rng = self.sensing_range[:, :, None]
        seen = (dist <= rng) & self._pair_ok
        observing = seen[:, :, :n]
        miss = self.sensor_miss_probability
        if _count(miss):
            seen = seen & (self._sensor_draws("miss") >= miss[:, :, None])
        # Only a few pairs are in range (sensing covers a small part of the arena): bearings,
        # noise and rings are computed for those alone.
        flat = np.flatnonzero(seen)
        rel = diff.ravel()[flat]
        d = dist.ravel()[flat]
        noisy_r = _count(self.sensor_noise_range)
        sigma_b = self.params.sensor_noise_bearing
        if noisy_r or sigma_b > 0:
            z = self._sensor_draws("noise").reshape(-1, 2)[flat]  # drawn whole, so use never shifts the stream
            rmax = np.broadcast_to(rng, seen.shape).ravel()[flat]
            sigma_r = np.broadcast_to(self.sensor_noise_range[:, :, None], seen.shape).ravel()[flat]
            d = np.clip(d + sigma_r * z[:, 0], 0.0, rmax)
            bearing = np.angle(rel) + sigma_b * z[:, 1]
            rel = d * np.exp(1j * bearing)
            offsets = np.zeros(seen.shape, complex)
            offsets.ravel()[flat] = rel
        else:
            bearing = np.angle(rel)
            offsets = diff
        # sector of a bearing b in [-pi, pi]: b + 2pi is in [pi, 3pi]; floor(x * 16 / 2pi) mod 16
        sector = ((bearing + TWO_PI) * self._sector_scale).astype(np.int64) & (SECTORS - 1)
        # per-(robot, kind, sector) minimum by an unbuffered scatter-min
        # (starting from the sensing range, which is also the "nothing there" value: d <= range)
        ring = np.repeat(self.sensing_range.ravel(), 2 * SECTORS)
        np.minimum.at(ring, self._ring_base[flat] + sector, d)
        ring = ring.reshape(K, m, 2, SECTORS)
        target_ring = ring[:, :, 0]
        robot_ring = ring[:, :, 1]
        return Readings(offsets, seen, target_ring, robot_ring, observing, believed)


class _HeadingChanges(ChunkedDraws):
    """The targets stream, turned into (change?, new unit velocity) a chunk at a time."""

    def __init__(self, generators, targets: int, probability: float, chunk: int):
        super().__init__(generators, (targets, 2), "uniform", chunk)
        self.probability = probability

    _DERIVED = ("_buf", "_change", "_new_vel")

    def _derive(self) -> None:
        u = self._buf
        self._change = u[..., 0] < self.probability  # type: ignore[index]
        self._new_vel = np.exp(1j * TWO_PI * u[..., 1])  # type: ignore[index]

    def next(self):  # type: ignore[override]
        if self._next >= self.chunk:
            self._refill()
        i = self._next
        self._next += 1
        return self._change[i], self._new_vel[i]


def _reflect_outside(p, vel, r, out, R):
    """Mirror positions past the wall back inside and reflect the velocity about the normal."""
    normal = p / np.maximum(r, 1e-12)
    mirrored = normal * np.maximum(2 * R - r, 0.0)
    reflected = vel - 2 * (vel * normal.conj()).real * normal
    return np.where(out, mirrored, p), np.where(out, reflected, vel)


def _reflect_inside(p, vel, d, rr, inside, c, rad):
    normal = np.where(rr > 1e-12, d / np.maximum(rr, 1e-12), 1.0)
    mirrored = c + normal * np.minimum(2 * rad - rr, 2 * rad)
    reflected = vel - 2 * (vel * normal.conj()).real * normal
    return np.where(inside, mirrored, p), np.where(inside, reflected, vel)


class CmommtCore(BatchedCmommt):
    """One CMOMMT world: BatchedCmommt with K = 1 (arrays keep the leading axis of length 1)."""

    def __init__(self, params: CmommtParams, chunk: int = 256):
        super().__init__(params, worlds=1, chunk=chunk)

    def reset(self, seed, start_poses: list | None = None) -> Readings:  # type: ignore[override]
        return super().reset([int(seed)], start_poses)
