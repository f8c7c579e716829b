#!/usr/bin/python3
"""rostest of the interactive test suite (scripts/test_suite, multi_arm_planner.test_suite) against the whole cell
(launch/two_arms.launch, namespace /two_arms).

* Offline (ROS-free, the suite's module and the Planner on the default cell): every pre-selected goal is the IK
  solution the commander's naive plan picks from home and leads straight back home; the collision pair's naive moves
  collide only while the left arm moves; both arms reach the middle pose but not together; the synchronized moves
  never meet;
  random pairs are valid, above the ground and lead home; the menu's answers.
* `test_suite --list`.
* `test_suite --run all --seed SEED --report FILE`: exit code 0, every test of the complete suite in order and passed,
  and this test's own witness (a CellClient of its own: the goal events, the status, /two_arms/safety) agreeing: every
  goal's outcome as reported, the synchronized plans overlapping in time, the conflicting goal waiting or refused,
  the collision test's right-arm plan reworked and the reworks counter up, zero collisions.
* The menu from stdin: with the left arm parked away, "1\\nq\\n" brings both arms to the home joint state.
"""
import json
import os
import subprocess
import tempfile
import time
import unittest

import numpy as np
import rospy
import rostest

from multi_arm_planner import Cell
from multi_arm_planner.cell_client import CellClient
from multi_arm_planner.planner import Planner
from multi_arm_planner.test_suite import (CROSS_LEFT, CROSS_RIGHT, HOME, MIDDLE, RANDOM_Z_MIN, SINGLE_RIGHT,
                                          SYNC_LEFT, SYNC_RIGHT, home_route, naive_goal, parse_choice,
                                          random_goal_pairs, same_joints, waited_for)
from multi_arm_planner.trajectory import Trajectory

CELL = Cell.load()  # main thread only (a Cell is not thread safe)
SEED = 2021  # the complete suite's random poses, fixed so that a failure can be replayed with --seed
SUITE_ORDER = ["home", "single_arm", "home", "synchronized", "home", "end_poses_conflict", "home",
               "collision_during_execution", "home", "random_poses", "home"]


def full_state(**arms):
    q = CELL.home.copy()
    for arm, q_arm in arms.items():
        q[CELL.arm_slice(arm)] = q_arm
    return q


def interval(plan):
    """(start, end) ROS time of a `committed` event's trajectory."""
    return plan.start_time.to_sec(), plan.end_time.to_sec()


class TestTestSuite(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_test_suite")
        cls.witness = CellClient.for_cell(CELL)
        missing = cls.witness.wait_ready(60.0)
        if missing:
            raise RuntimeError(f"the cell did not come up within 60 s ({missing})")

    def wait_for(self, predicate, timeout, what):
        deadline = time.time() + timeout
        while time.time() < deadline:
            value = predicate()
            if value:
                return value
            time.sleep(0.02)
        self.fail(f"timed out after {timeout} s waiting for {what}")

    def run_suite(self, *args, stdin=None):
        """rosrun multi_arm_planner test_suite ARGS; returns the CompletedProcess (its output also goes to ours)."""
        proc = subprocess.run(["rosrun", "multi_arm_planner", "test_suite", *args], input=stdin, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=180)
        how = " ".join(args) if args else f"(the menu, stdin {stdin!r})"
        print(f"---- test_suite {how}: exit code {proc.returncode} ----\n{proc.stdout}", flush=True)
        return proc

    def assert_no_collisions(self):
        t = time.monotonic()
        msg = self.wait_for(lambda: self.witness.wait_safety_after(t + 0.2, 0.0), 5.0, "a safety message")
        self.assertEqual(msg.collisions, 0, f"the safety monitor saw collisions, last {msg.last_collision!r}")
        self.assertEqual(msg.last_collision, "")

    # ---- offline: the pre-selected poses do what their tests say -------------------------------------------------
    def test_0a_preselected_goals_are_what_the_commander_reaches_and_lead_home(self):
        for arm, q in (("right_arm", SINGLE_RIGHT), ("left_arm", SYNC_LEFT), ("right_arm", SYNC_RIGHT),
                       ("left_arm", CROSS_LEFT), ("right_arm", CROSS_RIGHT)):
            reached = naive_goal(CELL, arm, HOME, CELL.fk(arm, q))
            self.assertTrue(same_joints(reached, q), f"{arm} to {q.tolist()} ends in {reached}")
        for arm in CELL.arms:
            reached = naive_goal(CELL, arm, HOME, MIDDLE)
            self.assertIsNotNone(reached, f"{arm} cannot reach the middle pose from home")
            self.assertTrue(same_joints(naive_goal(CELL, arm, reached, CELL.fk(arm, HOME)), HOME), arm)
        for arm, q in (("right_arm", SINGLE_RIGHT), ("left_arm", SYNC_LEFT), ("right_arm", SYNC_RIGHT),
                       ("left_arm", CROSS_LEFT), ("right_arm", CROSS_RIGHT)):
            self.assertTrue(same_joints(naive_goal(CELL, arm, q, CELL.fk(arm, HOME)), HOME), f"{arm} from {q}")

    def test_0b_collision_pair_collides_only_while_the_left_arm_moves(self):
        planner = Planner(CELL, "birrt")
        left = CELL.naive_plan("left_arm", HOME, CELL.fk("left_arm", CROSS_LEFT), 100.0)
        self.assertTrue(left.success, left.reason)
        for what, left_motion in (("at home", HOME), ("parked at its goal", CROSS_LEFT)):
            right = CELL.naive_plan("right_arm", HOME, CELL.fk("right_arm", CROSS_RIGHT), 100.0)
            checker = planner.collision_checker("right_arm", {"left_arm": left_motion})
            self.assertTrue(checker.is_trajectory_valid("right_arm", right.trajectory),
                            f"the right arm's move collides with the left arm {what}")
        for delay in (0.0, 0.25, 0.5):  # the right arm's move planned up to 0.5 s after the left's
            right = CELL.naive_plan("right_arm", HOME, CELL.fk("right_arm", CROSS_RIGHT), 100.0 + delay)
            checker = planner.collision_checker("right_arm", {"left_arm": left.trajectory})
            self.assertFalse(checker.is_trajectory_valid("right_arm", right.trajectory),
                             f"starting {delay} s after the left arm, the right arm's move misses it")

    def test_0c_middle_pose_reachable_by_both_arms_but_not_together(self):
        left_at_middle = naive_goal(CELL, "left_arm", HOME, MIDDLE)
        right_at_middle = naive_goal(CELL, "right_arm", HOME, MIDDLE)
        self.assertFalse(CELL.check(full_state(left_arm=left_at_middle, right_arm=right_at_middle)))
        refused = Planner(CELL, "birrt").plan("right_arm", HOME, MIDDLE, {"left_arm": left_at_middle}, now=100.0)
        self.assertIsNone(refused.trajectory, "the right arm planned to where the left arm rests")
        self.assertIn("left_arm", refused.reason)

    def test_0d_synchronized_moves_never_meet(self):
        self.assertTrue(CELL.check(full_state(left_arm=SYNC_LEFT, right_arm=SYNC_RIGHT)))
        planner = Planner(CELL, "birrt")
        left = CELL.naive_plan("left_arm", HOME, CELL.fk("left_arm", SYNC_LEFT), 100.0)
        for delay in (0.0, 0.25, 0.5):
            right = CELL.naive_plan("right_arm", HOME, CELL.fk("right_arm", SYNC_RIGHT), 100.0 + delay)
            checker = planner.collision_checker("right_arm", {"left_arm": left.trajectory})
            self.assertTrue(checker.is_trajectory_valid("right_arm", right.trajectory), f"{delay} s later")

    def test_0e_random_pairs_are_valid_above_ground_and_lead_home(self):
        pairs, tallies = random_goal_pairs(CELL, np.random.default_rng(7), 5)
        self.assertEqual(len(pairs), 5)
        self.assertEqual(tallies["drawn"] - 5, sum(v for k, v in tallies.items() if k != "drawn"), tallies)
        for pair in pairs:
            self.assertTrue(CELL.check(full_state(**{arm: q for arm, (q, _) in pair.items()})))
            for arm, (q, pose) in pair.items():
                limits = np.array(CELL.joint_limits(arm))[:, :2]
                self.assertTrue(np.all(q >= limits[:, 0]) and np.all(q <= limits[:, 1]))
                self.assertGreaterEqual(pose[2, 3], RANDOM_Z_MIN)
                np.testing.assert_allclose(CELL.fk(arm, q), pose, atol=1e-12)
                self.assertTrue(home_route(CELL, arm, naive_goal(CELL, arm, HOME, pose))[1])

    def test_0f_menu_answers(self):
        self.assertEqual([parse_choice(a) for a in ("0", "1", "5", " 6\n", "single_arm", "all", "q", "7", "x", "")],
                         ["all", "home", "collision_during_execution", "random_poses", "single_arm", "all", "quit",
                          None, None, None])

    # ---- the script against the running cell ---------------------------------------------------------------------
    def test_1_list(self):
        proc = self.run_suite("--list")
        self.assertEqual(proc.returncode, 0, proc.stderr)
        self.assertEqual([line.split(":")[0] for line in proc.stdout.splitlines()],
                         ["all", "home", "single_arm", "synchronized", "end_poses_conflict",
                          "collision_during_execution", "random_poses"])

    def test_2_complete_suite(self):
        reworks_before = self.witness.status().reworks
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "report.json")
            proc = self.run_suite("--run", "all", "--seed", str(SEED), "--report", path)
            with open(path) as f:
                tests = json.load(f)["tests"]
        self.assertEqual(proc.returncode, 0, proc.stderr[-2000:])
        self.assertEqual(proc.stdout.strip().splitlines()[-1], f"{len(SUITE_ORDER)} passed, 0 failed")
        self.assertEqual([t["name"] for t in tests], SUITE_ORDER)
        for t in tests:
            failed = [c["text"] for c in t["checks"] if not c["ok"]]
            self.assertTrue(t["passed"] and not failed, f"{t['name']}: {failed}")
            self.assertTrue(any(c["text"].startswith("safety monitor: no new collision") for c in t["checks"]),
                            t["name"])
            for g in t["goals"]:
                out = self.wait_for(lambda: self.witness.outcome(g["id"]), 2.0, f"goal {g['id']}'s outcome")
                self.assertEqual((out.arm, out.event), (g["outcome_arm"], g["outcome"]),
                                 f"{t['name']}: goal {g['id']} as its events tell it")
        by_name = {t["name"]: t["goals"] for t in tests if t["name"] != "home"}

        (single,) = by_name["single_arm"]
        self.assertEqual((single["arm"], single["outcome"]), ("right_arm", "reached"))

        plans = [self.witness.committed(g["id"]) for g in by_name["synchronized"]]
        self.assertEqual([(g["arm"], g["outcome"]) for g in by_name["synchronized"]],
                         [("left_arm", "reached"), ("right_arm", "reached")])
        self.assertTrue(all(len(p) == 1 and p[0].reworks == 0 for p in plans), plans)
        (l0, l1), (r0, r1) = interval(plans[0][0]), interval(plans[1][0])
        self.assertGreater(min(l1, r1) - max(l0, r0), 0.5 * min(l1 - l0, r1 - r0), "the planned motions' overlap")

        left, right = by_name["end_poses_conflict"]
        self.assertEqual(left["outcome"], "reached")
        right_plans = self.witness.committed(right["id"])
        if right["outcome"] == "reached":  # waited for the left arm to make way
            self.assertGreater(right_plans[0].attempt, 1, "the right goal was not refused first")
            self.assertTrue(self.witness.events(right["id"], ("make_way",)), "the left arm was not asked to make way")
            left_arrival = interval(self.witness.committed(left["id"])[0])[1]
            self.assertGreaterEqual(interval(right_plans[0])[0], left_arrival, "the right arm set off too early")
        else:
            self.assertEqual(right["outcome"], "discarded")
            self.assertEqual(right_plans, [])

        # The last try's pair (a try whose Rework failed within its budget is repeated from home).
        left, right = [g for g in by_name["collision_during_execution"] if not g["what"].startswith("home")][-2:]
        self.assertEqual([left["outcome"], right["outcome"]], ["reached", "reached"])
        sweep = {"left_arm": Trajectory.from_msg(self.witness.committed(left["id"])[-1].trajectory)}
        right_plans = self.witness.committed(right["id"])
        reworked = any(p.reworks > 0 for p in right_plans)
        # Reworked around the sweep, or (when that arrives sooner) waiting at its start, or starting later, until the
        # left arm has passed.
        self.assertTrue(reworked or any(waited_for(CELL, p, sweep) > 0 for p in right_plans),
                        "the collision test's right-arm plan neither reworked nor waited for the left arm")
        if reworked:
            self.assertGreater(self.witness.status().reworks, reworks_before)

        randoms = [g for g in by_name["random_poses"] if g["what"].startswith("random pose")]
        self.assertEqual(len(randoms), 4)  # two pairs
        for g in randoms:
            self.assertIn(g["outcome"], ("reached", "discarded"), g)
        self.assert_no_collisions()

    def test_3_menu_from_stdin(self):
        # The left arm parked away from home first, so that "1" (home) really moves it.
        parked = self.witness.wait_outcome(self.witness.send(CELL.fk("left_arm", SYNC_LEFT), "left_arm"), 20.0)
        self.assertIsNotNone(parked, "the parking goal had no outcome within 20 s")
        self.assertEqual((parked.arm, parked.event), ("left_arm", "reached"))

        since = self.witness.now()
        proc = self.run_suite(stdin="1\nq\n")
        self.assertEqual(proc.returncode, 0, proc.stderr[-2000:])
        for line in ("  0  Complete suite", "  1  Starting position (home)", "  q  Quit",
                     "== home: Starting position (home) ==", "1 passed, 0 failed"):
            self.assertIn(line, proc.stdout)
        self.assertEqual(proc.stdout.count("choice> "), 2)  # asked again after the test, then quit
        menu_goals = [e.goal_id for e in self.witness.received(since)]
        self.assertTrue(menu_goals, "the menu sent no goal")
        for goal_id in menu_goals:
            out = self.wait_for(lambda: self.witness.outcome(goal_id), 2.0, f"goal {goal_id}'s outcome")
            self.assertEqual(out.event, "reached", f"goal {goal_id}: {out.event} ({out.reason})")
        time.sleep(0.3)  # a status published after the last motion ended
        for s in self.witness.status().arms:
            self.assertTrue(same_joints(np.array(s.joint_positions), HOME), f"{s.arm}: {list(s.joint_positions)}")
        self.assert_no_collisions()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "interactive_test_suite", TestTestSuite)
