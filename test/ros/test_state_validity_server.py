#!/usr/bin/python3
"""rostest of state_validity_server (launch/state_validity.launch, default two-arm cell, namespace /two_arms).

Covers check_state_validity, check_states, compute_fk, compute_ik, edit_environment (meshes too),
apply_environment and scene_loader's load_scene (all or nothing), and checks that every
malformed request is answered with a non-empty `error` (never a crash) and that the server keeps answering; and the
~contacts markers (rviz) of the latest check that found contacts.
"""
import math
import os
import random
import time
import unittest

import rospy
import rostest
from geometry_msgs.msg import Point, Pose, PoseStamped
from multi_arm_planner.msg import EnvironmentObject
from multi_arm_planner.srv import (ApplyEnvironment, CheckStates, CheckStatesRequest, CheckStateValidity,
                                   CheckStateValidityRequest, ComputeFK, ComputeFKRequest, ComputeIK, ComputeIKRequest,
                                   EditEnvironment, EditEnvironmentRequest, LoadScene, AttachObject,
                                   AttachObjectRequest)
from multi_arm_planner.msg import AttachedObject, Environment
from visualization_msgs.msg import Marker, MarkerArray

NS = "/two_arms/"
SERVICE_TIMEOUT = 30.0

ARM_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
              "wrist_3_joint"]
LEFT = ["left_" + j for j in ARM_JOINTS]
RIGHT = ["right_" + j for j in ARM_JOINTS]
JOINTS = LEFT + RIGHT
HOME_ARM = [0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0]
HOME = HOME_ARM + HOME_ARM
CROSSING = [0.0, -0.2, 0.0, 0.0, 0.0, 0.0] + HOME_ARM

# tool0 at home, from the contract: base + (0.09465, 0.19145, 0.906409).
LEFT_TOOL_HOME = (-0.25 + 0.09465, 0.19145, 0.025 + 0.906409)
RIGHT_TOOL_HOME = (0.25 + 0.09465, 0.19145, 0.025 + 0.906409)

INITIAL_OBJECTS = ["base_box", "ground"]  # config/two_arms.yaml
SHELF_SCENE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "scenes", "shelf.scene")
# A 0.1 m cube as 8 corners and 12 triangles (the corner index's bits pick -/+ along x, y, z).
CUBE_VERTICES = [(sx * 0.05, sy * 0.05, sz * 0.05) for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
CUBE_TRIANGLES = [0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6,
                  1, 3, 5, 3, 7, 5]


def make_pose(x, y, z, qw=1.0, qx=0.0, qy=0.0, qz=0.0):
    p = Pose()
    p.position.x, p.position.y, p.position.z = x, y, z
    p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z = qw, qx, qy, qz
    return p


def make_object(name, type_, dimensions, pose=None):
    o = EnvironmentObject()
    o.name = name
    o.type = type_
    o.dimensions = list(dimensions)
    o.pose = pose if pose is not None else make_pose(0.0, -0.8, 0.5)
    return o


def angle_diff(a, b):
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def is_left(body):
    return body.startswith("left_")


def is_right(body):
    return body.startswith("right_")


class TestStateValidityServer(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("test_state_validity_server", anonymous=True)
        names = ["check_state_validity", "check_states", "compute_fk", "compute_ik", "edit_environment",
                 "apply_environment", "load_scene", "attach_object"]
        for n in names:
            rospy.wait_for_service(NS + n, timeout=SERVICE_TIMEOUT)
        cls.check = rospy.ServiceProxy(NS + "check_state_validity", CheckStateValidity)
        cls.check_many = rospy.ServiceProxy(NS + "check_states", CheckStates)
        cls.fk = rospy.ServiceProxy(NS + "compute_fk", ComputeFK)
        cls.ik = rospy.ServiceProxy(NS + "compute_ik", ComputeIK)
        cls.edit = rospy.ServiceProxy(NS + "edit_environment", EditEnvironment)
        cls.apply = rospy.ServiceProxy(NS + "apply_environment", ApplyEnvironment)
        cls.load_scene = rospy.ServiceProxy(NS + "load_scene", LoadScene)
        cls.attach = rospy.ServiceProxy(NS + "attach_object", AttachObject)

    # ---- helpers ----
    def call_check(self, positions, names=None):
        return self.check(CheckStateValidityRequest(joint_names=list(JOINTS if names is None else names),
                                                    positions=list(positions)))

    def call_fk(self, arm, positions):
        return self.fk(ComputeFKRequest(arm=arm, positions=list(positions)))

    def call_ik(self, arm, pose, frame_id="world", seed=()):
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        ps.pose = pose
        return self.ik(ComputeIKRequest(arm=arm, pose=ps, seed=list(seed)))

    def call_edit(self, operation, obj):
        return self.edit(EditEnvironmentRequest(operation=operation, object=obj))

    def current_objects(self):
        # A malformed edit returns the (unchanged) environment too; use it as a read-only query.
        res = self.call_edit("list_objects_please", make_object("", "sphere", [0.1]))
        self.assertFalse(res.success)
        return res.objects

    def object_names(self, objects):
        return [o.name for o in objects]

    def assert_home_valid(self):
        res = self.call_check(HOME)
        self.assertEqual(res.error, "")
        self.assertTrue(res.valid, "home must be valid, contacts: %s" % [(c.body_a, c.body_b) for c in res.contacts])
        self.assertEqual(len(res.contacts), 0)
        self.assertGreater(res.min_distance, 0.0)

    def assert_check_error(self, names, positions, what):
        res = self.call_check(positions, names)
        self.assertNotEqual(res.error, "", "check_state_validity accepted %s" % what)
        self.assertFalse(res.valid, "check_state_validity says valid for %s" % what)

    def assert_check_states_error(self, names, positions, what):
        res = self.check_many(CheckStatesRequest(joint_names=list(names), positions=list(positions)))
        self.assertNotEqual(res.error, "", "check_states accepted %s" % what)
        self.assertEqual(len(res.valid), 0, "check_states answered valid[] for %s" % what)

    def assert_fk_error(self, arm, positions, what):
        res = self.call_fk(arm, positions)
        self.assertNotEqual(res.error, "", "compute_fk accepted %s" % what)

    def assert_ik_error(self, arm, pose, what, frame_id="world", seed=()):
        res = self.call_ik(arm, pose, frame_id, seed)
        self.assertNotEqual(res.error, "", "compute_ik accepted %s" % what)
        self.assertEqual(res.num_solutions, 0, "compute_ik gave solutions for %s" % what)
        self.assertEqual(len(res.solutions), 0, "compute_ik gave solutions for %s" % what)

    def assert_edit_error(self, operation, obj, what):
        before = self.current_objects()
        res = self.call_edit(operation, obj)
        self.assertNotEqual(res.error, "", "edit_environment accepted %s" % what)
        self.assertFalse(res.success, "edit_environment says success for %s" % what)
        self.assertEqual(self.object_names(res.objects), self.object_names(before),
                         "a failed edit (%s) changed the environment" % what)

    def assert_pose_close(self, a, b, tol, what=""):
        pa, pb = a.position, b.position
        self.assertLess(max(abs(pa.x - pb.x), abs(pa.y - pb.y), abs(pa.z - pb.z)), tol, "position %s" % what)
        qa, qb = a.orientation, b.orientation
        dot = qa.w * qb.w + qa.x * qb.x + qa.y * qb.y + qa.z * qb.z  # q and -q are the same rotation
        self.assertLess(1.0 - abs(dot), tol, "orientation %s" % what)

    # ---- check_state_validity ----
    def test_check_home_valid(self):
        res = self.call_check(HOME)
        self.assertEqual(res.error, "")
        self.assertTrue(res.valid)
        self.assertTrue(res.within_limits)
        self.assertEqual(len(res.contacts), 0)
        self.assertGreater(res.min_distance, 0.0)
        self.assertTrue(math.isfinite(res.min_distance))
        self.assertAlmostEqual(res.min_distance, min(res.min_arm_arm_distance, res.min_arm_environment_distance),
                               places=9)

    def test_check_shuffled_joint_order(self):
        rng = random.Random(7)
        for state in (HOME, CROSSING, [rng.uniform(-math.pi, math.pi) for _ in JOINTS]):
            ref = self.call_check(state)
            self.assertEqual(ref.error, "")
            for _ in range(3):
                perm = list(range(len(JOINTS)))
                rng.shuffle(perm)
                res = self.call_check([state[i] for i in perm], [JOINTS[i] for i in perm])
                self.assertEqual(res.error, "")
                self.assertEqual(res.valid, ref.valid)
                self.assertEqual(len(res.contacts), len(ref.contacts))
                self.assertAlmostEqual(res.min_distance, ref.min_distance, places=9)
        # and back to the cell order (the server caches the last order)
        self.assert_home_valid()

    def test_check_crossing_invalid(self):
        res = self.call_check(CROSSING)
        self.assertEqual(res.error, "")
        self.assertFalse(res.valid)
        self.assertTrue(res.within_limits)
        arm_arm = [c for c in res.contacts if (is_left(c.body_a) and is_right(c.body_b)) or
                   (is_right(c.body_a) and is_left(c.body_b))]
        self.assertTrue(arm_arm, "no left_/right_ contact in %s" % [(c.body_a, c.body_b) for c in res.contacts])
        for c in arm_arm:
            self.assertGreater(c.depth, 0.0)
        self.assertLessEqual(res.min_arm_arm_distance, 0.0)

    # ---- check_states ----
    def test_check_states_matches_single_checks(self):
        rng = random.Random(42)
        states = [HOME, CROSSING] + [[rng.uniform(-math.pi, math.pi) for _ in JOINTS] for _ in range(48)]
        flat = [v for s in states for v in s]
        res = self.check_many(CheckStatesRequest(joint_names=JOINTS, positions=flat))
        self.assertEqual(res.error, "")
        self.assertEqual(len(res.valid), len(states))
        self.assertTrue(res.valid[0])
        self.assertFalse(res.valid[1])
        for k, s in enumerate(states):
            single = self.call_check(s)
            self.assertEqual(single.error, "")
            self.assertEqual(bool(res.valid[k]), single.valid, "state %d %s" % (k, s))
        # the same batch in a shuffled joint order
        perm = list(range(len(JOINTS)))
        rng.shuffle(perm)
        flat2 = [s[i] for s in states for i in perm]
        res2 = self.check_many(CheckStatesRequest(joint_names=[JOINTS[i] for i in perm], positions=flat2))
        self.assertEqual(res2.error, "")
        self.assertEqual(list(res2.valid), list(res.valid))

    # ---- compute_fk ----
    def test_fk_home(self):
        for arm, expected in (("left_arm", LEFT_TOOL_HOME), ("right_arm", RIGHT_TOOL_HOME)):
            res = self.call_fk(arm, HOME_ARM)
            self.assertEqual(res.error, "")
            self.assertEqual(res.pose.header.frame_id, "world")
            p = res.pose.pose.position
            self.assertAlmostEqual(p.x, expected[0], delta=1e-6)
            self.assertAlmostEqual(p.y, expected[1], delta=1e-6)
            self.assertAlmostEqual(p.z, expected[2], delta=1e-6)
            q = res.pose.pose.orientation
            self.assertAlmostEqual(q.w ** 2 + q.x ** 2 + q.y ** 2 + q.z ** 2, 1.0, delta=1e-9)

    # ---- compute_ik ----
    def random_regular_arm_state(self, rng):
        # away from the joint limits and from elbow (sin q3 = 0) and wrist (sin q5 = 0) singularities
        for _ in range(1000):
            q = [rng.uniform(-3.0, 3.0) for _ in range(6)]
            if abs(math.sin(q[2])) > 0.3 and abs(math.sin(q[4])) > 0.3:
                return q
        self.fail("no regular random state found")

    def test_ik_roundtrip(self):
        rng = random.Random(1234)
        for trial in range(5):
            arm = "left_arm" if trial % 2 == 0 else "right_arm"
            q = self.random_regular_arm_state(rng)
            fk = self.call_fk(arm, q)
            self.assertEqual(fk.error, "")
            res = self.call_ik(arm, fk.pose.pose, fk.pose.header.frame_id)
            self.assertEqual(res.error, "")
            prefix = arm.split("_")[0] + "_"
            self.assertEqual(list(res.joint_names), [prefix + j for j in ARM_JOINTS])
            self.assertGreater(res.num_solutions, 0)
            self.assertEqual(len(res.solutions), res.num_solutions * 6)
            sols = [list(res.solutions[6 * i:6 * i + 6]) for i in range(res.num_solutions)]
            best = min(max(angle_diff(a, b) for a, b in zip(s, q)) for s in sols)
            self.assertLess(best, 1e-6, "state %s not among the %d solutions" % (q, len(sols)))
            for s in sols:
                for v in s:
                    self.assertTrue(-math.pi - 1e-12 <= v <= math.pi + 1e-12, "solution %s outside limits" % s)
                sfk = self.call_fk(arm, s)
                self.assertEqual(sfk.error, "")
                self.assertAlmostEqual(sfk.pose.pose.position.x, fk.pose.pose.position.x, delta=1e-6)
                self.assertAlmostEqual(sfk.pose.pose.position.y, fk.pose.pose.position.y, delta=1e-6)
                self.assertAlmostEqual(sfk.pose.pose.position.z, fk.pose.pose.position.z, delta=1e-6)
                self.assert_pose_close(sfk.pose.pose, fk.pose.pose, 1e-6, "of solution %s" % s)
            # with the state as seed, the state comes first
            seeded = self.call_ik(arm, fk.pose.pose, "world", seed=q)
            self.assertEqual(seeded.error, "")
            self.assertEqual(seeded.num_solutions, res.num_solutions)
            first = list(seeded.solutions[:6])
            self.assertLess(max(angle_diff(a, b) for a, b in zip(first, q)), 1e-6, "seeded: first is %s" % first)
            # an empty frame_id means world
            empty_frame = self.call_ik(arm, fk.pose.pose, "")
            self.assertEqual(empty_frame.error, "")
            self.assertEqual(empty_frame.num_solutions, res.num_solutions)

    def test_ik_out_of_reach(self):
        fk = self.call_fk("left_arm", HOME_ARM)
        far = fk.pose.pose
        far.position.x += 2.0
        res = self.call_ik("left_arm", far)
        self.assertEqual(res.num_solutions, 0)
        self.assertEqual(len(res.solutions), 0)
        self.assertNotEqual(res.error, "")

    # ---- edit_environment ----
    def test_edit_environment_sphere(self):
        at_tool = make_pose(*LEFT_TOOL_HOME)
        away = make_pose(0.0, -0.8, 0.5)
        try:
            res = self.call_edit(EditEnvironmentRequest.ADD, make_object("probe_sphere", "sphere", [0.05], at_tool))
            self.assertEqual(res.error, "")
            self.assertTrue(res.success)
            self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS + ["probe_sphere"])
            added = res.objects[-1]
            self.assertEqual(added.type, "sphere")
            self.assertEqual(len(added.dimensions), 1)
            self.assertAlmostEqual(added.dimensions[0], 0.05, places=9)
            self.assert_pose_close(added.pose, at_tool, 1e-9, "of the added sphere")

            chk = self.call_check(HOME)
            self.assertEqual(chk.error, "")
            self.assertFalse(chk.valid)
            hits = [c for c in chk.contacts if "probe_sphere" in (c.body_a, c.body_b)]
            self.assertTrue(hits, "no contact with probe_sphere: %s" % [(c.body_a, c.body_b) for c in chk.contacts])
            for c in hits:
                other = c.body_b if c.body_a == "probe_sphere" else c.body_a
                self.assertTrue(is_left(other), "sphere at the left tool touches %s" % other)
                self.assertGreater(c.depth, 0.0)
            self.assertLessEqual(chk.min_arm_environment_distance, 0.0)

            res = self.call_edit(EditEnvironmentRequest.MOVE, make_object("probe_sphere", "", [], away))
            self.assertEqual(res.error, "")
            self.assertTrue(res.success)
            self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS + ["probe_sphere"])
            self.assert_pose_close(res.objects[-1].pose, away, 1e-9, "of the moved sphere")
            self.assertEqual(res.objects[-1].type, "sphere")
            self.assert_home_valid()

            res = self.call_edit(EditEnvironmentRequest.REMOVE, make_object("probe_sphere", "", []))
            self.assertEqual(res.error, "")
            self.assertTrue(res.success)
            self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS)
            self.assert_home_valid()
        finally:
            if "probe_sphere" in self.object_names(self.current_objects()):
                self.call_edit(EditEnvironmentRequest.REMOVE, make_object("probe_sphere", "", []))

    def cube(self, name, pose):
        o = make_object(name, "mesh", [], pose)
        o.vertices = [Point(*v) for v in CUBE_VERTICES]
        o.triangles = list(CUBE_TRIANGLES)
        return o

    def test_edit_environment_inline_mesh(self):
        """A mesh cube at the left tool touches the left arm only; it comes back inline, and just beside the tool
        (the cube's half size plus the tool capsule's reach) it is free again."""
        try:
            res = self.call_edit(EditEnvironmentRequest.ADD, self.cube("probe_cube", make_pose(*LEFT_TOOL_HOME)))
            self.assertEqual(res.error, "")
            added = res.objects[-1]
            self.assertEqual((added.name, added.type, len(added.vertices), len(added.triangles)),
                             ("probe_cube", "mesh", 8, 36))
            chk = self.call_check(HOME)
            self.assertFalse(chk.valid)
            self.assertTrue(all(is_left(c.body_a if c.body_b == "probe_cube" else c.body_b) for c in chk.contacts))
            self.call_edit(EditEnvironmentRequest.MOVE, make_object("probe_cube", "", [], make_pose(0.0, -0.8, 0.5)))
            self.assert_home_valid()
        finally:
            self.call_edit(EditEnvironmentRequest.REMOVE, make_object("probe_cube", "", []))

    def test_apply_environment_is_all_or_nothing(self):
        bad = self.cube("bad_cube", make_pose(0.0, -0.8, 0.2))
        bad.triangles[5] = 99  # an index beyond the 8 vertices
        res = self.apply(objects=[self.cube("good_cube", make_pose(0.0, -0.8, 0.5)), bad], replace=False)
        self.assertFalse(res.success)
        self.assertIn("out of range", res.error)
        self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS)
        res = self.apply(objects=[self.cube("good_cube", make_pose(0.0, -0.8, 0.5)),
                                  make_object("post", "cylinder", [0.02, 0.3], make_pose(0.6, -0.8, 0.15))])
        self.assertTrue(res.success, res.error)
        self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS + ["good_cube", "post"])
        res = self.apply(objects=[make_object("post", "sphere", [0.05], make_pose(0.6, -0.8, 0.15))], replace=True)
        self.assertTrue(res.success, res.error)
        self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS + ["post"])  # the configuration's stay
        self.assertEqual(res.objects[-1].type, "sphere")
        res = self.apply(objects=[], replace=True)
        self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS)

    def test_load_scene_loads_a_moveit_scene_or_refuses_it_whole(self):
        try:
            res = self.load_scene(path=os.path.abspath(SHELF_SCENE), text="", format="", replace=False)
            self.assertTrue(res.success, res.error)
            loaded = [n for n in self.object_names(res.objects) if n not in INITIAL_OBJECTS]
            self.assertIn("shelf_bottom", loaded)
            before = self.object_names(res.objects)
            cone = "refused\n* horn\n0 0 0\n0 0 0 1\n1\ncone\n0.1 0.2\n0 -0.8 0.5\n0 0 0 1\n0 0 0 0\n0\n.\n"
            res = self.load_scene(path="", text=cone, format="scene", replace=True)
            self.assertFalse(res.success)
            self.assertIn("horn", res.error)
            self.assertEqual(self.object_names(self.current_objects()), before)
        finally:
            self.apply(objects=[], replace=True)

    def test_attach_object_makes_it_part_of_the_arm(self):
        """A 0.3 m rod on the left tool, pointing at a sphere 0.25 m beyond the tool: home collides only with it
        attached; the environment topic carries it; detached, home is free again. Bad requests change nothing."""
        tool = self.call_fk("left_arm", HOME_ARM).pose.pose
        rod = AttachedObject(link="left_tool0", object=make_object("rod", "cylinder", [0.01, 0.3],
                                                                   make_pose(0.0, 0.0, 0.15)))
        # tool0's z axis at home points along world +y (the contract's tool pose: rotation -pi/2 about x).
        ahead = make_pose(tool.position.x, tool.position.y + 0.25, tool.position.z)
        try:
            self.assertTrue(self.call_edit(EditEnvironmentRequest.ADD, make_object("target", "sphere", [0.02],
                                                                                   ahead)).success)
            self.assert_home_valid()
            res = self.attach(operation=AttachObjectRequest.ATTACH, object=rod)
            self.assertTrue(res.success, res.error)
            self.assertEqual([a.object.name for a in res.attached], ["rod"])
            chk = self.call_check(HOME)
            self.assertFalse(chk.valid)
            self.assertEqual({frozenset((c.body_a, c.body_b)) for c in chk.contacts}, {frozenset(("rod", "target"))})
            published = rospy.wait_for_message(NS + "environment", Environment, timeout=5.0)
            self.assertEqual([a.object.name for a in published.attached], ["rod"])
            for bad, why in ((AttachedObject(link="nowhere", object=rod.object), "no arm link"),
                             (AttachedObject(link="left_tool0", object=make_object("rod", "sphere", [-1.0])),
                              "radius")):
                res = self.attach(operation=AttachObjectRequest.ATTACH, object=bad)
                self.assertFalse(res.success)
                self.assertIn(why, res.error)
                self.assertEqual([a.object.name for a in res.attached], ["rod"])
            res = self.attach(operation="glue", object=rod)
            self.assertFalse(res.success)
            res = self.attach(operation=AttachObjectRequest.DETACH, object=rod)
            self.assertTrue(res.success, res.error)
            self.assertEqual(list(res.attached), [])
            self.assert_home_valid()
        finally:
            self.attach(operation=AttachObjectRequest.DETACH, object=rod)
            self.call_edit(EditEnvironmentRequest.REMOVE, make_object("target", "", []))

    # ---- malformed requests: an error string, never a crash; the server keeps answering ----
    def test_malformed_check_state_validity(self):
        self.assert_check_error(JOINTS[:-1], HOME[:-1], "11 joint names")
        self.assert_check_error(JOINTS + ["extra_joint"], HOME + [0.0], "13 joint names")
        self.assert_check_error([], [], "no joint names")
        unknown = list(JOINTS)
        unknown[2] = "left_elbow"
        self.assert_check_error(unknown, HOME, "an unknown joint name")
        dup = list(JOINTS)
        dup[11] = "left_wrist_3_joint"
        self.assert_check_error(dup, HOME, "a duplicated joint name")
        for bad in (float("nan"), float("inf"), float("-inf")):
            q = list(HOME)
            q[3] = bad
            self.assert_check_error(JOINTS, q, "a %s position" % bad)
        self.assert_check_error(JOINTS, HOME[:-1], "11 positions for 12 names")
        self.assert_check_error(JOINTS, HOME + [0.0], "13 positions for 12 names")
        self.assert_check_error(JOINTS, HOME + HOME, "two states")
        self.assert_check_error(JOINTS, [], "no positions")
        self.assert_home_valid()

    def test_malformed_check_states(self):
        self.assert_check_states_error(JOINTS, HOME + HOME + [0.0], "25 positions for 12 names")
        self.assert_check_states_error(JOINTS, HOME[:5], "5 positions for 12 names")
        self.assert_check_states_error(JOINTS[:-1], HOME[:-1], "11 joint names")
        unknown = list(JOINTS)
        unknown[0] = "middle_shoulder_pan_joint"
        self.assert_check_states_error(unknown, HOME, "an unknown joint name")
        dup = list(JOINTS)
        dup[0] = "left_shoulder_lift_joint"
        self.assert_check_states_error(dup, HOME, "a duplicated joint name")
        for bad in (float("nan"), float("inf")):
            q = HOME + HOME
            q[17] = bad
            self.assert_check_states_error(JOINTS, q, "a %s position in the second state" % bad)
        res = self.check_many(CheckStatesRequest(joint_names=JOINTS, positions=HOME + CROSSING))
        self.assertEqual(res.error, "")
        self.assertEqual(list(res.valid), [True, False])
        self.assert_home_valid()

    def test_malformed_compute_fk(self):
        self.assert_fk_error("middle_arm", HOME_ARM, "an unknown arm")
        self.assert_fk_error("", HOME_ARM, "an empty arm name")
        self.assert_fk_error("left_arm", HOME_ARM[:5], "5 positions")
        self.assert_fk_error("left_arm", HOME_ARM + [0.0], "7 positions")
        self.assert_fk_error("left_arm", [], "no positions")
        self.assert_fk_error("left_arm", HOME_ARM[:5] + [float("nan")], "a NaN position")
        self.assert_fk_error("right_arm", [float("inf")] + HOME_ARM[1:], "an inf position")
        self.assertEqual(self.call_fk("left_arm", HOME_ARM).error, "")
        self.assert_home_valid()

    def test_malformed_compute_ik(self):
        good = self.call_fk("left_arm", [0.3, -1.2, 1.0, -0.5, 0.8, 0.1]).pose.pose
        reference = self.call_ik("left_arm", good)
        self.assertEqual(reference.error, "")
        o = good.orientation
        near_unit = make_pose(good.position.x, good.position.y, good.position.z,
                              *(1.0005 * v for v in (o.w, o.x, o.y, o.z)))
        normalised = self.call_ik("left_arm", near_unit)
        self.assertEqual(normalised.error, "", "a quaternion 0.05 % off unit length is normalised")
        self.assertEqual(normalised.num_solutions, reference.num_solutions)
        for a, b in zip(normalised.solutions, reference.solutions):
            self.assertAlmostEqual(a, b, places=9)
        self.assert_ik_error("middle_arm", good, "an unknown arm")
        self.assert_ik_error("", good, "an empty arm name")
        zero = make_pose(good.position.x, good.position.y, good.position.z, 0.0, 0.0, 0.0, 0.0)
        self.assert_ik_error("left_arm", zero, "a zero quaternion")
        o = good.orientation
        norm2 = make_pose(good.position.x, good.position.y, good.position.z, 2 * o.w, 2 * o.x, 2 * o.y, 2 * o.z)
        self.assert_ik_error("left_arm", norm2, "a quaternion of norm 2")
        self.assert_ik_error("left_arm", good, "frame_id base_link", frame_id="base_link")
        self.assert_ik_error("left_arm", good, "frame_id left_base_link", frame_id="left_base_link")
        nan_pose = make_pose(float("nan"), good.position.y, good.position.z, o.w, o.x, o.y, o.z)
        self.assert_ik_error("left_arm", nan_pose, "a NaN position")
        inf_q = make_pose(good.position.x, good.position.y, good.position.z, o.w, float("inf"), o.y, o.z)
        self.assert_ik_error("left_arm", inf_q, "an infinite quaternion component")
        self.assert_ik_error("left_arm", good, "a seed outside the limits", seed=[4.0] + HOME_ARM[1:])
        self.assert_ik_error("left_arm", good, "a 5-value seed", seed=HOME_ARM[:5])
        self.assert_ik_error("left_arm", good, "a NaN seed", seed=[float("nan")] + HOME_ARM[1:])
        self.assertEqual(self.call_ik("left_arm", good).error, "")
        self.assert_home_valid()

    def test_malformed_edit_environment(self):
        try:
            self.assert_edit_error("add", make_object("neg_box", "box", [-0.1, 0.1, 0.1]), "a negative box size")
            self.assert_edit_error("add", make_object("neg_sphere", "sphere", [-0.05]), "a negative radius")
            self.assert_edit_error("add", make_object("zero_sphere", "sphere", [0.0]), "a zero radius")
            self.assert_edit_error("add", make_object("neg_cyl", "cylinder", [0.05, -0.2]), "a negative length")
            self.assert_edit_error("add", make_object("nan_sphere", "sphere", [float("nan")]), "a NaN radius")
            self.assert_edit_error("add", make_object("cone", "cone", [0.05, 0.1]), "an unknown type")
            self.assert_edit_error("add", make_object("notype", "", [0.05]), "an empty type")
            self.assert_edit_error("add", make_object("s2", "sphere", [0.05, 0.1]), "a sphere with 2 dimensions")
            self.assert_edit_error("add", make_object("b2", "box", [0.1, 0.1]), "a box with 2 dimensions")
            self.assert_edit_error("add", make_object("c1", "cylinder", [0.1]), "a cylinder with 1 dimension")
            self.assert_edit_error("add", make_object("", "sphere", [0.05]), "an empty name")
            zero_q = make_pose(0.0, -0.8, 0.5, 0.0, 0.0, 0.0, 0.0)
            self.assert_edit_error("add", make_object("zq", "sphere", [0.05], zero_q), "a zero quaternion pose")
            self.assert_edit_error("add", make_object("base_box", "sphere", [0.05]), "the name of base_box")

            res = self.call_edit("add", make_object("dup_obj", "box", [0.1, 0.1, 0.1]))
            self.assertEqual(res.error, "")
            self.assertTrue(res.success)
            self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS + ["dup_obj"])
            self.assert_edit_error("add", make_object("dup_obj", "sphere", [0.05]), "a duplicate name")

            self.assert_edit_error("remove", make_object("no_such_object", "", []), "removing an unknown name")
            self.assert_edit_error("move", make_object("no_such_object", "", []), "moving an unknown name")
            self.assert_edit_error("move", make_object("dup_obj", "", [], zero_q), "moving to a zero quaternion")
            self.assert_edit_error("delete", make_object("dup_obj", "", []), "operation 'delete'")
            self.assert_edit_error("", make_object("dup_obj", "", []), "an empty operation")

            res = self.call_edit("remove", make_object("dup_obj", "", []))
            self.assertEqual(res.error, "")
            self.assertTrue(res.success)
            self.assertEqual(self.object_names(res.objects), INITIAL_OBJECTS)
            self.assert_edit_error("remove", make_object("dup_obj", "", []), "removing an already removed name")
        finally:
            if "dup_obj" in self.object_names(self.current_objects()):
                self.call_edit("remove", make_object("dup_obj", "", []))
        self.assertEqual(self.object_names(self.current_objects()), INITIAL_OBJECTS)
        self.assert_home_valid()

    # ---- ~contacts: the latest contacts for rviz ----
    def test_contacts_are_published_as_markers(self):
        received = []
        sub = rospy.Subscriber(NS + "state_validity_server/contacts", MarkerArray, received.append)
        try:
            deadline = time.time() + 10.0
            while sub.get_num_connections() == 0 and time.time() < deadline:
                time.sleep(0.02)
            self.assertGreater(sub.get_num_connections(), 0, "no connection to ~contacts")
            time.sleep(0.2)  # the latched message of earlier checks, if any, arrives first

            def spheres(msg):
                return [m for m in msg.markers if m.action != Marker.DELETEALL]

            def wait_for(predicate, what):
                deadline = time.time() + 5.0
                while time.time() < deadline:
                    if received and predicate(received[-1]):
                        return received[-1]
                    time.sleep(0.02)
                self.fail("no ~contacts message with %s (last: %s)" % (what, received[-1] if received else None))

            res = self.call_check(CROSSING)
            self.assertEqual(res.error, "")
            self.assertTrue(res.contacts)
            msg = wait_for(lambda m: len(spheres(m)) == len(res.contacts), "%d spheres" % len(res.contacts))
            self.assertEqual(msg.markers[0].action, Marker.DELETEALL, "stale spheres of an earlier check stay")
            for marker, contact in zip(spheres(msg), res.contacts):
                self.assertEqual(marker.header.frame_id, "world")
                self.assertEqual((marker.type, marker.action), (Marker.SPHERE, Marker.ADD))
                p, c = marker.pose.position, contact.position
                self.assertEqual((p.x, p.y, p.z), (c.x, c.y, c.z))
                self.assertGreater(marker.scale.x, 0.0)
                self.assertGreater(marker.color.a, 0.0)
            self.assertEqual(len({m.id for m in spheres(msg)}), len(res.contacts), "marker ids must be distinct")

            # A malformed request leaves the markers as they are.
            count = len(received)
            self.assert_check_error(JOINTS, HOME[:-1], "11 positions for 12 names")
            # A valid check clears them, once.
            self.assert_home_valid()
            msg = wait_for(lambda m: not spheres(m), "no spheres")
            self.assertEqual(len(received), count + 1, "the malformed request changed the markers")
            self.assertEqual([m.action for m in msg.markers], [Marker.DELETEALL])
            self.assertEqual(msg.markers[0].header.frame_id, "world")
            self.assert_home_valid()
            time.sleep(0.3)
            self.assertEqual(len(received), count + 1, "a second valid check published again")
        finally:
            sub.unregister()

    def test_zz_still_answering_after_malformed(self):
        # unittest runs the tests in name order: this one comes last
        self.assert_home_valid()
        self.assertFalse(self.call_check(CROSSING).valid)
        self.assertEqual(self.call_fk("left_arm", HOME_ARM).error, "")


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "state_validity_server", TestStateValidityServer)
