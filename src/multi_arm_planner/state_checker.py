"""The paper's StateChecker (CollisionChecker): the cell in time, for the arm being planned.

A thin face of the C++ `core::StateChecker`: it holds the world in time — the other arms' committed trajectories
with their absolute start times, or the joints they are parked at — and answers, for one arm, whether a
configuration at a time, a whole trajectory, or its waypoint segments (FindCollisions, FirstValidPoint) are free.
`StateChecker.of_world` is the one way to build that world. Not thread safe: one per thread."""

import numpy as np

from . import _core
from .trajectory import Trajectory


class StateChecker:
    def __init__(self, cell):
        self._cell = cell
        self._scene = cell._scene
        self._checker = _core.StateChecker(self._scene)

    @classmethod
    def of_world(cls, cell, world, planned_arm=None):
        """The checker of `cell` with the world in time `world`: {arm: its committed Trajectory (of that arm's
        joints, in any column order, with its absolute start time) or the joints it is parked at}. Arms not in
        `world` stay at home; the entry of `planned_arm`, if any, is ignored. ValueError (naming the arm) for an
        unknown arm, a trajectory of other joints, or parked joints of the wrong count, not finite or outside the
        limits."""
        checker = cls(cell)
        core_world = {arm: checker._arm_trajectory(arm, motion) if isinstance(motion, Trajectory)
                      else np.asarray(motion, dtype=float)
                      for arm, motion in world.items() if arm != planned_arm}
        checker._checker.set_world(checker._scene, core_world, planned_arm)
        return checker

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
        """The paper's FindCollisions over the waypoint segments of `trajectory` (the stretches between consecutive
        rest points; it must start and end at rest, else ValueError): {'collides', 'first_point', 'last_point',
        'first_time', 'last_time'}, where first_point / last_point are the indices (into the trajectory's points)
        of the rest points that end the first / last colliding waypoint segment, and first_time / last_time the
        absolute times of the first / last contact."""
        return self._checker.find_collisions(self._scene, arm, self._arm_trajectory(arm, trajectory))

    def first_valid_point(self, arm, trajectory, from_index):
        """The paper's FirstValidPoint. `from_index` is the rest point ending a colliding waypoint segment (e.g.
        find_collisions' first_point); returns the index of the first rest point at or after it whose next
        waypoint segment is free (certified in time) and ends at a point valid at its time — the end of the
        colliding run, where a rework of the run rejoins the trajectory — or the last point when the run lasts to
        the goal. ValueError when `from_index` is not a rest point."""
        return self._checker.first_valid_point(self._scene, arm, self._arm_trajectory(arm, trajectory), int(from_index))

    def wait_then_go(self, arm, trajectory, max_wait, budget, steps=16, resolution=0.05):
        """`trajectory` (starting at rest) after the shortest wait found certified where it starts — waits from none
        up to `max_wait` s in `steps` steps, the first free one bisected down to `resolution`, within `budget` s of
        wall clock — as one Trajectory (the wait a rest at its first point), or None. The wait itself stays free:
        once another arm comes to where this one waits, no longer wait is tried."""
        core = self._checker.wait_then_go(self._scene, arm, self._arm_trajectory(arm, trajectory), float(max_wait),
                                          float(budget), int(steps), float(resolution))
        return None if core is None else Trajectory.wrap(self._cell.arm_joint_names(arm), core)

    def rework(self, arm, start, start_time, goal, planner="birrt", budget=1.0, sampler="uniform", horizon=0.0,
               refine=0.0):
        """The paper's Rework: a ReworkResult whose trajectory goes from `start` at `start_time` to `goal`. `refine`:
        seconds of further planner runs after the first solution (within `budget`), keeping the trajectory that
        arrives first; 0 returns the first solution."""
        from .cell import ReworkResult

        ok, core, planning_time, reason, attempts, solution_time = self._checker.rework(
            self._scene, arm, np.asarray(start, dtype=float), float(start_time), np.asarray(goal, dtype=float),
            planner, sampler, float(budget), float(horizon), float(refine))
        trajectory = Trajectory.wrap(self._cell.arm_joint_names(arm), core) if ok else None
        return ReworkResult(ok, trajectory, planning_time, reason, attempts, solution_time)
