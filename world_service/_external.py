"""robots[].external: bodies placed where their drivers say (docs/porting.md), and how their
poses fared. Pure of Zenoh: the caller hands it the newest poses and the wall time."""

from __future__ import annotations


class ExternalBodies:
    def __init__(self, ids, pose_timeout: float):
        self.ids = frozenset(ids)
        self.pose_timeout = pose_timeout  # wall seconds: an older pose means the driver is gone
        self.pose_ages: dict[str, float] = {}  # the current tick's, for Truth.pose_age
        self.unsensed: set[str] = set()  # external robots sent no sensors this tick (no fresh pose)
        self.stats = {r: {"ticks_placed": 0, "ticks_stale": 0, "pose_age_max_s": 0.0, "pose_age_sum_s": 0.0}
                      for r in self.ids}

    def __bool__(self) -> bool:
        return bool(self.ids)

    def place(self, world, poses: dict[str, tuple[list, float]], now: float) -> None:
        """Each external body where its driver's newest pose (robot -> (pose, wall time it came))
        says; one with no pose younger than pose_timeout gets no sensors this tick, so that its
        agent's sensor timeout stops it, as a real robot whose driver died."""
        self.unsensed = set()
        for rid in sorted(self.ids):
            got = poses.get(rid)
            st = self.stats[rid]
            if got is None:
                self.pose_ages[rid] = -1.0
                self.unsensed.add(rid)
                st["ticks_stale"] += 1
                continue
            age = max(0.0, now - got[1])
            world.place(rid, got[0])
            self.pose_ages[rid] = round(age, 4)
            st["ticks_placed"] += 1
            st["pose_age_sum_s"] += age
            st["pose_age_max_s"] = max(st["pose_age_max_s"], age)
            if age > self.pose_timeout:
                self.unsensed.add(rid)
                st["ticks_stale"] += 1

    def summary(self, poses_received: int) -> dict:
        """world.json's external_bodies: per external robot, how its driver's poses fared."""
        out = {}
        for rid, st in sorted(self.stats.items()):
            placed = st["ticks_placed"]
            out[rid] = {"ticks_placed": placed, "ticks_stale": st["ticks_stale"],
                        "pose_age_max_s": round(st["pose_age_max_s"], 4),
                        "pose_age_mean_s": round(st["pose_age_sum_s"] / placed, 4) if placed else None}
        if out:
            out["poses_received"] = poses_received
        return out
