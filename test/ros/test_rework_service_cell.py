#!/usr/bin/python3
"""With rework:=service the collision-during-execution scenario is reworked through /two_arms/rework: both arms
arrive, the reworks counter grows and the safety monitor sees no collision."""
import time
import unittest

import numpy as np
import rospy
import rostest

from multi_arm_planner import Cell
from multi_arm_planner.goal_input import quaternion_from_matrix
from multi_arm_planner.msg import DualCommanderStatus, GoalPose, SafetyStatus

H = [0.0, -np.pi / 2, 0.0, 0.0, 0.0, 0.0]
L = [1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998, 1.2200879940265308,
     -1.5707963267948961]
C = [-0.688, -2.372, -1.386, -0.17, 0.48, 1.598]


class ReworkServiceCell(unittest.TestCase):
    def setUp(self):
        self.cell = Cell.load()
        self.pub = rospy.Publisher("/two_arms/dual_commander/goal_pose", GoalPose, queue_size=10)
        deadline = time.time() + 30
        while self.pub.get_num_connections() == 0 and time.time() < deadline:
            time.sleep(0.1)

    def goal(self, arm, q):
        t = self.cell.fk(arm, np.array(q))
        g = GoalPose(assign_to=arm, priority=1)
        g.pose.header.frame_id = "world"
        g.pose.pose.position.x, g.pose.pose.position.y, g.pose.pose.position.z = t[:3, 3]
        o = g.pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_matrix(t[:3, :3])
        return g

    def status(self):
        return rospy.wait_for_message("/two_arms/dual_commander/status", DualCommanderStatus, timeout=10)

    def wait_outcomes(self, n, timeout=60):
        deadline = time.time() + timeout
        while time.time() < deadline:
            s = self.status()
            if s.reached + s.rejected + s.discarded >= n:
                return s
        self.fail(f"fewer than {n} outcomes within {timeout} s")

    def test_collision_during_execution_is_reworked_through_the_service(self):
        deadline = time.time() + 30
        before = self.status()
        while any(a.status != "idle" for a in before.arms) and time.time() < deadline:
            before = self.status()
        self.assertTrue(all(a.status == "idle" for a in before.arms), [a.status for a in before.arms])
        self.pub.publish(self.goal("left_arm", L))
        time.sleep(0.02)
        self.pub.publish(self.goal("right_arm", C))
        s = self.wait_outcomes(before.reached + 2)
        self.assertEqual(s.reached, before.reached + 2, (s.left_arm.goals_list, s.right_arm.goals_list))
        self.assertGreater(s.reworks, before.reworks)
        safety = rospy.wait_for_message("/two_arms/safety", SafetyStatus, timeout=10)
        self.assertEqual(safety.collisions, 0, safety.last_collision)


if __name__ == "__main__":
    rospy.init_node("test_rework_service_cell")
    rostest.rosrun("multi_arm_planner", "rework_service_cell", ReworkServiceCell)
