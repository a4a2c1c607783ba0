"""ALLIANCE and L-ALLIANCE: the motivational core of every robot (pure: no zenoh).

Public API:
- BehaviourSet(name, task, prior_task_time=None): one behaviour set and the task it achieves
- AllianceParams: every parameter; ``AllianceParams.from_scenario(scenario.alliance)``
- AllianceCore(robot_id, behaviour_sets, params, clock, rng): ``hear``, ``hear_completion``,
  ``step(feedback) -> MotivationState``, ``complete``, ``active``, ``robots_present``
- MotivationState: the full motivational state of one step (published, plotted)
- PerformanceMonitors: the per-(robot, task) trial statistics behind task_time
- STRATEGIES, PHASES: the allowed values of params.strategy and params.phase
- formulas: the seed's formulas, one function each on plain numbers (what step() composes)

The formula-by-formula reading of the seed (section 3.1.3) and every choice made
where it is silent are documented in ``_core.py``.
"""

from . import formulas
from ._core import AllianceCore, MotivationState
from ._monitor import PerformanceMonitors
from ._params import PHASES, STRATEGIES, AllianceParams, BehaviourSet

__all__ = ["AllianceCore", "AllianceParams", "BehaviourSet", "MotivationState", "PerformanceMonitors", "PHASES", "STRATEGIES", "formulas"]
