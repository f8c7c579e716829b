"""Rework through the `rework` service (rework_server) instead of in-process: the same C++ planner, reached over
ROS. The request carries every other arm's committed trajectory (or its parked joints), so the server never
answers against a stale view of them."""

import rospy
from sensor_msgs.msg import JointState

from .cell import ReworkResult
from .srv import Rework, ReworkRequest
from .trajectory import Trajectory


class ServiceReworker:
    """Callable as the Planner's reworker: (checker, arm, start, start_time, goal, planner, budget, committed,
    sampler, refine)."""

    def __init__(self, cell, service="rework", timeout=5.0):
        self.cell = cell
        rospy.wait_for_service(service, timeout=timeout)
        self._call = rospy.ServiceProxy(service, Rework, persistent=True)
        self._name = service

    def __call__(self, checker, arm, start, start_time, goal, planner, budget, committed, sampler="uniform",
                 refine=0.0):
        req = ReworkRequest(arm=arm, start=list(start), start_time=float(start_time), goal=list(goal),
                            planner=planner, sampler=sampler, budget=float(budget), refine=float(refine),
                            time_margin=self.cell.time_margin)
        req.current = JointState()
        for other, motion in committed.items():
            if other == arm:
                continue
            if isinstance(motion, Trajectory):
                req.others.append(motion.to_msg())
            else:
                req.current.name += self.cell.arm_joint_names(other)
                req.current.position += list(motion)
        res = self._call(req)
        if res.error:
            raise ValueError(f"{self._name}: {res.error}")
        trajectory = Trajectory.from_msg(res.trajectory) if res.success else None
        return ReworkResult(res.success, trajectory, res.planning_time, res.reason, 0, res.solution_time)
