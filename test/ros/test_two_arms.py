#!/usr/bin/python3
"""rostest of the whole running cell (launch/two_arms.launch, default two-arm cell, namespace /two_arms).

The cell is driven through its one client, multi_arm_planner.cell_client.CellClient: goals go in through
/two_arms/dual_commander/submit_goal (which answers each goal's id), clear_queue on .../clear_queue; the verdicts
come from the goal events (/two_arms/dual_commander/events: outcomes, refusals with their reason_code, commits),
the status (counters, queue, each arm's status and is_moving) and /two_arms/joint_states. Before every scenario both
arms are sent home (H goals, waited for), so each starts from a known state.

Safety, twice, asserted at the end of every scenario (its homing included):
* the cell's independent safety monitor (launch/safety_monitor.launch, part of two_arms.launch): the latest
  /two_arms/safety published after the scenario says collisions == 0 (events since start) and no last_collision;
* the test's own witness: every received joint_states message (one arm's joints) is combined with the other arm's
  latest state, extrapolated to the same stamp with its published velocity, and the full-cell state is checked with
  multi_arm_planner.Cell.check; no invalid state may have been seen.
"""
import collections
import math
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from multi_arm_planner import Cell
from multi_arm_planner.cell_client import CellClient
from multi_arm_planner.goal_input import quaternion_from_matrix
from multi_arm_planner.msg import GoalPose
from multi_arm_planner.test_suite import waited_for
from multi_arm_planner.trajectory import Trajectory

NS = "/two_arms/"


def running_cell():
    """The cell as launched (the default one, or two_arms_meshes.test's from URDF and meshes)."""
    return Cell.from_text(rospy.get_param(NS + "cell_config"))


CELL = running_cell()  # main thread only (a Cell is not thread safe); the monitor has its own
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
        self.cell = running_cell()  # used only in this subscriber's callback thread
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


def arm_status(msg, arm):
    return next(s for s in msg.arms if s.arm == arm)


def describe(event):
    """A GoalEvent in words, for failure messages."""
    return (f"goal {event.goal_id} {event.event}" + (f" by {event.arm}" if event.arm else "")
            + (f" [{event.reason_code}]" if event.reason_code else "") + (f": {event.reason}" if event.reason else ""))


class CellTestCase(unittest.TestCase):
    """A running cell driven through the cell's one client (CellClient: submit_goal, clear_queue, the goal events,
    the status) and judged from the events, joint_states and /two_arms/safety: the setup and helpers every
    cell-level rostest shares (no tests of its own)."""

    client_name = "test_two_arms_client"

    @classmethod
    def setUpClass(cls):
        rospy.init_node(cls.client_name)
        cls.monitor = Monitor()
        cls.client = CellClient.for_cell(CELL)
        cls.clear_pub = rospy.Publisher(NS + "dual_commander/clear_queue", Bool, queue_size=10)
        missing = cls.client.wait_ready(60.0)
        deadline = time.time() + 10
        while time.time() < deadline and cls.clear_pub.get_num_connections() == 0:
            time.sleep(0.05)
        if missing or any(cls.monitor.joints(a) is None for a in ARMS) or cls.clear_pub.get_num_connections() == 0:
            raise RuntimeError(f"the cell did not come up within 60 s ({missing or 'clear_queue, joint states'})")

    # ---- helpers -----------------------------------------------------------------------------------
    def setUp(self):
        self.t_start = now()
        self.home()

    def send(self, T, assign_to="", priority=0, frame="world", pose=None):
        """Submits a GoalPose for the 4x4 tool pose T (or the PoseStamped `pose` as it is); returns the goal's id."""
        msg = GoalPose(pose=pose if pose is not None else pose_msg(T, frame), assign_to=assign_to,
                       priority=priority)
        return self.client.send_msg(msg).goal_id

    def send_q(self, arm, q, priority=0, assign=True):
        return self.send(CELL.fk(arm, q), arm if assign else "", priority)

    def wait_for(self, predicate, timeout, what):
        deadline = time.time() + timeout
        while time.time() < deadline and not rospy.is_shutdown():
            value = predicate()
            if value:
                return value
            time.sleep(0.01)
        s = self.client.status()
        state = "no status" if s is None else (
            f"counters {self.counters()}, queue {[(g.assign_to, g.priority) for g in s.queue]}, " + ", ".join(
                f"{a.arm}: {a.status} {a.current_goal!r}" for a in s.arms))
        self.fail(f"timed out after {timeout} s waiting for {what}; last status: {state}")

    def counters(self):
        return self.client.counters()

    def wait_outcome(self, goal_id, timeout):
        """The goal's final GoalEvent."""
        return self.wait_for(lambda: self.client.outcome(goal_id), timeout, f"an outcome of goal {goal_id}")

    def wait_reached(self, goal_id, timeout, what=""):
        out = self.wait_outcome(goal_id, timeout)
        self.assertEqual(out.event, "reached", f"goal {goal_id} {what}: {describe(out)}")
        return out

    def wait_busy(self, arm, goal_id, timeout=5.0):
        """Until `arm` works on goal `goal_id` with its motion committed (waiting for its start or moving)."""
        self.wait_for(lambda: [e for e in self.client.committed(goal_id) if e.arm == arm], timeout,
                      f"{arm} busy with goal {goal_id}")

    def wait_idle(self, timeout=5.0):
        self.wait_for(lambda: all(a.status == "idle" and not a.current_goal for a in self.client.status().arms),
                      timeout, "both arms idle")

    def refusals(self, goal_id, code=None):
        """The goal's refused (and failed) events, of reason_code `code` if given."""
        return [e for e in self.client.refusals(goal_id) if code is None or e.reason_code == code]

    def home(self):
        for attempt in range(2):
            ids = {arm: self.send_q(arm, H) for arm in ARMS}
            outs = {arm: self.wait_outcome(ids[arm], 20.0) for arm in ARMS}
            if all(o.event == "reached" for o in outs.values()):
                break
            rospy.logwarn(f"homing attempt {attempt + 1}: {[describe(o) for o in outs.values()]}")
        else:
            self.fail(f"could not bring both arms home: {[describe(o) for o in outs.values()]}")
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

    def fill_pipeline(self):
        """The left arm plans its next goal while it moves: gives it one (the long move back), and waits until it is
        committed, so that goals sent from now on wait in the queue. Returns its id."""
        goal = self.send_q("left_arm", LONG_FROM)
        self.assertIsNotNone(self.client.wait_committed(goal, 5.0), "the next goal was not committed during the move")
        return goal

    def assert_no_collisions(self):
        msg = self.client.wait_safety_after(time.monotonic() + 0.05, 3.0)
        self.assertIsNotNone(msg, "no /two_arms/safety message within 3 s after the scenario")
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
        # The right arm's goal collides with the idle left arm where it rests, and is free with the left arm at home:
        # refused with the reason, the left arm makes way (goes home) and the goal is reached on a later attempt.
        self.wait_reached(self.send_q("left_arm", L_FRONT), 15.0, "(left parked in front)")
        self.wait_idle()
        goal = self.send_q("right_arm", R_INTO_L_FRONT)
        out = self.wait_reached(goal, 30.0, "(the goal where the left arm was parked)")
        self.assertEqual(out.arm, "right_arm")
        refused = self.refusals(goal, "goal_blocked")
        self.assertTrue(refused, f"goal {goal} was not refused goal_blocked: {[describe(e) for e in self.refusals(goal)]}")
        self.assertIn("the goal configuration collides with where left_arm will rest", refused[0].reason)
        made_way = self.client.events(goal, ("make_way",))
        self.assertEqual([e.arm for e in made_way], ["left_arm"], "the left arm did not make way (once)")
        home_moves = [e for e in self.client.events(0, ("committed",)) if e.arm == "left_arm"
                      and e.header.stamp.to_sec() >= made_way[0].header.stamp.to_sec()]
        self.assertTrue(home_moves, "no make-way move of the left arm was committed")
        self.assertLess(home_moves[0].start_time.to_sec(), self.client.committed(goal)[-1].start_time.to_sec(),
                        "the right arm set off before the left arm's make-way move")
        self.wait_idle()
        self.assertLess(np.abs(self.monitor.joints("left_arm") - H).max(), 1e-2, "the left arm is not home")
        self.assert_no_collisions()

    def test_4_collision_during_execution(self):
        before = self.counters()
        for attempt in range(3):
            if attempt:
                self.home()
            left = self.send_q("left_arm", L_FRONT)
            # Planned while the left arm's sweep is committed (as the test suite does): sent 20 ms after the left
            # goal, the right goal was once planned against the left arm at home, refused at commit, and planned
            # again late enough to pass behind the sweep.
            self.assertIsNotNone(self.client.wait_committed(left, 10.0), "the left arm's sweep was not committed")
            right = self.send_q("right_arm", C_CUT)
            self.wait_reached(left, 20.0)
            self.wait_reached(right, 20.0)
            # The right arm's plan avoids the sweep by a Rework, or the simple way (the test suite's criterion): a
            # hold or a later start without which it meets the sweep. Neither, the move planned did not meet the
            # sweep at all (seen in the mesh cell, whose plans take longer): nothing to avoid, tried again.
            plans = self.client.committed(right)
            sweeps = {"left_arm": Trajectory.from_msg(e.trajectory) for e in self.client.committed(left)[-1:]}
            reworked = any(e.reworks > 0 for e in plans)
            waited = max([waited_for(CELL, e, sweeps) for e in plans], default=0.0)
            if reworked or waited > 0:
                break
            rospy.logwarn(f"collision during execution, attempt {attempt + 1}: nothing to avoid: "
                          f"{[describe(e) for e in self.client.events(right)]}")
        self.assertTrue(reworked or waited > 0, f"the right arm's committed plan neither was reworked nor waited: "
                                                f"{[describe(e) for e in self.client.events(right)]}")
        if reworked:
            self.wait_for(lambda: self.counters()["reworks"] > before["reworks"], 2.0,
                          f"reworks > {before['reworks']}")
        self.assert_no_collisions()

    def test_5_priority_order(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        self.fill_pipeline()
        goals = {p: self.send_q("left_arm", LEFT_SIDE[name], priority=p) for p, name in ((1, "a"), (5, "b"), (3, "c"))}
        self.wait_for(lambda: len(self.client.status().queue) == 3, 2.0, "three goals waiting")
        s = self.client.status()
        self.assertIsNone(self.client.outcome(long_goal), "the long move ended before the goals were queued")
        self.assertEqual([g.priority for g in s.queue], [5, 3, 1], "queue not in priority order")
        outs = {p: self.wait_reached(g, 30.0, f"(priority {p})") for p, g in goals.items()}
        order = [p for p, _ in sorted(outs.items(), key=lambda kv: kv[1].header.stamp.to_sec())]
        self.assertEqual(order, [5, 3, 1], f"reached in priority order {order}")
        self.assertLess(self.client.outcome(long_goal).header.stamp.to_sec(),
                        min(o.header.stamp.to_sec() for o in outs.values()))
        self.assert_no_collisions()

    def test_6_clear_queue(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        before = self.counters()
        back = self.fill_pipeline()
        goals = [self.send_q("left_arm", LEFT_SIDE[name]) for name in ("a", "b", "c")]
        self.wait_for(lambda: len(self.client.status().queue) == 3, 2.0, "three goals waiting")
        self.assertIsNone(self.client.outcome(long_goal), "the long move ended before clear_queue")
        self.clear_pub.publish(Bool(data=True))
        self.wait_for(lambda: self.counters()["cleared"] == before["cleared"] + 3, 2.0,
                      f"cleared == {before['cleared'] + 3}")
        self.assertEqual(len(self.client.status().queue), 0)
        self.wait_reached(long_goal, 15.0, "(the long move)")
        self.wait_reached(back, 15.0, "(the long move back, committed before clear_queue)")
        self.wait_idle()
        time.sleep(0.5)
        after = self.counters()
        self.assertEqual(after["reached"], before["reached"] + 2, "a cleared goal was reached")
        self.assertEqual(after["cleared"], before["cleared"] + 3)
        for g in goals:
            out = self.wait_outcome(g, 2.0)
            self.assertEqual((out.event, out.reason_code), ("cleared", "clear_queue"), describe(out))
            self.assertFalse(self.client.events(g, ("planned", "refused", "committed")), f"cleared goal {g} was tried")
        self.assert_no_collisions()

    def test_7_refused_goal_nothing_will_change_is_discarded_at_once(self):
        # A goal that collides with the left arm at home, where it rests (an arm at home never makes way), while
        # nothing in the cell moves: refused once, then discarded at once -- no retry can succeed.
        before = self.counters()
        goal = self.send_q("right_arm", RIGHT_INTO_LEFT_HOME, priority=1)
        out = self.wait_outcome(goal, 10.0)
        self.assertEqual((out.event, out.reason_code), ("discarded", "goal_blocked"), describe(out))
        self.assertIn("collides with where left_arm will rest", out.reason)
        self.assertTrue(out.reason.endswith("nothing in the cell will change that"), out.reason)
        refused = self.refusals(goal)
        self.assertEqual([(e.reason_code, e.attempt) for e in refused], [("goal_blocked", 1)],
                         [describe(e) for e in refused])
        received = self.client.events(goal, ("received",))[0].header.stamp.to_sec()
        self.assertLess(out.header.stamp.to_sec() - received, 2.0, "the hopeless goal was kept waiting")
        self.assertFalse(self.client.events(goal, ("make_way",)), "the left arm at home was asked to make way")
        self.wait_for(lambda: self.counters()["discarded"] == before["discarded"] + 1, 2.0, "discarded + 1")
        self.assertEqual(self.counters()["rejected"], before["rejected"])
        self.assert_no_collisions()

    def test_7a_unreachable_pose_rejected_without_retries(self):
        before = self.counters()
        T = np.eye(4)
        T[:3, 3] = [3.0, 0.0, 0.5]  # ~3 m from either base: no arm reaches it
        goal = self.send(T, "", priority=3)
        out = self.wait_outcome(goal, 10.0)
        self.assertEqual((out.event, out.reason_code), ("rejected", "unreachable"), describe(out))
        self.assertIn("no arm can reach the pose", out.reason)
        for arm in ARMS:
            self.assertIn(f"{arm}: naive plan", out.reason)
        self.wait_for(lambda: self.counters()["rejected"] == before["rejected"] + 1, 2.0, "rejected + 1")
        self.assertEqual(self.counters()["discarded"], before["discarded"])
        # The pose is tried once per arm, never retried.
        refused = self.refusals(goal)
        self.assertEqual(sorted(e.arm for e in refused), ARMS, [describe(e) for e in refused])
        self.assert_no_collisions()

    # The status shows a retried goal with the priority retries lowered it to, not the one it was sent with.
    def test_7b_retried_goal_shows_its_lowered_priority_in_the_queue(self):
        # A left-arm goal into the right arm at home (priority 1), refused, and tried again each time the right arm
        # rests somewhere else (what the goal was blocked by changed) -- the right arm moves between home and a pose
        # next to it, where the goal is blocked as well: after 5 refusals at priority 1 its priority drops to 0,
        # and the status' queue shows it so. Once no move is left it is discarded at once.
        T = CELL.fk("left_arm", LEFT_INTO_RIGHT_HOME)
        near_home = H + np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
        t0 = now()
        # Queued first, so the cell is busy (a goal refused in a cell where nothing moves is discarded at once).
        moves = [self.send_q("right_arm", near_home if k % 2 == 0 else H, priority=0) for k in range(11)]
        self.wait_busy("right_arm", moves[0])
        goal = self.send(T, "left_arm", priority=1)
        for g in moves:
            self.wait_reached(g, 20.0, "(a right-arm move)")
        out = self.wait_outcome(goal, 15.0)
        self.assertEqual(out.event, "discarded", describe(out))
        self.assertIn("will rest", out.reason)
        refused = self.refusals(goal, "goal_blocked")
        self.assertGreaterEqual(len(refused), 6, [describe(e) for e in self.refusals(goal)])
        self.assertEqual([e.priority for e in refused[:6]], [1] * 5 + [0], [describe(e) for e in refused])
        fifth = refused[4].header.stamp.to_sec()
        # The status' view of the goal in the queue: (stamp, shown priority, queue order), before and after its
        # priority dropped.
        shown = []
        for msg in self.client.status_history(t0):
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
        self.assertIsNone(self.client.outcome(long_goal), "the long move ended before the goals were queued")
        fruit = self.wait_reached(any_goal, 20.0, "(the fruit, any arm)")
        left = self.wait_reached(left_goal, 20.0, "(left-arm goal)")
        self.assertEqual(fruit.arm, "right_arm")
        self.assertLess(fruit.header.stamp.to_sec(), left.header.stamp.to_sec(),
                        "the any-arm goal waited for the left-arm goal")
        self.assertIsNotNone(self.client.outcome(long_goal))
        self.assertLess(self.client.outcome(long_goal).header.stamp.to_sec(), left.header.stamp.to_sec())
        self.assert_no_collisions()

    def test_9_status_follows_the_arm_through_a_motion(self):
        # Every status message while the left arm executes (between its goal's `started` and `reached` events) in
        # which its joints moved since the previous message says is_moving and "moving"; between `committed` and
        # `started` it says "waiting", before the commit idle or planning, and after `reached` idle.
        goal = self.send_q("left_arm", A_L)
        out = self.wait_reached(goal, 15.0)
        committed, = self.client.committed(goal)
        started = self.wait_for(lambda: self.client.events(goal, ("started",)), 2.0, "the started event")[0]
        received = self.client.events(goal, ("received",))[0].header.stamp.to_sec()
        t_commit, t_start, t_end = (e.header.stamp.to_sec() for e in (committed, started, out))
        # The start is the committed one, or the one a `late` event moved it to (start_postponed: the goal could
        # not have reached the controller in time).
        planned = ([committed] + [e for e in self.client.events(goal, ("late",))
                                  if e.reason_code == "start_postponed"])[-1]
        self.assertAlmostEqual(t_start, planned.start_time.to_sec(), places=6)
        duration = committed.end_time.to_sec() - committed.start_time.to_sec()
        self.assertTrue(0.8 < duration < 3.0, f"the motion takes {duration:.2f} s")
        time.sleep(0.5)  # statuses after the end
        statuses = [(m.header.stamp.to_sec(), arm_status(m, "left_arm")) for m in self.client.status_history(received)]
        MARGIN = 0.05  # s: a status is stamped just before the arm states in it are read; events a little after
        moved, still_moving, wrong = 0, 0, []
        for (t_prev, prev), (t, s) in zip(statuses, statuses[1:]):
            joints_moved = np.abs(np.array(s.joint_positions) - np.array(prev.joint_positions)).max() > 1e-6
            if t_start + MARGIN <= t <= t_end - MARGIN:
                moved += joints_moved
                if joints_moved and not (s.is_moving and s.status == "moving"):
                    wrong.append((round(t - t_start, 3), s.status, s.is_moving))
                still_moving += s.is_moving
            elif t_commit + MARGIN <= t <= t_start - MARGIN and (s.status, s.is_moving) != ("waiting", False):
                wrong.append((round(t - t_start, 3), s.status, s.is_moving, "before the start"))
            elif t < t_commit - MARGIN and (s.status not in ("idle", "planning", "waiting") or s.is_moving):
                # (waiting: the arm is committed a moment before the event, once its goal is sent)
                wrong.append((round(t - t_start, 3), s.status, s.is_moving, "before the commit"))
            elif t > t_end + MARGIN and (s.status, s.is_moving) != ("idle", False):
                wrong.append((round(t - t_start, 3), s.status, s.is_moving, "after the end"))
        rospy.loginfo(f"test_9: {len(statuses)} statuses; {moved} during the {duration:.2f} s motion with the joints "
                      f"moving, {still_moving} with is_moving; seen: {sorted({s.status for _, s in statuses})}")
        self.assertGreater(moved, 5, "too few statuses with the joints moving to judge")
        self.assertEqual(wrong, [], "statuses contradicting the arm's motion (s after the start, status, is_moving)")
        self.assertTrue(any(t > t_end + MARGIN for t, _ in statuses), "no status after the motion")
        self.assert_no_collisions()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "two_arms", TestTwoArms)
