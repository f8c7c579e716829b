#!/usr/bin/python3
"""With rework:=service the collision-during-execution scenario is reworked through /two_arms/rework: both arms
arrive, the right arm's committed plan is reworked, the reworks counter grows and the safety monitor sees no
collision. The cell is read through its one client (CellClient: submit_goal, the goal events, the status)."""
import time
import unittest

import numpy as np
import rospy
import rostest

from multi_arm_planner import Cell
from multi_arm_planner.cell_client import CellClient

L = [1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998, 1.2200879940265308,
     -1.5707963267948961]
C = [-0.688, -2.372, -1.386, -0.17, 0.48, 1.598]


class ReworkServiceCell(unittest.TestCase):
    def setUp(self):
        self.cell = Cell.load()
        self.client = CellClient.for_cell(self.cell)
        missing = self.client.wait_ready(60.0)
        self.assertEqual(missing, "", "the cell did not come up")

    def test_collision_during_execution_is_reworked_through_the_service(self):
        before = self.client.counters()
        left = self.client.send(self.cell.fk("left_arm", np.array(L)), "left_arm", priority=1)
        time.sleep(0.02)
        right = self.client.send(self.cell.fk("right_arm", np.array(C)), "right_arm", priority=1)
        outcomes = self.client.wait_outcomes([left, right], 60.0)
        self.assertEqual({g: (e.event, e.arm) for g, e in outcomes.items()},
                         {left: ("reached", "left_arm"), right: ("reached", "right_arm")},
                         {g: (e.event, e.reason_code, e.reason) for g, e in outcomes.items()})
        self.assertTrue(any(e.reworks > 0 for e in self.client.committed(right)),
                        [(e.event, e.reason_code, e.reason, e.reworks) for e in self.client.events(right)])
        self.assertTrue(self.client.wait_until(lambda: self.client.counters()["reworks"] > before["reworks"], 2.0))
        safety = self.client.wait_safety_after(time.monotonic(), 5.0)
        self.assertIsNotNone(safety, "no /two_arms/safety message")
        self.assertEqual(safety.collisions, 0, safety.last_collision)


if __name__ == "__main__":
    rospy.init_node("test_rework_service_cell")
    rostest.rosrun("multi_arm_planner", "rework_service_cell", ReworkServiceCell)
