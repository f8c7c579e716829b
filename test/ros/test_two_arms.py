#!/usr/bin/python3
"""rostest of the whole running cell (launch/two_arms.launch, default two-arm cell, namespace /two_arms).

Goals go in on /two_arms/dual_commander/goal_pose (GoalPose), clear_queue on .../clear_queue; the verdicts come from
/two_arms/dual_commander/status (counters, queue, each arm's goals_list "id: outcome (reason)") and from
/two_arms/joint_states. Before every scenario both arms are sent home (H goals, waited for), so each starts from a
known state.

Safety, twice, asserted at the end of every scenario (its homing included):
* the cell's independent safety monitor (launch/safety_monitor.launch, part of two_arms.launch): the latest
  /two_arms/safety published after the scenario says collisions == 0 (events since start) and no last_collision;
* the test's own witness: every received joint_states message (one arm's joints) is combined with the other arm's
  latest state, extrapolated to the same stamp with its published velocity, and the full-cell state is checked with
  multi_arm_planner.Cell.check; no invalid state may have been seen.

Goal ids: the DualCommander gives every received goal the next id (1, 2, ...) and counts it in `received`, rejected
ones included, and only this test sends goals, so the k-th goal sent has id `received at start + k`.
"""
import collections
import math
import re
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from multi_arm_planner import Cell
from multi_arm_planner.goal_input import quaternion_from_matrix
from multi_arm_planner.msg import DualCommanderStatus, GoalPose, SafetyStatus

NS = "/two_arms/"
COMMANDER_NODE = NS + "dual_commander"
CELL = Cell.load()  # main thread only (a Cell is not thread safe); the monitor has its own
ARMS = ["left_arm", "right_arm"]
NAMES = {arm: CELL.arm_joint_names(arm) for arm in ARMS}
SLICES = {arm: CELL.arm_slice(arm) for arm in ARMS}

H = np.array([0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0])
A_L = np.array([2.3, -1.2, 1.0, -0.8, 1.2, 0.0])    # left arm, outer side
A_R = np.array([0.8, -1.2, 1.0, -0.8, 1.2, 0.0])    # right arm, outer side (no interference with A_L)
L_FRONT = np.array([1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998,
                    1.2200879940265308, -1.5707963267948961])  # left arm "in front"
C_CUT = np.array([-0.688, -2.372, -1.386, -0.17, 0.48, 1.598])  # right goal whose straight move cuts the left's path
# The left arm's long move: the outer-side pose turned by 6 rad about the tool axis (wrist 3 from -3 to +3, the
# only wrist-3 value of either pose within the limits), ~2.5 s, never near the right arm.
LONG_FROM = np.array([2.3, -1.2, 1.0, -0.8, 1.2, -3.0])
LONG_TO = np.array([2.3, -1.2, 1.0, -0.8, 1.2, 3.0])
# Short outer-side goals for the left arm (pan variations of A_L).
# Arm configurations whose tool pose has no IK solution free of the other arm at home: refused for as long as that
# arm rests there (an arm at home never makes way: home is where arms wait).
RIGHT_INTO_LEFT_HOME = np.array([2.3319360529022024, -1.411364414375902, 0.3883619165708305, -0.6304785570600169,
                                 0.7094312605625182, -1.9060718714386216])
LEFT_INTO_RIGHT_HOME = np.array([3.14035504380542, -2.239095102729873, 0.23434851411294622, 2.3951535611771,
                                 -2.8083973796748465, 0.5547622595976289])
R_INTO_L_FRONT = np.array([-0.6259, -2.8072, 0.1896, -1.1279, -1.7967, 1.0354])  # collides with left at L_FRONT only
LEFT_SIDE = {name: np.array([pan, -1.2, 1.0, -0.8, 1.2, 0.0]) for name, pan in (("a", 1.8), ("b", 2.3), ("c", 2.8))}
FRUIT = np.eye(4)
FRUIT[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # tool z = world +y
FRUIT[:3, 3] = [0.0, 0.45, 0.55]

ENTRY = re.compile(r"^(\d+): (\w+)(?: \((.*)\))?$")


def now():
    return rospy.get_time()


def pose_msg(T, frame="world"):
    p = PoseStamped()
    p.header.frame_id = frame
    p.header.stamp = rospy.Time.now()
    p.pose.position.x, p.pose.position.y, p.pose.position.z = (float(v) for v in T[:3, 3])
    o = p.pose.orientation
    o.x, o.y, o.z, o.w = quaternion_from_matrix(np.asarray(T)[:3, :3])
    return p


def rotation_angle(R1, R2):
    c = (np.trace(np.asarray(R1).T @ np.asarray(R2)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


class Monitor:
    """joint_states: per-arm history and the full-cell validity check of every received state."""

    def __init__(self):
        self.cell = Cell.load()  # used only in this subscriber's callback thread
        self.limits = {arm: np.array(self.cell.joint_limits(arm))[:, :2] for arm in ARMS}
        self.lock = threading.Lock()
        self.latest = {arm: None for arm in ARMS}  # (stamp, q, qd)
        self.history = {arm: collections.deque(maxlen=40000) for arm in ARMS}  # (stamp, q)
        self.invalid = []  # (stamp, arm whose message it was, full state, contacts)
        self.checked = 0
        self.sub = rospy.Subscriber(NS + "joint_states", JointState, self._cb, queue_size=2000)

    def _cb(self, msg):
        names = list(msg.name)
        arm = next((a for a in ARMS if names == NAMES[a]), None)
        if arm is None:  # another joint order: map by name
            arm = next((a for a in ARMS if set(names) == set(NAMES[a])), None)
            if arm is None:
                return
            index = {n: i for i, n in enumerate(names)}
            q = np.array([msg.position[index[n]] for n in NAMES[arm]])
            qd = np.array([msg.velocity[index[n]] for n in NAMES[arm]]) if len(msg.velocity) == len(names) else None
        else:
            q = np.array(msg.position)
            qd = np.array(msg.velocity) if len(msg.velocity) == len(names) else None
        t = msg.header.stamp.to_sec()
        with self.lock:
            self.latest[arm] = (t, q, qd)
            self.history[arm].append((t, q))
            others = {a: self.latest[a] for a in ARMS if a != arm}
        if any(v is None for v in others.values()):
            return
        full = np.zeros(len(self.cell.joint_names))
        full[SLICES[arm]] = q
        for other, (to, qo, qdo) in others.items():
            if qdo is not None and abs(t - to) < 0.1:
                qo = np.clip(qo + qdo * (t - to), self.limits[other][:, 0], self.limits[other][:, 1])
            full[SLICES[other]] = qo
        self.checked += 1
        if not self.cell.check(full):
            contacts = self.cell.check_contacts(full)
            with self.lock:
                self.invalid.append((t, arm, full.copy(), contacts))

    def joints(self, arm):
        with self.lock:
            return None if self.latest[arm] is None else self.latest[arm][1].copy()

    def between(self, arm, t0, t1):
        with self.lock:
            return [(t, q) for t, q in self.history[arm] if t0 <= t <= t1]

    def invalid_since(self, t0):
        with self.lock:
            return [e for e in self.invalid if e[0] >= t0]


class StatusWatch:
    """/two_arms/dual_commander/status: the latest message, a short history, and every goal's outcome as it first
    appeared in an arm's goals_list (kept here, as goals_list holds only the newest 50)."""

    def __init__(self):
        self.lock = threading.Lock()
        self.latest = None
        self.history = collections.deque(maxlen=3000)  # (receive time, msg)
        self.outcomes = {}  # id -> dict(arm, outcome, reason, seen, order)
        self._order = 0
        self.sub = rospy.Subscriber(NS + "dual_commander/status", DualCommanderStatus, self._cb, queue_size=50)

    def _cb(self, msg):
        t = now()
        with self.lock:
            self.latest = msg
            self.history.append((t, msg))
            arms = list(msg.arms) or [msg.left_arm, msg.right_arm]
            for s in arms:
                for entry in s.goals_list:
                    m = ENTRY.match(entry)
                    if not m or int(m.group(1)) in self.outcomes:
                        continue
                    self._order += 1
                    self.outcomes[int(m.group(1))] = dict(arm=s.arm, outcome=m.group(2), reason=m.group(3) or "",
                                                          seen=t, order=self._order, entry=entry)

    def get(self):
        with self.lock:
            return self.latest

    def reset(self):
        """A new commander (restarted) counts goals from 1 again: forget the old one's outcomes and status."""
        with self.lock:
            self.latest = None
            self.outcomes.clear()

    def outcome(self, goal_id):
        with self.lock:
            return self.outcomes.get(goal_id)

    def since(self, t0):
        with self.lock:
            return [m for t, m in self.history if t >= t0]


class SafetyWatch:
    """/two_arms/safety: the latest SafetyStatus and when it was received."""

    def __init__(self):
        self.lock = threading.Lock()
        self.latest = None
        self.received = 0.0
        self.sub = rospy.Subscriber(NS + "safety", SafetyStatus, self._cb, queue_size=20)

    def _cb(self, msg):
        with self.lock:
            self.latest, self.received = msg, now()

    def get(self):
        with self.lock:
            return self.latest, self.received


class RosoutWatch:
    """The DualCommander's log lines from /rosout."""

    def __init__(self):
        self.lock = threading.Lock()
        self.lines = []  # (stamp, level, text)
        self.sub = rospy.Subscriber("/rosout", Log, self._cb, queue_size=1000)

    def _cb(self, msg):
        if msg.name == COMMANDER_NODE:
            with self.lock:
                self.lines.append((msg.header.stamp.to_sec(), msg.level, msg.msg))

    def matching(self, text):
        with self.lock:
            return [line for line in self.lines if text in line[2]]


def arm_status(msg, arm):
    for s in msg.arms:
        if s.arm == arm:
            return s
    return msg.left_arm if arm == "left_arm" else msg.right_arm


class CellTestCase(unittest.TestCase):
    """A running cell driven through its topics and judged from status, joint_states and /two_arms/safety: the
    setup and helpers every cell-level rostest shares (no tests of its own)."""

    client_name = "test_two_arms_client"

    @classmethod
    def goal_publisher(cls):
        return rospy.Publisher(NS + "dual_commander/goal_pose", GoalPose, queue_size=100)

    @classmethod
    def setUpClass(cls):
        rospy.init_node(cls.client_name)
        cls.monitor = Monitor()
        cls.status = StatusWatch()
        cls.safety = SafetyWatch()
        cls.rosout = RosoutWatch()
        cls.goal_pub = cls.goal_publisher()
        cls.clear_pub = rospy.Publisher(NS + "dual_commander/clear_queue", Bool, queue_size=10)
        deadline = time.time() + 60
        while time.time() < deadline and not rospy.is_shutdown():
            s = cls.status.get()
            ready = (s is not None and all(arm_status(s, a).status == "idle" for a in ARMS)
                     and all(cls.monitor.joints(a) is not None for a in ARMS) and cls.safety.get()[0] is not None
                     and cls.goal_pub.get_num_connections() > 0 and cls.clear_pub.get_num_connections() > 0)
            if ready:
                break
            time.sleep(0.05)
        else:
            raise RuntimeError(f"the cell did not come up within 60 s (last status: {cls.status.get()})")
        time.sleep(0.3)  # let the subscriber connections settle both ways
        cls.sent = cls.status.get().received  # ids of the goals this test sends: sent + 1, sent + 2, ...

    # ---- helpers -----------------------------------------------------------------------------------
    def setUp(self):
        self.t_start = now()
        self.home()

    def send(self, T, assign_to="", priority=0, frame="world", pose=None):
        """Publishes a GoalPose for the 4x4 tool pose T; returns the goal's id."""
        msg = GoalPose()
        msg.pose = pose if pose is not None else pose_msg(T, frame)
        msg.assign_to = assign_to
        msg.priority = priority
        self.goal_pub.publish(msg)
        type(self).sent += 1
        return type(self).sent

    def send_q(self, arm, q, priority=0, assign=True):
        return self.send(CELL.fk(arm, q), arm if assign else "", priority)

    def wait_for(self, predicate, timeout, what):
        deadline = time.time() + timeout
        while time.time() < deadline and not rospy.is_shutdown():
            value = predicate()
            if value:
                return value
            time.sleep(0.01)
        s = self.status.get()
        state = "no status" if s is None else (
            f"counters {self.counters(s)}, queue {[(g.assign_to, g.priority) for g in s.queue]}, " + ", ".join(
                f"{a}: {arm_status(s, a).status} {arm_status(s, a).current_goal!r} "
                f"{list(arm_status(s, a).goals_list[-4:])}" for a in ARMS))
        self.fail(f"timed out after {timeout} s waiting for {what}; last status: {state}")

    def counters(self, s=None):
        s = s or self.status.get()
        return {k: getattr(s, k) for k in ("received", "reached", "rejected", "discarded", "cleared", "expired",
                                           "reworks")}

    def wait_received(self, timeout=3.0):
        n = type(self).sent
        self.wait_for(lambda: self.status.get().received >= n, timeout, f"received >= {n}")

    def wait_outcome(self, goal_id, timeout):
        return self.wait_for(lambda: self.status.outcome(goal_id), timeout, f"an outcome of goal {goal_id}")

    def wait_reached(self, goal_id, timeout, what=""):
        out = self.wait_outcome(goal_id, timeout)
        self.assertEqual(out["outcome"], "reached", f"goal {goal_id} {what}: {out['entry']}")
        return out

    def wait_busy(self, arm, goal_id, timeout=5.0):
        """Until `arm` works on goal `goal_id` with its motion committed (waiting for its start or moving)."""
        tag = f"goal {goal_id} "

        def busy():
            s = arm_status(self.status.get(), arm)
            return s.current_goal.startswith(tag) and s.status in ("waiting", "moving")
        self.wait_for(busy, timeout, f"{arm} busy with goal {goal_id}")

    def wait_idle(self, timeout=5.0):
        self.wait_for(lambda: all(arm_status(self.status.get(), a).status == "idle"
                                  and not arm_status(self.status.get(), a).current_goal for a in ARMS),
                      timeout, "both arms idle")

    def home(self):
        for attempt in range(2):
            ids = {arm: self.send_q(arm, H) for arm in ARMS}
            outs = {arm: self.wait_outcome(ids[arm], 20.0) for arm in ARMS}
            if all(o["outcome"] == "reached" for o in outs.values()):
                break
            rospy.logwarn(f"homing attempt {attempt + 1}: {[o['entry'] for o in outs.values()]}")
        else:
            self.fail(f"could not bring both arms home: {[o['entry'] for o in outs.values()]}")
        self.wait_idle()
        time.sleep(0.05)
        for arm in ARMS:
            T = CELL.fk(arm, self.monitor.joints(arm))
            self.assertLess(np.linalg.norm(T[:3, 3] - CELL.fk(arm, H)[:3, 3]), 1e-3, f"{arm} not home")

    def prepare_long_move(self):
        """Parks the left arm at the long move's start; returns nothing."""
        self.wait_reached(self.send_q("left_arm", LONG_FROM), 15.0, "(left to the long move's start)")
        self.wait_idle()

    def start_long_move(self):
        """Starts the left arm's ~2.5 s move and waits until it is committed; returns the goal's id."""
        goal = self.send_q("left_arm", LONG_TO)
        self.wait_busy("left_arm", goal)
        return goal

    def assert_no_collisions(self):
        t_end = now()
        msg = self.wait_for(lambda: self.safety.get()[1] > t_end + 0.05 and self.safety.get()[0], 3.0,
                            "a /two_arms/safety message after the scenario")
        self.assertEqual(msg.collisions, 0, f"the safety monitor saw {msg.collisions} collision(s), last: "
                                            f"{msg.last_collision!r}")
        self.assertEqual(msg.last_collision, "")
        rospy.loginfo(f"{self.id().split('.')[-1]}: safety monitor: 0 collisions, min arm-arm distance ever "
                      f"{msg.min_arm_arm_distance_ever:.4f} m; {self.monitor.checked} joint states checked here")
        bad = self.monitor.invalid_since(self.t_start)
        self.assertGreater(self.monitor.checked, 0, "no full-cell state was ever checked")
        if bad:
            t, arm, q, contacts = bad[0]
            self.fail(f"{len(bad)} invalid full-cell states seen on joint_states since {self.t_start:.3f}; first at "
                      f"{t:.3f} (message of {arm}): q = {np.round(q, 4).tolist()}, "
                      f"contacts {contacts.get('contacts', contacts)[:3] if isinstance(contacts, dict) else contacts}")


class TestTwoArms(CellTestCase):
    """The issue's scenarios, in order."""

    def test_1_one_arm_to_a_pose(self):
        T = CELL.fk("left_arm", A_L)
        goal = self.send(T, "left_arm")
        self.wait_reached(goal, 15.0)
        time.sleep(0.1)
        reached = CELL.fk("left_arm", self.monitor.joints("left_arm"))
        dp = np.linalg.norm(reached[:3, 3] - T[:3, 3])
        dr = rotation_angle(reached[:3, :3], T[:3, :3])
        self.assertLess(dp, 1e-3, f"tool {dp * 1e3:.3f} mm from the goal")
        self.assertLess(dr, 0.01, f"tool rotated {dr:.4f} rad from the goal")
        self.assert_no_collisions()

    def test_2_both_arms_cross_in_space_not_in_time(self):
        t0 = now()
        left = self.send_q("left_arm", A_L)
        right = self.send_q("right_arm", A_R)
        for goal in (left, right):
            self.wait_reached(goal, 15.0)
        t1 = now()
        intervals = {}
        for arm in ARMS:
            samples = self.monitor.between(arm, t0, t1)
            moving = [t for (t, q), (_, q_prev) in zip(samples[1:], samples) if np.abs(q - q_prev).max() > 1e-7]
            self.assertTrue(moving, f"{arm} never moved")
            intervals[arm] = (min(moving), max(moving))
        overlap = min(i[1] for i in intervals.values()) - max(i[0] for i in intervals.values())
        self.assertGreater(overlap, 0.3, f"the motions {intervals} hardly overlap ({overlap:.3f} s)")
        self.assert_no_collisions()

    def test_3_end_poses_in_conflict(self):
        # The right arm's goal collides with the idle left arm where it rests: refused with the reason, the left arm
        # makes way (goes home) and the goal is reached on a later attempt.
        self.wait_reached(self.send_q("left_arm", L_FRONT), 15.0, "(left parked in front)")
        self.wait_idle()
        goal = self.send_q("right_arm", R_INTO_L_FRONT)
        out = self.wait_reached(goal, 30.0, "(the goal where the left arm was parked)")
        self.assertEqual(out["arm"], "right_arm")
        self.wait_for(lambda: self.rosout.matching(f"goal {goal}: the goal configuration collides with where "
                                                   "left_arm will rest") or None, 3.0, "the refusal with its reason")
        self.assertTrue(self.rosout.matching("left_arm: making way"), "the left arm did not make way")
        self.wait_idle()
        self.assertLess(np.abs(self.monitor.joints("left_arm") - H).max(), 1e-2, "the left arm is not home")
        self.assert_no_collisions()

    def test_4_collision_during_execution(self):
        before = self.counters()
        left = self.send_q("left_arm", L_FRONT)
        time.sleep(0.02)
        right = self.send_q("right_arm", C_CUT)
        self.wait_reached(left, 20.0)
        self.wait_reached(right, 20.0)
        self.wait_for(lambda: self.status.get().reworks > before["reworks"], 2.0,
                      f"reworks > {before['reworks']}")
        self.assert_no_collisions()

    def test_5_priority_order(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        goals = {p: self.send_q("left_arm", LEFT_SIDE[name], priority=p) for p, name in ((1, "a"), (5, "b"), (3, "c"))}
        self.wait_received()
        self.wait_for(lambda: len(self.status.get().queue) == 3, 2.0, "three goals waiting")
        s = self.status.get()
        self.assertIsNone(self.status.outcome(long_goal), "the long move ended before the goals were queued")
        self.assertEqual([g.priority for g in s.queue], [5, 3, 1], "queue not in priority order")
        outs = {p: self.wait_reached(g, 30.0, f"(priority {p})") for p, g in goals.items()}
        order = [p for p, _ in sorted(outs.items(), key=lambda kv: kv[1]["order"])]
        self.assertEqual(order, [5, 3, 1], f"reached in priority order {order}")
        self.assertLess(self.status.outcome(long_goal)["order"], min(o["order"] for o in outs.values()))
        self.assert_no_collisions()

    def test_6_clear_queue(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        before = self.counters()
        goals = [self.send_q("left_arm", LEFT_SIDE[name]) for name in ("a", "b", "c")]
        self.wait_received()
        self.wait_for(lambda: len(self.status.get().queue) == 3, 2.0, "three goals waiting")
        self.assertIsNone(self.status.outcome(long_goal), "the long move ended before clear_queue")
        self.clear_pub.publish(Bool(data=True))
        self.wait_for(lambda: self.status.get().cleared == before["cleared"] + 3, 2.0,
                      f"cleared == {before['cleared'] + 3}")
        self.assertEqual(len(self.status.get().queue), 0)
        self.wait_reached(long_goal, 15.0, "(the long move)")
        self.wait_idle()
        time.sleep(0.5)
        after = self.counters()
        self.assertEqual(after["reached"], before["reached"] + 1, "a cleared goal was reached")
        self.assertEqual(after["cleared"], before["cleared"] + 3)
        for g in goals:
            out = self.status.outcome(g)
            self.assertTrue(out is None or out["outcome"] == "cleared", f"cleared goal {g}: {out}")
        self.assert_no_collisions()

    def test_7_retries_running_out(self):
        # A goal that collides with the left arm at home: retryable (the left arm may move on), so it fails 5 times
        # at priority 1, 5 more at priority 0 (each after a pause: nothing changes in the cell) and is discarded.
        before = self.counters()
        t0 = now()
        goal = self.send_q("right_arm", RIGHT_INTO_LEFT_HOME, priority=1)
        out = self.wait_outcome(goal, 30.0)
        self.assertEqual(out["outcome"], "discarded", out["entry"])
        self.assertIn("will rest", out["reason"])
        self.wait_for(lambda: self.status.get().discarded == before["discarded"] + 1, 2.0, "discarded + 1")
        self.assertEqual(self.status.get().rejected, before["rejected"])
        # The priority as the status showed it while the goal was retried (current_goal): never increasing.
        tag = re.compile(rf"^goal {goal} \(priority (\d+),")
        seen = []
        for msg in self.status.since(t0):
            for a in ARMS:
                m = tag.match(arm_status(msg, a).current_goal)
                if m:
                    seen.append(int(m.group(1)))
        self.assertEqual(seen, sorted(seen, reverse=True), f"priority rose while retrying: {seen}")
        self.assertTrue(set(seen) <= {0, 1}, seen)
        # Attempts, from the commander's log: one "goal N: <reason>" warning per failed attempt.
        time.sleep(0.3)
        attempts = self.rosout.matching(f"goal {goal}: the goal configuration collides")
        self.assertEqual(len(attempts), 10, [a[2] for a in attempts])  # 5 at priority 1, 5 at priority 0
        self.assert_no_collisions()

    def test_7a_unreachable_pose_rejected_without_retries(self):
        before = self.counters()
        T = np.eye(4)
        T[:3, 3] = [3.0, 0.0, 0.5]  # ~3 m from either base: no arm reaches it
        goal = self.send(T, "", priority=3)
        out = self.wait_outcome(goal, 10.0)
        self.assertEqual(out["outcome"], "rejected", out["entry"])
        self.assertIn("no arm can reach the pose", out["reason"])
        for arm in ARMS:
            self.assertIn(f"{arm}: naive plan", out["reason"])
        self.wait_for(lambda: self.status.get().rejected == before["rejected"] + 1, 2.0, "rejected + 1")
        self.assertEqual(self.status.get().discarded, before["discarded"])
        # The pose is tried once per arm, never retried.
        time.sleep(0.3)
        self.assertEqual(len(self.rosout.matching(f"goal {goal}: left_arm cannot reach it")) +
                         len(self.rosout.matching(f"goal {goal}: right_arm cannot reach it")), 1)
        self.assert_no_collisions()

    # The status shows a retried goal with the priority retries lowered it to, not the one it was sent with.
    def test_7b_retried_goal_shows_its_lowered_priority_in_the_queue(self):
        # Deterministic variant of scenario 7: the goal (into the right arm at home) is left-arm only, sent with a
        # priority-0 move back while the left arm is busy; retries are paced (0.5 s, or after a commit), so the goal
        # waits in the queue between attempts, first at priority 1, then at 0, observable at 10 Hz.
        self.prepare_long_move()
        long_goal = self.start_long_move()
        T = CELL.fk("left_arm", LEFT_INTO_RIGHT_HOME)
        t0 = now()
        goal = self.send(T, "left_arm", priority=1)
        back = self.send_q("left_arm", LONG_FROM, priority=0)
        self.wait_received()
        self.assertIsNone(self.status.outcome(long_goal), "the long move ended before the goals were queued")
        self.wait_reached(long_goal, 15.0, "(the long move)")
        self.wait_reached(back, 15.0, "(the move back)")
        out = self.wait_outcome(goal, 15.0)
        self.assertEqual(out["outcome"], "discarded", out["entry"])
        self.assertIn("will rest", out["reason"])
        time.sleep(0.3)
        attempts = self.rosout.matching(f"goal {goal}: the goal configuration collides")
        self.assertEqual(len(attempts), 10, [a[2] for a in attempts])  # 5 at priority 1, 5 at priority 0
        fifth = sorted(a[0] for a in attempts)[4]
        # The status' view of the goal in the queue: (stamp, shown priority, queue order), before and after its
        # priority dropped.
        shown = []
        for msg in self.status.since(t0):
            entries = [(g.priority, abs(g.pose.pose.position.x - T[0, 3]) < 1e-9) for g in msg.queue]
            for prio, mine in entries:
                if mine:
                    shown.append((msg.header.stamp.to_sec(), prio, [p for p, _ in entries]))
        before_drop = [x for x in shown if x[0] < fifth - 0.05]
        after_drop = [x for x in shown if x[0] > fifth + 0.05]
        self.assertTrue(before_drop and after_drop, f"goal {goal} not seen waiting in the queue: {shown}")
        self.assertEqual({p for _, p, _ in before_drop}, {1}, before_drop)
        self.assertEqual({p for _, p, _ in after_drop}, {0},
                         f"after its 5 failed attempts at priority 1 the queue still shows goal {goal} with priority "
                         f"{sorted({p for _, p, _ in after_drop})} (queue priorities then: {after_drop[0][2]})")
        self.assert_no_collisions()

    def test_8_busy_arm_goal_does_not_block_any_arm_goal(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        left_goal = self.send_q("left_arm", LEFT_SIDE["a"])
        any_goal = self.send(FRUIT, "", priority=0)
        self.wait_received()
        self.assertIsNone(self.status.outcome(long_goal), "the long move ended before the goals were queued")
        fruit = self.wait_reached(any_goal, 20.0, "(the fruit, any arm)")
        left = self.wait_reached(left_goal, 20.0, "(left-arm goal)")
        self.assertEqual(fruit["arm"], "right_arm")
        self.assertLess(fruit["order"], left["order"], "the any-arm goal waited for the left-arm goal")
        self.assertIsNotNone(self.status.outcome(long_goal))
        self.assertLess(self.status.outcome(long_goal)["order"], left["order"])
        self.assert_no_collisions()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "two_arms", TestTwoArms)
