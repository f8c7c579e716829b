#!/usr/bin/python3
"""rostest of rework_server (launch/state_validity.launch, default two-arm cell, namespace /two_arms).

The right arm is reworked from home to a goal next to the left arm, which is parked in front of it or moving
there, with every planner. Every answer is re-checked independently: the returned trajectory is sampled every
5 ms with the quintic Hermite spline through its points (the spline joint_trajectory_controller executes) and
each full-cell state is sent to check_state_validity. Also: an impossible goal (inside a sphere added through
edit_environment, which reaches rework_server over the latched environment topic) fails within its budget, and
malformed requests are answered with an `error` while the server keeps answering.
"""
import math
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import Pose
from multi_arm_planner.msg import Environment, EnvironmentObject
from multi_arm_planner.srv import (CheckStateValidity, CheckStateValidityRequest, ComputeFK, ComputeFKRequest,
                                   EditEnvironment, EditEnvironmentRequest, Rework, ReworkRequest)
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

NS = "/two_arms/"
SERVICE_TIMEOUT = 30.0
DT = 0.005  # dense re-check step (s)

ARM_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint"]
LEFT = ["left_" + j for j in ARM_JOINTS]
RIGHT = ["right_" + j for j in ARM_JOINTS]
JOINTS = LEFT + RIGHT

# From the core's tests (the paper's Table I trial): the left arm's tool in front of it, a right-arm goal near it.
L = [1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998, 1.2200879940265308,
     -1.5707963267948961]
G = [-0.654, -1.828, -1.761, 0.448, 0.654, 1.571]
H = [0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0]

PLANNERS = ["rrt", "rrt_star", "birrt", "birrt_star"]
SPHERE = "rework_test_melon"


def joint_state(names, positions):
    js = JointState()
    js.name = list(names)
    js.position = list(positions)
    return js


def trajectory(names, stamp, times, positions):
    """A JointTrajectory through `positions` at `times`, at rest at every point."""
    traj = JointTrajectory()
    traj.header.stamp = rospy.Time.from_sec(stamp)
    traj.joint_names = list(names)
    for t, q in zip(times, positions):
        p = JointTrajectoryPoint()
        p.positions = list(q)
        p.velocities = [0.0] * len(q)
        p.accelerations = [0.0] * len(q)
        p.time_from_start = rospy.Duration.from_sec(t)
        traj.points.append(p)
    return traj


def sample(traj, t):
    """Positions of `traj` at absolute time t: the quintic Hermite spline through both points' positions,
    velocities and accelerations; held at the first point before it and at the last point after it."""
    times = [p.time_from_start.to_sec() for p in traj.points]
    local = t - traj.header.stamp.to_sec()
    pts = traj.points
    if local <= times[0]:
        return list(pts[0].positions)
    if local >= times[-1]:
        return list(pts[-1].positions)
    i = max(k for k in range(len(times) - 1) if times[k] <= local)
    a, b = pts[i], pts[i + 1]
    T = times[i + 1] - times[i]
    x = local - times[i]
    n = len(a.positions)
    va = a.velocities or [0.0] * n
    vb = b.velocities or [0.0] * n
    aa = a.accelerations or [0.0] * n
    ab = b.accelerations or [0.0] * n
    out = []
    for j in range(n):
        p0, p1, v0, v1, a0, a1 = a.positions[j], b.positions[j], va[j], vb[j], aa[j], ab[j]
        c3 = (20 * (p1 - p0) - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T ** 2) / (2 * T ** 3)
        c4 = (30 * (p0 - p1) + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T ** 2) / (2 * T ** 4)
        c5 = (12 * (p1 - p0) - 6 * (v1 + v0) * T - (a0 - a1) * T ** 2) / (2 * T ** 5)
        out.append(p0 + x * (v0 + x * (0.5 * a0 + x * (c3 + x * (c4 + x * c5)))))
    return out


class TestReworkServer(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_rework_server", anonymous=True)
        for n in ["rework", "check_state_validity", "compute_fk", "edit_environment"]:
            rospy.wait_for_service(NS + n, timeout=SERVICE_TIMEOUT)
        cls.rework = rospy.ServiceProxy(NS + "rework", Rework, persistent=True)
        cls.check = rospy.ServiceProxy(NS + "check_state_validity", CheckStateValidity, persistent=True)
        cls.fk = rospy.ServiceProxy(NS + "compute_fk", ComputeFK)
        cls.edit = rospy.ServiceProxy(NS + "edit_environment", EditEnvironment)
        cls.environments = []
        cls.env_sub = rospy.Subscriber(NS + "environment", Environment, cls.environments.append)

    # ---- helpers ----
    def request(self, **fields):
        req = ReworkRequest()
        req.arm = "right_arm"
        req.start = list(H)
        req.start_time = 100.0
        req.goal = list(G)
        req.budget = 2.0
        for k, v in fields.items():
            setattr(req, k, v)
        return req

    def call(self, req):
        try:
            return self.rework(req)
        except rospy.ServiceException:  # a persistent connection dropped: reconnect once
            type(self).rework = rospy.ServiceProxy(NS + "rework", Rework, persistent=True)
            return self.rework(req)

    def solve(self, req, attempts=3):
        """Sampling-based planners fail now and then even on solvable problems (birrt about 1 request in 10 at a
        1 s budget): allow two retries."""
        for _ in range(attempts):
            res = self.call(req)
            self.assertEqual(res.error, "", res.error)
            if res.success:
                return res
            rospy.logwarn("rework with %s failed (%s), retrying", req.planner, res.reason)
        self.fail("rework with %s failed %d times: %s" % (req.planner, attempts, res.reason))

    def check_answer(self, req, res):
        traj = res.trajectory
        self.assertTrue(res.success, res.reason)
        self.assertEqual(res.reason, "")
        self.assertGreater(res.planning_time, 0.0)
        self.assertEqual(list(traj.joint_names), RIGHT)
        self.assertAlmostEqual(traj.header.stamp.to_sec(), req.start_time, places=6)
        self.assertGreaterEqual(len(traj.points), 2)
        for p in traj.points:
            self.assertEqual(len(p.positions), 6)
            self.assertEqual(len(p.velocities), 6)
            self.assertEqual(len(p.accelerations), 6)
        times = [p.time_from_start.to_sec() for p in traj.points]
        self.assertAlmostEqual(times[0], 0.0, places=9)
        for a, b in zip(times, times[1:]):
            self.assertGreater(b, a)
        for j in range(6):
            self.assertAlmostEqual(traj.points[0].positions[j], req.start[j], places=9)
            self.assertAlmostEqual(traj.points[-1].positions[j], req.goal[j], places=9)
            self.assertAlmostEqual(traj.points[-1].velocities[j], 0.0, places=9)

    def dense_recheck(self, traj, left_at):
        """Every DT (plus every point and every midpoint) of the right arm's trajectory, with the left arm where
        left_at(t) puts it, is valid according to check_state_validity."""
        t0 = traj.header.stamp.to_sec()
        times = [p.time_from_start.to_sec() for p in traj.points]
        ts = [t0 + k * DT for k in range(int(times[-1] / DT) + 1)]
        ts += [t0 + t for t in times] + [t0 + 0.5 * (a + b) for a, b in zip(times, times[1:])]
        for t in sorted(ts):
            q = list(left_at(t)) + sample(traj, t)
            res = self.check(CheckStateValidityRequest(joint_names=JOINTS, positions=q))
            self.assertEqual(res.error, "", res.error)
            self.assertTrue(res.valid, "collision at t = %.3f s (%.3f s into the trajectory): %s" % (
                t, t - t0, ", ".join("%s/%s %.4f" % (c.body_a, c.body_b, c.depth) for c in res.contacts)))
        return len(ts)

    def wait_for_version(self, predicate, timeout=5.0):
        """The newest environment message satisfying predicate, then until rework_server answers with its version."""
        deadline = time.time() + timeout
        env = None
        while time.time() < deadline and env is None:
            matching = [e for e in list(self.environments) if predicate(e)]
            env = matching[-1] if matching else None
            if env is None:
                time.sleep(0.02)
        self.assertIsNotNone(env, "no environment message arrived")
        while time.time() < deadline:
            # A malformed request is answered at once and still says which environment the server holds.
            if self.call(self.request(arm="no_such_arm")).environment_version == env.version:
                return env
            time.sleep(0.02)
        self.fail("rework_server did not pick up environment version %d" % env.version)

    # ---- tests ----
    def test_environment_is_published(self):
        env = self.wait_for_version(lambda e: True)
        self.assertEqual(sorted(o.name for o in env.objects if o.name != SPHERE), ["base_box", "ground"])
        self.assertEqual(env.header.frame_id, "world")

    def test_dense_recheck_sees_the_direct_move_collide(self):
        # The control for the re-check itself: the direct rest-to-rest move H -> G runs into the left arm at L.
        direct = trajectory(RIGHT, 100.0, [0.0, 2.0], [H, G])
        with self.assertRaises(AssertionError):
            self.dense_recheck(direct, lambda t: L)

    def test_around_parked_arm_every_planner(self):
        total = 0
        for planner in PLANNERS:
            req = self.request(planner=planner, current=joint_state(LEFT, L))
            res = self.solve(req)
            self.check_answer(req, res)
            total += self.dense_recheck(res.trajectory, lambda t: L)
            rospy.loginfo("%s: %d points, %.2f s long, planned in %.3f s", planner, len(res.trajectory.points),
                          res.trajectory.points[-1].time_from_start.to_sec(), res.planning_time)
        self.assertGreater(total, 4 * 100)

    def test_around_moving_arm(self):
        left = trajectory(LEFT, 100.0, [0.0, 2.0], [H, L])
        req = self.request(start_time=100.3, others=[left])
        res = self.solve(req)
        self.check_answer(req, res)
        self.dense_recheck(res.trajectory, lambda t: sample(left, t))

    def test_refining_goes_on_after_the_first_solution_and_says_when_it_was_found(self):
        req = self.request(current=joint_state(LEFT, L), refine=0.1)
        res = self.solve(req)
        self.check_answer(req, res)
        self.dense_recheck(res.trajectory, lambda t: L)
        self.assertGreater(res.solution_time, 0.0)
        self.assertGreaterEqual(res.planning_time, res.solution_time + 0.1)
        first = self.solve(self.request(current=joint_state(LEFT, L)))
        self.assertAlmostEqual(first.solution_time, first.planning_time, delta=1e-3)

    def test_joint_order_and_defaults(self):
        # Joints of `others` in any order, velocities/accelerations omitted; empty planner/sampler, zero budget.
        order = [3, 0, 5, 1, 4, 2]
        left = trajectory([LEFT[i] for i in order], 100.0, [0.0, 2.0], [[H[i] for i in order], [L[i] for i in order]])
        for p in left.points:
            p.velocities, p.accelerations = [], []
        reference = trajectory(LEFT, 100.0, [0.0, 2.0], [H, L])
        req = self.request(start_time=100.3, others=[left], planner="", sampler="", budget=0.0)
        res = self.call(req)
        self.assertEqual(res.error, "")
        if res.success:  # 1 s is usually plenty; a miss is the planner's, not a malformed request
            self.check_answer(req, res)
            self.dense_recheck(res.trajectory, lambda t: sample(reference, t))
        req = self.request(current=joint_state(LEFT, L), sampler="influential")
        res = self.solve(req)
        self.check_answer(req, res)

    def test_impossible_goal_fails_within_budget(self):
        fk = self.fk(ComputeFKRequest(arm="right_arm", positions=G))
        self.assertEqual(fk.error, "")
        sphere = EnvironmentObject(name=SPHERE, type="sphere", dimensions=[0.08], pose=Pose())
        sphere.pose.position = fk.pose.pose.position
        sphere.pose.orientation.w = 1.0
        add = self.edit(EditEnvironmentRequest(operation="add", object=sphere))
        self.assertTrue(add.success, add.error)
        env = None
        try:
            env = self.wait_for_version(lambda e: SPHERE in [o.name for o in e.objects])
            res = self.call(self.request(budget=0.3))
            self.assertEqual(res.error, "")
            self.assertFalse(res.success)
            self.assertNotEqual(res.reason, "")
            self.assertLess(res.planning_time, 0.6)
            self.assertEqual(res.environment_version, env.version)
        finally:
            remove = self.edit(EditEnvironmentRequest(operation="remove", object=EnvironmentObject(name=SPHERE)))
            self.assertTrue(remove.success, remove.error)
            seen = env.version if env is not None else 0
            self.wait_for_version(lambda e: SPHERE not in [o.name for o in e.objects] and e.version > seen)
        # The goal is reachable again once the sphere is gone.
        self.check_answer(self.request(), self.solve(self.request()))

    def test_malformed_requests(self):
        good_left = trajectory(LEFT, 100.0, [0.0, 2.0], [H, L])
        bogus = trajectory(LEFT[:5] + ["bogus_joint"], 100.0, [0.0, 2.0], [H, L])
        stalled = trajectory(LEFT, 100.0, [0.0, 1.0, 1.0], [H, L, L])
        itself = trajectory(RIGHT, 100.0, [0.0, 2.0], [H, G])
        mixed = trajectory(LEFT[:3] + RIGHT[3:], 100.0, [0.0, 2.0], [H, L])
        short = trajectory(LEFT, 100.0, [0.0, 2.0], [H, L[:5]])
        empty = trajectory(LEFT, 100.0, [], [])
        nan_point = trajectory(LEFT, 100.0, [0.0, 2.0], [H, [float("nan")] + L[1:]])
        beyond = trajectory(LEFT, 100.0, [0.0, 2.0], [H, [4.0] + L[1:]])
        cases = {  # what: (request, text the error must hold)
            "unknown arm": (self.request(arm="middle_arm"), "unknown arm 'middle_arm'"),
            "empty arm name": (self.request(arm=""), "unknown arm ''"),
            "start of 5 values": (self.request(start=H[:5]), "start has 5 values"),
            "goal of 7 values": (self.request(goal=G + [0.0]), "goal has 7 values"),
            "NaN goal": (self.request(goal=[float("nan")] + G[1:]),
                         "goal: joint right_shoulder_pan_joint is not finite"),
            "infinite start": (self.request(start=[float("inf")] + H[1:]),
                               "start: joint right_shoulder_pan_joint is not finite"),
            "start outside the limits": (self.request(start=[3.5] + H[1:]),
                                         "start: joint right_shoulder_pan_joint = 3.5"),
            "goal outside the limits": (self.request(goal=G[:5] + [-4.0]), "goal: joint right_wrist_3_joint = -4"),
            "NaN start_time": (self.request(start_time=float("nan")), "start_time must be"),
            "negative start_time": (self.request(start_time=-1.0), "start_time must be"),
            "budget -1": (self.request(budget=-1.0), "budget must be"),
            "NaN budget": (self.request(budget=float("nan")), "budget must be"),
            "infinite budget": (self.request(budget=float("inf")), "budget must be"),
            "refine -1": (self.request(refine=-1.0), "refine must be"),
            "NaN refine": (self.request(refine=float("nan")), "refine must be"),
            "unknown planner": (self.request(planner="prm"), "unknown planner 'prm'"),
            "unknown sampler": (self.request(sampler="gaussian"), "unknown sampler 'gaussian'"),
            "joint of no arm in others": (self.request(others=[bogus]),
                                          "others[0]: trajectory: unknown joint name 'bogus_joint'"),
            "non-increasing times in others": (self.request(others=[stalled]), "does not increase"),
            "others names the planned arm": (self.request(others=[itself]), "the arm being planned"),
            "others mixes two arms": (self.request(others=[mixed]), "mixes the joints of left_arm and right_arm"),
            "others point of 5 positions": (self.request(others=[short]), "5 positions for 6 joints"),
            "others without points": (self.request(others=[empty]), "has no points"),
            "NaN in others": (self.request(others=[nan_point]),
                              "others[0]: trajectory of left_arm, point 1: joint left_shoulder_pan_joint is not"),
            "others outside the limits": (self.request(others=[beyond]), "is outside its limits"),
            "two trajectories of one arm": (self.request(others=[good_left, good_left]),
                                            "a second trajectory of left_arm"),
            "current with unknown joint": (self.request(current=joint_state(["bogus_joint"], [0.0])),
                                           "current: unknown joint name 'bogus_joint'"),
            "current names/positions mismatch": (self.request(current=joint_state(LEFT, L[:4])),
                                                 "current has 6 names but 4 positions"),
            "current with part of an arm": (self.request(current=joint_state(LEFT[:3], L[:3])),
                                            "give all of them or none"),
            "NaN in current": (self.request(current=joint_state(LEFT, [float("nan")] + L[1:])),
                               "current: joint left_shoulder_pan_joint is not finite"),
        }
        for what, (req, text) in cases.items():
            res = self.call(req)
            self.assertIn(text, res.error, what)
            self.assertFalse(res.success, what)
            self.assertEqual(len(res.trajectory.points), 0, what)
            rospy.loginfo("%s -> %s", what, res.error)
        # Still answering well-formed requests.
        req = self.request(current=joint_state(LEFT, L))
        self.check_answer(req, self.solve(req))


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "rework_server", TestReworkServer)
