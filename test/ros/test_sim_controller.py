#!/usr/bin/python3
"""rostest of the simulated arm controllers (launch/sim_controllers.launch, default two-arm cell, /two_arms).

Checks: joint_states at >= 100 Hz per arm; a goal built with Cell.time_parameterize succeeds and ends where it
should; the positions and velocities published during a motion are the sent trajectory's quintic spline at the
messages' stamps to 1e-6 -- evaluated by the test's own oracle (test/python/quintic_oracle.py, numpy), not by the
system's Trajectory routine the simulator samples -- and the feedback agrees with the joint_states of the same
stamp; both arms move at once; a goal stamped 1 s ahead waits; cancel stops the arm where it is; a new goal
preempts the running one (PREEMPTED at once) but the arm follows the old trajectory until the new start, then the
new one without a stop; malformed goals are rejected with the matching error code.
"""
import math
import os
import sys
import threading
import time
import unittest

import actionlib
import numpy as np
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from multi_arm_planner import Cell, Trajectory
from multi_arm_planner.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal
from multi_arm_planner.msg import FollowJointTrajectoryResult as Result

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
from quintic_oracle import msg_spline_state  # noqa: E402 -- the tests' independent spline

NS = "/two_arms/"
CELL = Cell.load()
ARMS = ["left_arm", "right_arm"]
NAMES = {arm: CELL.arm_joint_names(arm) for arm in ARMS}
HOME = {arm: np.asarray(CELL.home)[CELL.arm_slice(arm)] for arm in ARMS}
OFFSET_A = np.array([0.8, 0.3, -0.5, 0.4, -0.3, 0.6])  # ~1 s away from home
OFFSET_FAR = np.array([2.0, 0.6, -1.2, 0.9, -0.8, 1.5])  # ~1.7 s away from home


class Recorder:
    """Every joint_states message, per arm: (stamp, positions, velocities)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.msgs = {arm: [] for arm in ARMS}
        self.sub = rospy.Subscriber(NS + "joint_states", JointState, self._cb, queue_size=2000)

    def _cb(self, msg):
        for arm in ARMS:
            if list(msg.name) == NAMES[arm]:
                with self.lock:
                    self.msgs[arm].append((msg.header.stamp.to_sec(), np.array(msg.position), np.array(msg.velocity)))

    def between(self, arm, t0, t1):
        with self.lock:
            return [m for m in self.msgs[arm] if t0 <= m[0] <= t1]

    def at(self, arm, stamp):
        """The message stamped `stamp` (to 1 us), or None."""
        with self.lock:
            return next((m for m in self.msgs[arm] if abs(m[0] - stamp) < 1e-6), None)

    def latest(self, arm):
        with self.lock:
            return self.msgs[arm][-1]


def now():
    return rospy.Time.now().to_sec()


class SentGoal:
    """One goal sent with actionlib.ActionClient. (Not SimpleActionClient: its send_goal races with a server that
    answers at once, ros/actionlib#206 -- the result of an instantly rejected goal can be dropped.)"""

    def __init__(self, client, goal, feedback_cb=None):
        self.done = threading.Event()
        self.handle = client.send_goal(goal, self._transition,
                                       (lambda gh, fb: feedback_cb(fb)) if feedback_cb else None)

    def _transition(self, gh):
        if gh.get_comm_state() == actionlib.CommState.DONE:
            self.done.set()

    def wait(self, timeout):
        """(terminal GoalStatus, result), or (None, None) after timeout seconds."""
        if not self.done.wait(timeout):
            return None, None
        return self.handle.get_goal_status(), self.handle.get_result()

    def cancel(self):
        self.handle.cancel()


def point(t, q, qd=None):
    return JointTrajectoryPoint(positions=list(q), velocities=list(qd if qd is not None else []),
                                time_from_start=rospy.Duration.from_sec(t))


def raw_goal(names, points, stamp=0.0):
    traj = JointTrajectory(joint_names=list(names), points=points)
    traj.header.stamp = rospy.Time.from_sec(stamp)
    return FollowJointTrajectoryGoal(trajectory=traj)


class TestSimController(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_sim_controller_client")
        cls.rec = Recorder()
        cls.clients = {}
        for arm in ARMS:
            c = actionlib.ActionClient(NS + arm + "_controller/follow_joint_trajectory", FollowJointTrajectoryAction)
            if not c.wait_for_server(rospy.Duration(30)):
                raise RuntimeError(f"no action server for {arm}")
            cls.clients[arm] = c
        deadline = time.time() + 10
        while time.time() < deadline and not all(cls.rec.msgs[a] for a in ARMS):
            time.sleep(0.05)

    # ---- helpers ----
    def current(self, arm):
        return self.rec.latest(arm)[1]

    def motion(self, arm, target, delay=0.3):
        """(goal, sent msg) of the time-parameterised move from the current state to target, starting in delay s."""
        traj = CELL.time_parameterize(arm, [self.current(arm), target], start_time=now() + delay)
        msg = traj.to_msg()
        return FollowJointTrajectoryGoal(trajectory=msg), msg

    def target(self, arm, offset=OFFSET_A):
        """home + offset, or home when the arm is nearer to home + offset (so every move is a real one)."""
        away = HOME[arm] + offset
        q = self.current(arm)
        return away if np.abs(q - away).max() > np.abs(q - HOME[arm]).max() else HOME[arm].copy()

    def send(self, arm, goal, feedback_cb=None):
        return SentGoal(self.clients[arm], goal, feedback_cb)

    def execute(self, arm, goal, timeout, feedback_cb=None):
        state, result = self.send(arm, goal, feedback_cb).wait(timeout)
        self.assertIsNotNone(state, f"{arm}: no result within {timeout} s")
        return state, result

    def assert_follows(self, arm, msg, t0, t1, atol=1e-6):
        """The joint_states published in [t0, t1] are msg's spline by the oracle (positions and velocities)."""
        msgs = self.rec.between(arm, t0, t1)
        self.assertGreater(len(msgs), 100 * (t1 - t0) * 0.8, f"{len(msgs)} joint_states in {t1 - t0:.2f} s")
        worst_q = max(np.abs(q - msg_spline_state(msg, t)[0]).max() for t, q, _ in msgs)
        worst_v = max(np.abs(v - msg_spline_state(msg, t)[1]).max() for t, _, v in msgs)
        self.assertLess(worst_q, atol, f"positions off the sent spline by {worst_q:.3g} rad in [{t0:.3f}, {t1:.3f}]")
        self.assertLess(worst_v, atol, f"velocities off the sent spline by {worst_v:.3g} rad/s")
        return msgs

    def assert_rejected(self, arm, goal, code, words=()):
        before = self.current(arm).copy()
        state, result = self.execute(arm, goal, 5.0)
        self.assertEqual(state, GoalStatus.REJECTED, f"goal state {state}, result {result}")
        self.assertEqual(result.error_code, code, result.error_string)
        self.assertTrue(result.error_string)
        for w in words:
            self.assertIn(w, result.error_string)
        time.sleep(0.05)
        np.testing.assert_allclose(self.current(arm), before, atol=1e-12)

    # ---- tests ----
    def test_joint_states_rate(self):
        t0 = now() + 0.2
        time.sleep(2.4)
        for arm in ARMS:
            msgs = self.rec.between(arm, t0, t0 + 2.0)
            self.assertGreaterEqual(len(msgs), 200, f"{arm}: {len(msgs)} joint_states in 2 s")
            self.assertEqual(len(msgs[-1][1]), 6)
            self.assertEqual(len(msgs[-1][2]), 6)

    def test_goal_succeeds_along_the_one_spline(self):
        arm = "left_arm"
        target = self.target(arm)
        goal, msg = self.motion(arm, target)
        expected = Trajectory.from_msg(msg)
        feedback = []
        state, result = self.execute(arm, goal, expected.duration + 5, feedback.append)
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.error_string)
        self.assertEqual(result.error_code, Result.SUCCESSFUL)
        time.sleep(0.1)
        np.testing.assert_allclose(self.current(arm), target, atol=1e-3)
        # The published motion is the sent spline (by the oracle) at the messages' stamps.
        msgs = self.assert_follows(arm, msg, expected.start_time, expected.end_time)
        self.assertGreater(max(np.abs(v).max() for _, _, v in msgs), 0.5)  # it really moved
        # The feedback during the motion: desired on the sent spline, actual what joint_states published then.
        moving = [fb for fb in feedback if expected.start_time < fb.header.stamp.to_sec() < expected.end_time]
        self.assertGreater(len(moving), 50)
        for fb in moving[::10]:
            stamp = fb.header.stamp.to_sec()
            self.assertEqual(list(fb.joint_names), NAMES[arm])
            np.testing.assert_allclose(fb.desired.positions, msg_spline_state(msg, stamp)[0], atol=1e-6)
            published = self.rec.at(arm, stamp)
            self.assertIsNotNone(published, f"no joint_states stamped {stamp:.6f}")
            np.testing.assert_allclose(fb.actual.positions, published[1], atol=1e-12)
            np.testing.assert_allclose(fb.actual.velocities, published[2], atol=1e-12)

    def test_both_arms_at_once(self):
        goals = {arm: self.motion(arm, self.target(arm), delay=0.3) for arm in ARMS}
        sent = {arm: self.send(arm, goals[arm][0]) for arm in ARMS}
        for arm in ARMS:
            state, result = sent[arm].wait(10)
            self.assertEqual(state, GoalStatus.SUCCEEDED, result and result.error_string)
        intervals = {}
        for arm in ARMS:
            traj = Trajectory.from_msg(goals[arm][1])
            moving = [t for t, _, v in self.rec.between(arm, traj.start_time - 1, traj.end_time + 1)
                      if np.abs(v).max() > 1e-3]
            self.assertTrue(moving, f"{arm} never moved")
            intervals[arm] = (min(moving), max(moving))
        overlap = min(i[1] for i in intervals.values()) - max(i[0] for i in intervals.values())
        self.assertGreater(overlap, 0.5, f"motions {intervals} hardly overlap")

    def test_future_stamp_waits(self):
        arm = "right_arm"
        before = self.current(arm).copy()
        goal, msg = self.motion(arm, self.target(arm), delay=1.0)
        start = msg.header.stamp.to_sec()
        sent = now()
        state, result = self.execute(arm, goal, 10)
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.error_string)
        waiting = self.rec.between(arm, sent, start - 1e-6)
        self.assertGreater(len(waiting), 80)  # ~1 s of samples before the start
        self.assertLess(max(np.abs(q - before).max() for _, q, _ in waiting), 1e-9)
        self.assertLess(max(np.abs(v).max() for _, _, v in waiting), 1e-9)
        moved = self.rec.between(arm, start + 0.3, start + 0.4)
        self.assertGreater(np.abs(moved[0][1] - before).max(), 1e-3)

    def test_cancel_stops_the_arm(self):
        # It decelerates straight on and comes to rest: the accelerations computed from the published joint states
        # keep the arm's acceleration limits (within numerical noise), and it then holds where it stopped.
        arm = "left_arm"
        start_q = self.current(arm).copy()
        target = self.target(arm, OFFSET_FAR)
        goal, msg = self.motion(arm, target, delay=0.1)
        sent = self.send(arm, goal)
        # Cancelled half-way (by where the arm is, not by a sleep a loaded machine stretches): its stop, straight on,
        # ends well short of the target.
        deadline = time.time() + 10.0
        while np.abs(self.current(arm) - start_q).max() < 0.5 * np.abs(target - start_q).max() \
                and time.time() < deadline:
            time.sleep(0.005)
        t_cancel = now()
        sent.cancel()
        state, result = sent.wait(5)
        self.assertEqual(state, GoalStatus.PREEMPTED)
        self.assertIn("canceled", result.error_string)
        time.sleep(2.0)
        after = self.rec.between(arm, t_cancel - 0.1, now())
        self.assertGreater(len(after), 50)  # ~260 at 125 Hz; a loaded machine delivers fewer
        t = np.array([m[0] for m in after])
        q = np.array([m[1] for m in after])
        v = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
        a = ((q[2:] - q[1:-1]) / (t[2:] - t[1:-1])[:, None] - (q[1:-1] - q[:-2]) / (t[1:-1] - t[:-2])[:, None]) \
            / (0.5 * (t[2:] - t[:-2]))[:, None]
        limit = np.asarray(CELL.joint_limits(arm), dtype=float)[:, 3]
        self.assertTrue(np.all(np.abs(a) <= limit * 1.01 + 0.05), f"accelerations {np.abs(a).max(axis=0)}")
        moving = np.flatnonzero(np.abs(v).max(axis=1) > 1e-6)
        self.assertTrue(moving.size and t[moving[-1]] < now() - 0.3, "still moving long after the cancel")
        held = q[-1]
        rest = [m for m in after if m[0] > t[moving[-1]] + 0.02]
        self.assertGreater(len(rest), 5)
        self.assertLess(max(np.abs(m[1] - held).max() for m in rest), 1e-6)
        self.assertLess(max(np.abs(m[2]).max() for m in rest), 1e-12)
        self.assertGreater(np.abs(held - start_q).max(), 0.05, "stopped before it moved")
        self.assertGreater(np.abs(held - target).max(), 0.05, "reached the target before the cancel")

    def test_new_goal_preempts_and_takes_over_from_the_moving_arm(self):
        arm = "right_arm"
        target = self.target(arm, OFFSET_FAR)
        first, _ = self.motion(arm, target, delay=0.1)
        old = self.send(arm, first)
        time.sleep(0.8)
        # "Go to home in 2 s" from now: a single point, bridged from the arm's moving state when it arrives.
        second = raw_goal(NAMES[arm], [point(2.0, HOME[arm])])
        sent = now()
        state, result = self.execute(arm, second, 10)
        old_state, old_result = old.wait(2)
        self.assertEqual(old_state, GoalStatus.PREEMPTED)
        self.assertIn("preempted", old_result.error_string)
        self.assertEqual(state, GoalStatus.SUCCEEDED, result.error_string)
        time.sleep(0.05)
        np.testing.assert_allclose(self.current(arm), HOME[arm], atol=1e-3)
        # No stop at the replacement: the arm moves through it, its speed continuous (no jump to rest).
        around = self.rec.between(arm, sent - 0.1, sent + 0.2)
        self.assertGreater(len(around), 10)
        speeds = [(round(t - sent, 3), round(float(np.abs(v).max()), 3)) for t, _, v in around]
        self.assertGreater(min(v for _, v in speeds), 0.05, f"(time from the second goal, speed): {speeds}")
        jumps = max(np.abs(b[2] - a[2]).max() for a, b in zip(around, around[1:]))
        self.assertLess(jumps, 0.1, f"the speed jumped by {jumps:.3f} rad/s between two cycles")

    def test_a_goal_for_the_end_of_the_running_one_continues_it(self):
        """The commander's pipelining: the next motion, starting exactly where and when the current one ends (at
        rest), sent while the current one runs."""
        arm = "left_arm"
        start_q = self.current(arm).copy()
        target = self.target(arm)
        first_goal, first = self.motion(arm, target, delay=0.3)
        first_end = Trajectory.from_msg(first).end_time
        old = self.send(arm, first_goal)
        time.sleep(0.6)  # the first motion is under way
        second = CELL.time_parameterize(arm, [target, start_q], start_time=first_end).to_msg()
        second_end = Trajectory.from_msg(second).end_time
        new = self.send(arm, FollowJointTrajectoryGoal(trajectory=second))
        old_state, old_result = old.wait(2)
        self.assertEqual(old_state, GoalStatus.PREEMPTED, "the first goal was not preempted at once")
        state, result = new.wait(second_end - now() + 5)
        self.assertEqual(state, GoalStatus.SUCCEEDED, result and result.error_string)
        start = first.header.stamp.to_sec()
        self.assertLess(now(), second_end + 1.0)
        # The first trajectory to its end, then the second one, by the oracle.
        self.assert_follows(arm, first, start, first_end)
        self.assert_follows(arm, second, first_end, second_end)
        # Continuously: between the first start and the second end the arm rests for no more than an instant.
        moving = [t for t, _, v in self.rec.between(arm, start, second_end) if np.abs(v).max() > 1e-6]
        self.assertLess(moving[0] - start, 0.05)
        self.assertLess(second_end - moving[-1], 0.05)
        gap = max(np.diff(moving))
        self.assertLess(gap, 0.05, f"the arm held still for {gap:.3f} s between the two motions")
        np.testing.assert_allclose(self.current(arm), start_q, atol=1e-3)

    def test_malformed_goals_rejected(self):
        arm = "left_arm"
        q = self.current(arm)
        names = NAMES[arm]
        wrong = list(names)
        wrong[2] = "left_elbow_joint_typo"
        self.assert_rejected(arm, raw_goal(wrong, [point(1.0, q)]), Result.INVALID_JOINTS, ["left_elbow_joint_typo"])
        self.assert_rejected(arm, raw_goal(NAMES["right_arm"], [point(1.0, q)]), Result.INVALID_JOINTS)
        self.assert_rejected(arm, raw_goal(names[:5], [point(1.0, q[:5])]), Result.INVALID_JOINTS)
        self.assert_rejected(arm, raw_goal(names, [point(0.5, q), point(0.3, q)]), Result.INVALID_GOAL,
                             ["increase"])
        self.assert_rejected(arm, raw_goal(names, []), Result.INVALID_GOAL)
        self.assert_rejected(arm, raw_goal(names, [point(1.0, q[:5])]), Result.INVALID_GOAL)
        self.assert_rejected(arm, raw_goal(names, [point(1.0, [math.nan] + list(q[1:]))]), Result.INVALID_GOAL)
        beyond = q.copy()
        beyond[0] = 3.5
        self.assert_rejected(arm, raw_goal(names, [point(5.0, beyond)]), Result.INVALID_GOAL, ["limits"])
        # Too fast: 1 rad in 0.2 s (the quintic peaks at 9.4 rad/s > 3.15), and a point velocity of 4 rad/s.
        fast = q + np.array([1.0, 0, 0, 0, 0, 0])
        self.assert_rejected(arm, raw_goal(names, [point(0.2, fast)]), Result.INVALID_GOAL, ["velocity limit"])
        rest = [0.0] * 6
        self.assert_rejected(arm, raw_goal(names, [point(0.0, q, rest), point(1.0, q, [4.0, 0, 0, 0, 0, 0]),
                                                   point(2.0, q, rest)], stamp=now() + 0.5),
                             Result.INVALID_GOAL, ["velocity limit"])
        # A first point at time_from_start 0 far from the current state.
        self.assert_rejected(arm, raw_goal(names, [point(0.0, fast), point(1.0, fast)], stamp=now() + 0.5),
                             Result.INVALID_GOAL, ["time_from_start"])
        # Stamped 10 s ago, 1 s long.
        self.assert_rejected(arm, raw_goal(names, [point(0.0, q), point(1.0, q)], stamp=now() - 10.0),
                             Result.OLD_HEADER_TIMESTAMP)


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "sim_controller", TestSimController)
