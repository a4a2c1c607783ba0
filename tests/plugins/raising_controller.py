"""A controller plugin that raises in act() at a given tick (a user's buggy controller), for
tests/plugins/test_crash_verdict.py."""

from __future__ import annotations

import msgspec

from robot_agent.controllers import Action


class Params(msgspec.Struct, forbid_unknown_fields=True):
    at: int = 50  # the tick whose act() raises


class Raising:
    Params = Params

    def __init__(self, params: Params):
        self.at = params.at

    def reset(self, rng, obs):
        pass

    def act(self, obs):
        if obs.tick >= self.at:
            raise ValueError(f"boom at tick {obs.tick}")
        return Action(speed=0.0, turn_rate=0.0)
