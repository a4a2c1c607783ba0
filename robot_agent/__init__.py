"""robot_agent: one robot of the swarm (``python -m robot_agent``).

Public API:
- RobotBrain (pure: ALLIANCE core + mission, no bus), robot_seed_sequence
- Mission, TeamView, make_mission, register_mission; CmommtMission (controllers and missions
  are plugins: docs/plugins.md)
- controllers: robot_agent.controllers (make_controller, register_controller, ...)
"""

from ._brain import RobotBrain, robot_seed_sequence
from ._cmommt_mission import CmommtMission
from ._mission import Mission, TeamView, make_mission, register_mission

__all__ = ["RobotBrain", "robot_seed_sequence", "Mission", "TeamView", "make_mission", "register_mission",
           "CmommtMission"]
