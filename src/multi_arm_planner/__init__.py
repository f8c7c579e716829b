"""multi_arm_planner: collision-free synchronous motion for several arms in one cell.

ROS-free public API (see docs/architecture.md for the map of the package):

    from multi_arm_planner import Cell, Trajectory
    cell = Cell.load()
    res = cell.rework("right_arm", start, 0.0, goal, others={"left_arm": trajectory})
"""

from .cell import Cell, NaivePlan, ReworkResult  # noqa: F401
from .cell_client import CellClient  # noqa: F401  (imports rospy only when one is made)
from .cell_config import CellConfigError  # noqa: F401
from .state_checker import StateChecker  # noqa: F401
from .trajectory import Trajectory  # noqa: F401

__all__ = ["Cell", "CellClient", "CellConfigError", "NaivePlan", "ReworkResult", "StateChecker", "Trajectory"]
