#!/usr/bin/python3
"""rostest of a four-arm cell (launch/cell.launch config:=config/four_arms.yaml, namespace /four_arms).

* The launch started everything from the configuration alone: one simulated controller per arm (each serving its
  follow_joint_trajectory action), and the commander's status lists the four arms.
* The test suite (`test_suite --run all --ns /four_arms`, fixed seed) passes every test, with both pairs of arms
  (south: south_west/south_east, north: north_east/north_west) doing the paper's scenarios; its report names goals
  of all four arms.
* This test's own witness (a CellClient of its own) agrees: every goal of the report ended as reported, all four
  arms moved at the same time in the synchronized test, the safety monitor saw zero collisions.
"""
import json
import os
import subprocess
import tempfile
import unittest

import rosgraph
import rospy
import rostest

from multi_arm_planner import Cell
from multi_arm_planner.cell_client import CellClient

NS = "/four_arms"
SEED = 2021
ARMS = ["south_west_arm", "south_east_arm", "north_west_arm", "north_east_arm"]


class TestFourArms(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_four_arms")
        cls.cell = Cell.from_text(rospy.get_param(NS + "/cell_config"))
        cls.witness = CellClient.for_cell(cls.cell, NS)
        missing = cls.witness.wait_ready(90.0)
        if missing:
            raise AssertionError(f"the four-arm cell did not come up: {missing}")

    def test_1_the_launch_made_every_arm_from_the_configuration(self):
        self.assertEqual(self.cell.arms, ARMS)
        topics = {name for name, _ in rosgraph.Master("/test_four_arms").getPublishedTopics("")}
        for arm in ARMS:
            self.assertIn(f"{NS}/{arm}_controller/follow_joint_trajectory/status", topics)
        status = self.witness.status()
        self.assertEqual([a.arm for a in status.arms], ARMS)

    def test_2_the_paper_suite_passes_on_both_pairs(self):
        with tempfile.TemporaryDirectory() as tmp:
            report_path = os.path.join(tmp, "report.json")
            proc = subprocess.run(["rosrun", "multi_arm_planner", "test_suite", "--run", "all", "--ns", NS, "--seed",
                                   str(SEED), "--report", report_path], text=True, stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, timeout=240)
            print(proc.stdout)
            report = None
            if os.path.exists(report_path):
                with open(report_path) as f:
                    report = json.load(f)
        # what failed leads the message: a CI page shows only its start
        failed = [f"{t['name']}: " + "; ".join(c["text"] for c in t["checks"] if not c["ok"])
                  for t in (report or {"tests": []})["tests"] if not t["passed"]]
        self.assertEqual(proc.returncode, 0, "\n".join(failed) + "\n" + proc.stdout[-3000:])
        self.assertIsNotNone(report, proc.stdout[-3000:])
        tests = report["tests"]
        self.assertEqual(failed, [])
        goals = [g for t in tests for g in t["goals"]]
        self.assertEqual({g["arm"] for g in goals}, set(ARMS))
        for g in goals:  # the witness saw each goal end as the suite reported
            seen = self.witness.outcome(g["id"])
            self.assertIsNotNone(seen, f"goal {g['id']}: no outcome seen")
            self.assertEqual(seen.event, g["outcome"], f"goal {g['id']}")
        synchronized = next(t for t in tests if t["name"] == "synchronized")
        self.assertTrue(any("all 4 arms moved at the same time" in c["text"] and c["ok"]
                            for c in synchronized["checks"]), synchronized["checks"])
        for name in ("end_poses_conflict", "collision_during_execution"):
            test = next(t for t in tests if t["name"] == name)
            self.assertEqual({g["arm"] for g in test["goals"]}, set(ARMS), name)
        safety = self.witness.safety()[0]
        self.assertIsNotNone(safety)
        self.assertEqual(safety.collisions, 0, safety.last_collision)


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "four_arms", TestFourArms)
