"""The box-pushing core (section 3.1.4 of the paper): pure Python, no Zenoh.

A long box has a left and a right end; each end's displacement (how far it has
been pushed) is tracked. Robots are at an end, travelling between ends, or away
("home"). Body types are data: push_strength (displacement per second of
pushing), push_duration (seconds per push), can_switch_ends, travel_time.

One tick, per alive robot, given its box_action:
- "push" at an end when not already pushing starts a push of
  max(1, round(push_duration / tick_seconds)) ticks; each tick of the push
  (the first included) moves that end by push_strength * tick_seconds. When the
  last tick is done the push is counted and `push_completed` is true in the
  robot's next readings. "none" and "push" let a running push go on.
- "goto_left"/"goto_right" (only if can_switch_ends, and not already there)
  abort a push and start travelling for max(0, round(travel_time /
  tick_seconds)) ticks; the robot is at end "none" (travelling) meanwhile.
- "go_home" aborts everything and leaves the box (end "none").
A stuck robot's push runs its time but moves nothing (its actuator is stuck,
it believes it pushed); its travel does not advance. A dead robot drops what
it was doing and stays where it is.
"""

from __future__ import annotations

from dataclasses import dataclass, field

ENDS = ("left", "right")


@dataclass
class BoxRobot:
    end: str = "none"
    travelling_to: str = ""  # "" = not travelling
    travel_ticks_left: int = 0
    pushing_end: str = ""  # "" = not pushing
    push_ticks_left: int = 0
    push_completed: bool = False
    pushes: dict = field(default_factory=lambda: {"left": 0, "right": 0})
    alive: bool = True
    # body (effective, degradations applied)
    push_strength: float = 1.0
    push_duration: float = 2.0
    can_switch_ends: bool = True
    travel_time: float = 5.0
    stuck: bool = False


class BoxPushCore:
    def __init__(self, robots: int, tick_seconds: float):
        self.tick_seconds = float(tick_seconds)
        self.robots = [BoxRobot() for _ in range(robots)]
        self.left = 0.0
        self.right = 0.0
        self.tick = 0

    def reset(self, start_ends: list[str]) -> None:
        bodies = self.robots
        self.robots = []
        for body, end in zip(bodies, start_ends):
            r = BoxRobot(end=end, push_strength=body.push_strength, push_duration=body.push_duration,
                         can_switch_ends=body.can_switch_ends, travel_time=body.travel_time, stuck=body.stuck)
            self.robots.append(r)
        self.left = self.right = 0.0
        self.tick = 0

    def ticks_for(self, seconds: float, minimum: int) -> int:
        return max(minimum, round(seconds / self.tick_seconds))

    def step(self, actions: list[str]) -> None:
        for r, action in zip(self.robots, actions):
            r.push_completed = False
            if not r.alive:
                continue
            self._act(r, action)
            self._advance(r)
        self.tick += 1

    def _act(self, r: BoxRobot, action: str) -> None:
        if action == "go_home":
            r.end, r.travelling_to, r.pushing_end = "none", "", ""
        elif action in ("goto_left", "goto_right"):
            dest = action[5:]
            if r.end == dest or r.travelling_to == dest or not r.can_switch_ends:
                return
            r.pushing_end = ""
            r.end = "none"
            r.travelling_to = dest
            r.travel_ticks_left = self.ticks_for(r.travel_time, 0)
        elif action == "push":
            if r.end in ENDS and not r.pushing_end:
                r.pushing_end = r.end
                r.push_ticks_left = self.ticks_for(r.push_duration, 1)

    def _advance(self, r: BoxRobot) -> None:
        if r.travelling_to and not r.stuck:
            if r.travel_ticks_left > 0:
                r.travel_ticks_left -= 1
            if r.travel_ticks_left <= 0:
                r.end, r.travelling_to = r.travelling_to, ""
        if r.pushing_end:
            if not r.stuck:
                move = r.push_strength * self.tick_seconds
                if r.pushing_end == "left":
                    self.left += move
                else:
                    self.right += move
            r.push_ticks_left -= 1
            if r.push_ticks_left <= 0:
                r.pushes[r.pushing_end] += 1
                r.pushing_end = ""
                r.push_completed = True

    def set_alive(self, index: int, alive: bool) -> None:
        r = self.robots[index]
        if not alive:
            # what it was doing is lost with its controller; its place at the box is kept
            r.pushing_end = ""
            r.push_completed = False
        r.alive = alive

    @property
    def progress(self) -> float:
        return (self.left + self.right) / 2.0

    @property
    def misalignment(self) -> float:
        return abs(self.left - self.right)
