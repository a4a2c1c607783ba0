"""robot_agent: one robot of the swarm (``python -m robot_agent``).

Public API:
- RobotBrain (pure: ALLIANCE core + mission, no bus), robot_seed_sequence
- Mission, TeamView, make_mission, register_mission, mission_name; CmommtMission,
  controller_params_for (controllers and missions are plugins: docs/plugins.md)
- the process: main (``python -m robot_agent``; the launcher's fork server calls it too)
- controllers: robot_agent.controllers (make_controller, register_controller, ...)
"""

from ._brain import RobotBrain, robot_seed_sequence
from ._cmommt_mission import CmommtMission, controller_params_for
from ._mission import Mission, TeamView, make_mission, mission_name, register_mission
from ._process import main

__all__ = ["RobotBrain", "robot_seed_sequence", "Mission", "TeamView", "make_mission", "register_mission",
           "CmommtMission", "controller_params_for", "mission_name", "main"]
