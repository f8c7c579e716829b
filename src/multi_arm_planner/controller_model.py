"""A model of what each arm's trajectory controller was told to do, from the goals, cancels and statuses it was sent.

`ControllerModel` keeps, per arm, the goals its controller (joint_trajectory_controller, or the simulated one)
received, each as the trajectory the controller executes from its arrival on, and answers "which trajectory is the
arm on at time t". ROS-free: the caller feeds it parsed goals with explicit times (seconds on the cell's clock).

* A goal is joined to what the arm does with `Trajectory.followed_by`, the routine the simulated controllers
  execute (JTC's trajectory replacement): the arm keeps to the goal it runs until the new start (header.stamp),
  then follows the new one, its first point after the switch reached from the running trajectory's state there; an
  arm not on a trajectory (none sent, finished, canceled) runs from rest at its latest joint state. An arm whose
  joint state is not known yet is taken to run the goal as sent.
* A cancel (actionlib's matching rules) ends the running goal: the arm stops where it is (the node's joint states
  then say where).
* A REJECTED or RECALLED status removes the goal as if it had never been sent: the goal it would have replaced
  goes on.
"""

import math

import numpy as np

from .trajectory import Trajectory

PRUNE_MARGIN = 1.0  # s a finished trajectory is kept past the checked window (a late REJECTED status can revive
#                     the goal it had replaced)


class _Plan:
    """One goal an arm's controller was sent: the trajectory it executes from `received` on, in the arm's joint
    order; `canceled` is when a cancel ended it (inf: never)."""

    def __init__(self, trajectory, received, goal_id, goal_stamp):
        self.trajectory = trajectory
        self.received = received
        self.goal_id = goal_id
        self.goal_stamp = goal_stamp
        self.canceled = math.inf


class ControllerModel:
    """The goals of every arm of a cell (`cell.arms`, `cell.arm_joint_names`). Not thread safe."""

    def __init__(self, cell):
        self.arms = list(cell.arms)
        self._arm_names = {arm: cell.arm_joint_names(arm) for arm in self.arms}
        self._plans = {arm: [] for arm in self.arms}  # in order of reception

    def on_goal(self, arm, trajectory, t, current, goal_id="", goal_stamp=0.0):
        """`arm`'s controller was sent `trajectory` (a Trajectory, start_time absolute, any order of the arm's
        joints) at time t, the arm's latest joint positions being `current` (NaN where unknown). Returns the
        trajectory the arm executes from t on; ValueError when the controller cannot execute the goal."""
        if arm not in self._plans:
            raise ValueError(f"unknown arm {arm!r}: the cell has {self.arms}")
        wanted = self._arm_names[arm]
        if sorted(trajectory.joint_names) != sorted(wanted):
            raise ValueError(f"its joints {list(trajectory.joint_names)} are not the joints of {arm} {wanted}")
        t = float(t)
        running = self.trajectory(arm, t)
        current = np.asarray(current, dtype=float)
        if running is not None:
            executed = running.followed_by(trajectory, t)
        elif np.all(np.isfinite(current)):
            executed = Trajectory(wanted, [0.0], [current], t).followed_by(trajectory, t)
        else:
            executed = trajectory.reordered(wanted)
            if executed.end_time <= t:
                raise ValueError(f"it ended {t - executed.end_time:.3f} s before it arrived")
        self._plans[arm].append(_Plan(executed, t, str(goal_id), float(goal_stamp)))
        return executed

    def on_cancel(self, arm, t, goal_id="", goal_stamp=0.0):
        """A cancel request (actionlib GoalID) for `arm`'s controller at time t: with an empty id and a zero stamp it
        cancels every goal, else the goal with that id and every goal stamped at or before goal_stamp (when
        non-zero). The arm stops: from t on it is on no trajectory."""
        plans = self._plans.get(arm)
        if not plans:
            return
        current = plans[-1]
        everything = not goal_id and not goal_stamp
        if everything or (goal_id and goal_id == current.goal_id) or (goal_stamp and current.goal_stamp <= goal_stamp):
            current.canceled = min(current.canceled, float(t))

    def on_rejected(self, arm, goal_id):
        """`arm`'s controller rejected (or recalled) the goal `goal_id`: it never ran and replaced nothing."""
        plans = self._plans.get(arm)
        if plans and goal_id:
            self._plans[arm] = [p for p in plans if p.goal_id != goal_id]

    def trajectory(self, arm, t):
        """The trajectory `arm` is on at time t, or None (no goal, stopped, finished, or a goal as sent that has not
        started yet)."""
        plans = self._plans[arm]
        for k in range(len(plans) - 1, -1, -1):
            plan = plans[k]
            if plan.received > t:
                continue
            until = plan.canceled if k + 1 == len(plans) else min(plan.canceled, plans[k + 1].received)
            traj = plan.trajectory
            if t < until and traj.start_time <= t <= traj.end_time:
                return traj
            return None
        return None

    def prune(self, before):
        """Forgets the goals that ended before `before` (their ends increase along each arm's list)."""
        for plans in self._plans.values():
            while plans:
                until = plans[0].canceled if len(plans) == 1 else min(plans[0].canceled, plans[1].received)
                if min(until, plans[0].trajectory.end_time) >= before:
                    break
                plans.pop(0)
