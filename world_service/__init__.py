"""world_service: the simulator of the swarm.

Public API (everything else is private):
- ``make_world(scenario) -> World``: the message-level world (``CmommtWorld`` or
  ``BoxPushWorld`` by ``scenario.world["kind"]``), message-level (PettingZoo's
  agent names, not its API): ``possible_agents``, ``agents``, ``tick``, ``reset(seed)``, ``step(commands)``
  both returning ``(Truth, {robot_id: Sensors})``, ``observe()`` (the current
  tick, cached), ``set_alive``, ``replace_body``, ``degrade``/``restore`` (the
  names in ``DEGRADE_PARAMS``), ``body(robot_id)``.
- ``check_world(world)``: conformance check (raises ``WorldCheckError``).
- ``WORLD_FAULTS``: what each fault kind means to the world, kind -> ``f(holder, target,
  params, cause)`` on a holder with ``world``, ``paused_robots``, ``set_alive(robot, alive,
  cause)`` and ``body_event(name, robot, cause, params=None)`` (the service, or deploy/sim.py's
  in-process run); ``NOT_THE_WORLDS``: the kinds it has no part in.
- ``world_service.rl.CmommtParallelEnv``: the CMOMMT world as a PettingZoo ParallelEnv
  (rewards, terminations, truncations, gymnasium spaces; docs/rl.md). Not imported here:
  it needs the ``[rl]`` extra.
- The pure numpy cores, no Zenoh: ``BatchedCmommt`` (K worlds at once, arrays
  (K, m) and (K, n); world k seeded s_k follows exactly the single world seeded
  s_k), ``CmommtCore`` (K = 1), ``CmommtParams``, ``Readings``; ``BoxPushCore``.
- The service (``python -m world_service``) lives in ``world_service._service``
  and is the only module that imports zenoh (through swarm_bus.open_bus).
"""

from ._boxpush import BoxPushCore
from ._check import WorldCheckError, check_world
from ._faults import NOT_THE_WORLDS, WORLD_FAULTS
from ._cmommt import SECTORS, BatchedCmommt, CmommtCore, CmommtParams, Readings
from ._world import DEGRADE_PARAMS, BoxPushWorld, CmommtWorld, World, make_world

__all__ = [
    "make_world", "World", "CmommtWorld", "BoxPushWorld", "DEGRADE_PARAMS",
    "check_world", "WorldCheckError", "WORLD_FAULTS", "NOT_THE_WORLDS",
    "BatchedCmommt", "CmommtCore", "CmommtParams", "Readings", "SECTORS", "BoxPushCore",
]
