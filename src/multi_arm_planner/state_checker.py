"""The paper's StateChecker (CollisionChecker): the cell in time, for the arm being planned.

A thin face of the C++ `core::StateChecker`: it holds the other arms' committed trajectories with their absolute
start times (an arm without one stays where it was last seen) and answers, for one arm, whether a configuration
at a time, a whole trajectory, or the stretches of it (FindCollisions, FirstValidPoint) are free. Not thread safe:
one per thread."""

import numpy as np

from . import _core
from .trajectory import Trajectory


class StateChecker:
    def __init__(self, cell):
        self._cell = cell
        self._scene = cell._scene
        self._checker = _core.StateChecker(self._scene)

    def _arm_trajectory(self, arm, trajectory):
        """The core trajectory of `trajectory` with its columns in `arm`'s joint order."""
        return trajectory.reordered(self._cell.arm_joint_names(arm))._core

    def set_trajectory(self, arm, trajectory):
        """Commits `trajectory` (a Trajectory of `arm`'s joints) for `arm`."""
        self._checker.set_trajectory(self._scene, arm, self._arm_trajectory(arm, trajectory))

    def set_parked(self, arm, q_arm):
        """No trajectory for `arm`: it stays at q_arm."""
        self._checker.set_parked(self._scene, arm, np.asarray(q_arm, dtype=float))

    def is_valid(self, arm, q_arm, t):
        return self._checker.is_valid(self._scene, arm, np.asarray(q_arm, dtype=float), float(t))

    def is_trajectory_valid(self, arm, trajectory):
        return self._checker.is_trajectory_valid(self._scene, arm, self._arm_trajectory(arm, trajectory))

    def find_collisions(self, arm, trajectory):
        """{'collides', 'first_point', 'last_point', 'first_time', 'last_time'}: the paper's FindCollisions."""
        return self._checker.find_collisions(self._scene, arm, self._arm_trajectory(arm, trajectory))

    def first_valid_point(self, arm, trajectory, from_index):
        """The paper's FirstValidPoint: the first point after `from_index` whose incoming segment is free and whose
        state is valid at its time, or None."""
        return self._checker.first_valid_point(self._scene, arm, self._arm_trajectory(arm, trajectory), int(from_index))

    def rework(self, arm, start, start_time, goal, planner="birrt", budget=1.0, sampler="uniform", horizon=0.0):
        """The paper's Rework: a ReworkResult whose trajectory goes from `start` at `start_time` to `goal`."""
        from .cell import ReworkResult

        ok, core, planning_time, reason, attempts = self._checker.rework(
            self._scene, arm, np.asarray(start, dtype=float), float(start_time), np.asarray(goal, dtype=float),
            planner, sampler, float(budget), float(horizon))
        trajectory = Trajectory.wrap(self._cell.arm_joint_names(arm), core) if ok else None
        return ReworkResult(ok, trajectory, planning_time, reason, attempts)
