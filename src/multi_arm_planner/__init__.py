"""multi_arm_planner: collision-free synchronous motion for several arms in one cell.

ROS-free public API (see docs/architecture.md for the map of the package):

    from multi_arm_planner import Cell
    cell = Cell.load()
"""

from .cell import Cell  # noqa: F401
from .cell_config import CellConfigError  # noqa: F401

__all__ = ["Cell", "CellConfigError"]
