#!/usr/bin/python3
"""rostest of the safety monitor (launch/safety_monitor.launch beside launch/sim_controllers.launch, /two_arms).

Checks: a safe right-arm pan move out and back -> /two_arms/safety at >= 9 Hz, collisions 0, finite distances that
follow the motion; then the left arm driven home -> (0, -0.2, 0, 0, 0, 0) into the upright right arm (the simulated
controller executes it) -> collisions >= 2 (events of both kinds, "joint-state" and "planned-motion", logged as
errors), last_collision naming a left_ and a right_ link, and a persisting contact not counted again.
"""
import math
import re
import threading
import time
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState

from multi_arm_planner import Cell
from multi_arm_planner.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal, SafetyStatus

NS = "/two_arms/"
MONITOR = NS + "safety_monitor"
CELL = Cell.load()
ARMS = ["left_arm", "right_arm"]
NAMES = {arm: CELL.arm_joint_names(arm) for arm in ARMS}
CROSSING_LEFT = np.array([0.0, -0.2, 0.0, 0.0, 0.0, 0.0])


def now():
    return rospy.Time.now().to_sec()


class Recorder:
    """Every /two_arms/safety message with its arrival time, the latest joint positions, the monitor's errors."""

    def __init__(self):
        self.lock = threading.Lock()
        self.safety = []
        self.joints = {}
        self.errors = []
        self.subs = [rospy.Subscriber(NS + "safety", SafetyStatus, self._on_safety, queue_size=100),
                     rospy.Subscriber(NS + "joint_states", JointState, self._on_joints, queue_size=500),
                     rospy.Subscriber("/rosout", Log, self._on_log, queue_size=500)]

    def _on_safety(self, msg):
        with self.lock:
            self.safety.append((now(), msg))

    def _on_joints(self, msg):
        with self.lock:
            self.joints.update(zip(msg.name, msg.position))

    def _on_log(self, msg):
        if msg.name == MONITOR and msg.level >= Log.ERROR:
            with self.lock:
                self.errors.append(msg.msg)

    def between(self, t0, t1):
        with self.lock:
            return [m for t, m in self.safety if t0 <= t <= t1]

    def last(self):
        with self.lock:
            return self.safety[-1][1] if self.safety else None

    def current(self, arm):
        with self.lock:
            return np.array([self.joints[j] for j in NAMES[arm]])

    def has_joints(self):
        with self.lock:
            return all(j in self.joints for arm in ARMS for j in NAMES[arm])


def wait_for(predicate, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


class TestSafetyMonitor(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_safety_monitor_client")
        cls.rec = Recorder()
        cls.clients = {}
        for arm in ARMS:
            c = actionlib.ActionClient(NS + arm + "_controller/follow_joint_trajectory", FollowJointTrajectoryAction)
            if not c.wait_for_server(rospy.Duration(30)):
                raise RuntimeError(f"no action server for {arm}")
            cls.clients[arm] = c
        if not wait_for(cls.rec.has_joints, 10):
            raise RuntimeError("no joint_states of every joint")

        def monitoring():
            last = cls.rec.last()
            return last is not None and math.isfinite(last.min_arm_arm_distance)

        if not wait_for(monitoring, 20):
            raise RuntimeError(f"/two_arms/safety never reported finite distances (last: {cls.rec.last()})")

    def execute(self, arm, waypoints, delay=0.2):
        """Sends the time-parameterised move through waypoints (from the current state), stamped now + delay;
        returns (final GoalStatus, trajectory) once it is done."""
        traj = CELL.time_parameterize(arm, [self.rec.current(arm)] + list(waypoints), start_time=now() + delay)
        done = threading.Event()
        handle = self.clients[arm].send_goal(
            FollowJointTrajectoryGoal(trajectory=traj.to_msg()),
            lambda gh: done.set() if gh.get_comm_state() == actionlib.CommState.DONE else None)
        self.assertTrue(done.wait(traj.duration + delay + 10), f"{arm}: no result")
        return handle.get_goal_status(), traj

    def test_1_safe_motion_no_event(self):
        arm = "right_arm"
        home = self.rec.current(arm)
        before = self.rec.last().min_arm_arm_distance
        t0 = now()
        state, traj = self.execute(arm, [home + [0.3, 0, 0, 0, 0, 0], home])
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        wait_for(lambda: now() > t0 + 3.5, 10)
        msgs = self.rec.between(t0, t0 + 3.5)
        steady = self.rec.between(t0 + 0.5, t0 + 3.0)
        self.assertGreaterEqual(len(steady), 9 * 2.5 - 1, f"{len(steady)} safety messages in 2.5 s")
        for m in msgs:
            self.assertEqual(m.collisions, 0, m.last_collision)
            self.assertEqual(m.last_collision, "")
            self.assertTrue(math.isfinite(m.min_arm_arm_distance) and m.min_arm_arm_distance > 0.1, m)
            self.assertTrue(math.isfinite(m.min_arm_environment_distance) and m.min_arm_environment_distance > 0, m)
            self.assertLessEqual(m.min_arm_arm_distance_ever, m.min_arm_arm_distance + 1e-12)
        # The pan brings the right arm's shoulder offset toward the left arm: the distance followed the motion.
        during = [m.min_arm_arm_distance for m in msgs]
        self.assertLess(min(during), before - 0.01, f"arm-arm distance {before:.4f} -> min {min(during):.4f}")
        self.assertAlmostEqual(during[-1], before, delta=1e-3)  # back at home
        ever = [m.min_arm_arm_distance_ever for m in msgs]
        self.assertTrue(all(b <= a for a, b in zip(ever, ever[1:])))

    def test_2_collision_counted(self):
        state, traj = self.execute("left_arm", [CROSSING_LEFT])
        self.assertEqual(state, GoalStatus.SUCCEEDED)  # the simulated controller does not check collisions
        self.assertTrue(wait_for(lambda: self.rec.last().collisions >= 2, 5), f"last: {self.rec.last()}")
        m = self.rec.last()
        match = re.fullmatch(r"(\S+) / (\S+) at ([0-9.]+)", m.last_collision)
        self.assertIsNotNone(match, m.last_collision)
        bodies = sorted(match.group(1, 2))
        self.assertTrue(bodies[0].startswith("left_") and bodies[0].endswith("_link"), m.last_collision)
        self.assertTrue(bodies[1].startswith("right_") and bodies[1].endswith("_link"), m.last_collision)
        self.assertTrue(traj.start_time <= float(match.group(3)) <= now(), m.last_collision)
        self.assertEqual(m.min_arm_arm_distance, 0.0)
        self.assertEqual(m.min_arm_arm_distance_ever, 0.0)
        # Both kinds of event were logged as errors by the monitor.
        self.assertTrue(wait_for(lambda: any("planned-motion" in e for e in self.rec.errors)
                                 and any("joint-state" in e for e in self.rec.errors), 3), self.rec.errors)
        # The arms now rest in contact: events, not messages, are counted.
        time.sleep(0.5)
        settled = self.rec.last().collisions
        time.sleep(1.0)
        self.assertEqual(self.rec.last().collisions, settled)
        self.assertEqual(len(self.rec.errors), settled)

    def test_3_collision_of_a_replaced_trajectory_before_the_new_start(self):
        """The commander's pipelining: the next goal (back home) is sent while the left arm is on its way into the
        right arm, for the moment that motion ends. The controller follows the old trajectory until then (JTC's
        replacement), and so must the monitor's model of it: the planned-motion event comes from the old trajectory,
        before the new start -- not from the new goal's first point at its start."""
        arm = "left_arm"
        state, _ = self.execute(arm, [CELL.home[CELL.arm_slice(arm)]])  # out of the contact of test_2
        self.assertEqual(state, GoalStatus.SUCCEEDED)
        time.sleep(0.3)
        before = self.rec.last().collisions
        errors_before = len(self.rec.errors)
        into = CELL.time_parameterize(arm, [self.rec.current(arm), CROSSING_LEFT], start_time=now() + 0.3)
        back = CELL.time_parameterize(arm, [CROSSING_LEFT, self.rec.current(arm)], start_time=into.end_time)
        done = threading.Event()
        first = self.clients[arm].send_goal(FollowJointTrajectoryGoal(trajectory=into.to_msg()))
        time.sleep(0.2)  # before the first motion starts: the second goal arrives long before the contact
        second = self.clients[arm].send_goal(
            FollowJointTrajectoryGoal(trajectory=back.to_msg()),
            lambda gh: done.set() if gh.get_comm_state() == actionlib.CommState.DONE else None)
        self.assertTrue(done.wait(back.end_time - now() + 10), "no result for the second goal")
        self.assertEqual(first.get_goal_status(), GoalStatus.PREEMPTED)
        self.assertEqual(second.get_goal_status(), GoalStatus.SUCCEEDED)
        self.assertTrue(wait_for(lambda: self.rec.last().collisions > before, 3), f"last: {self.rec.last()}")
        planned = [e for e in self.rec.errors[errors_before:] if "planned-motion" in e]
        self.assertTrue(planned, self.rec.errors[errors_before:])
        t = float(re.search(r"at t = ([0-9.]+)", planned[0]).group(1))
        self.assertTrue(into.start_time < t < back.start_time - 0.05,
                        f"event at {t:.3f}, the old trajectory runs {into.start_time:.3f}..{back.start_time:.3f}")


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "safety_monitor", TestSafetyMonitor)
