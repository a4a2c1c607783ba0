"""A controller plugin that answers every tick after the realtime deadline (a robot too slow
for its run's rate), for tests/deploy/test_deploy_deadlines.py."""

from __future__ import annotations

import time

import msgspec

from robot_agent.controllers import Action


class Params(msgspec.Struct, forbid_unknown_fields=True):
    seconds: float = 0.25  # per act: longer than a tick of the run


class Slow:
    Params = Params

    def __init__(self, params: Params):
        self.seconds = params.seconds

    def reset(self, rng, obs):
        pass

    def act(self, obs):
        time.sleep(self.seconds)
        return Action(speed=0.0, turn_rate=0.0)
