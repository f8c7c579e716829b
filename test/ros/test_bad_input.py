#!/usr/bin/python3
"""rostest of bad input to the whole running cell (launch/two_arms.launch with goal_timeout 10 s, namespace /two_arms).

Every scenario sends goals the DualCommander must refuse or handle specially, then checks: the goal's outcome and
reason in the status (each arm's goals_list "id: outcome (reason)"), its line in the commander's log (/rosout), the
counters, that the commander carries on (a valid goal sent afterwards is reached) and that nothing collided (the
safety monitor's /two_arms/safety and the test's own full-cell check of every joint state).

The scenarios: malformed goals (NaN or infinite position, zero quaternion, a quaternion far from unit length, an
empty PoseStamped, an unknown frame_id or assign_to), a tool point inside the base box, inside the ground or below
z = 0 (all rejected as they arrive); frames tf resolves and near-unit quaternions (accepted); a goal inside where the
other arm rests (retried, then discarded); priorities 255 and 0; a goal waiting past goal_timeout (expired); a burst
of 10,000 goals in one second (status still at 10 Hz, every goal accounted for, memory bounded).

The scenario helpers (homing before each scenario, sending, waiting, the safety assertion) are test_two_arms', so both
tests judge the cell alike. A pose no arm can reach is test_two_arms' scenario 7a.
"""
import itertools
import math
import re
import threading
import time
import warnings
import xmlrpc.client

import numpy as np
import rosgraph
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Bool

from multi_arm_planner.msg import GoalPose
from test_two_arms import (A_L, A_R, ARMS, CELL, COMMANDER_NODE, FRUIT, H, LEFT_INTO_RIGHT_HOME, LEFT_SIDE, LONG_FROM,
                           LONG_TO, NS, CellTestCase, pose_msg)

GOAL_TIMEOUT = 10.0  # bad_input.test's goal_timeout
BURST = 10000


def pose_at(xyz, frame="world"):
    """A tool pose at xyz pointing down (tool z = world -z)."""
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    T[:3, 3] = xyz
    return pose_msg(T, frame)


def commander_pid():
    caller = rospy.get_name()
    uri = rosgraph.Master(caller).lookupNode(COMMANDER_NODE)
    code, message, pid = xmlrpc.client.ServerProxy(uri).getPid(caller)
    if code != 1:
        raise RuntimeError(f"getPid of {COMMANDER_NODE}: {message}")
    return pid


def rss_mib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS in /proc/{pid}/status")


class TestBadInput(CellTestCase):
    client_name = "test_bad_input_client"

    @classmethod
    def goal_publisher(cls):
        # Synchronous (queue_size=None): a publisher queue would drop goals of the burst on the test's side, and
        # writing straight to the socket is also the fastest way rospy sends them (rospy warns about it).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SyntaxWarning)
            return rospy.Publisher(NS + "dual_commander/goal_pose", GoalPose, queue_size=None)

    def assert_logged(self, goal_id, text, timeout=2.0):
        """The commander logged a line about goal `goal_id` containing `text`."""
        self.wait_for(lambda: [line for line in self.rosout.matching(text) if f"goal {goal_id} " in line[2]],
                      timeout, f"a log line of goal {goal_id} with {text!r}")

    def assert_tool_at(self, arm, T, what):
        time.sleep(0.1)
        reached = CELL.fk(arm, self.monitor.joints(arm))
        self.assertLess(np.linalg.norm(reached[:3, 3] - T[:3, 3]), 1e-3, f"{arm} tool not at {what}")

    # ---- scenarios -----------------------------------------------------------------------------------
    def test_1_malformed_goals_rejected_with_their_reason(self):
        def variant(x=None, z=None, q=None, frame="world"):
            p = pose_msg(CELL.fk("left_arm", A_L), frame)
            if x is not None:
                p.pose.position.x = x
            if z is not None:
                p.pose.position.z = z
            if q is not None:
                o = p.pose.orientation
                o.x, o.y, o.z, o.w = q
            return p

        o = variant().pose.orientation
        bad = [("NaN position", variant(x=math.nan), "left_arm", "pose has a NaN or infinite value"),
               ("infinite position", variant(z=-math.inf), "left_arm", "pose has a NaN or infinite value"),
               ("zero quaternion", variant(q=(0.0, 0.0, 0.0, 0.0)), "left_arm",
                "pose orientation is a zero quaternion"),
               ("quaternion of norm 1.5", variant(q=(1.5 * o.x, 1.5 * o.y, 1.5 * o.z, 1.5 * o.w)), "left_arm",
                "quaternion has norm 1.5, expected 1"),
               ("empty PoseStamped", PoseStamped(), "", "pose orientation is a zero quaternion"),
               ("unknown frame", variant(frame="nowhere_link"), "left_arm", "unknown frame_id 'nowhere_link'"),
               ("unknown assign_to", variant(), "middle_arm", "unknown assign_to 'middle_arm'"),
               ("tool inside the base box", pose_at((0.0, 0.0, 0.012)), "",
                "lies inside the environment object 'base_box'"),
               ("tool inside the ground", pose_at((0.0, 0.6, -0.02)), "right_arm",
                "lies inside the environment object 'ground'"),
               ("tool below the ground", pose_at((0.0, 0.5, -0.005)), "left_arm", "is below the ground (z < 0)")]
        before = self.counters()
        for what, pose, assign_to, reason in bad:
            goal = self.send(None, assign_to, pose=pose)
            out = self.wait_outcome(goal, 3.0)
            self.assertEqual(out["outcome"], "rejected", f"{what}: {out['entry']}")
            self.assertIn(reason, out["reason"], what)
            self.assertNotIn("no arm can reach", out["reason"], f"{what}: not rejected as it arrived")
            if assign_to in ARMS:
                self.assertEqual(out["arm"], assign_to, f"{what}: shown in the wrong arm's goals_list")
            self.assert_logged(goal, f"rejected ({out['reason']})")
        self.wait_for(lambda: self.counters()["rejected"] == before["rejected"] + len(bad), 2.0,
                      f"rejected == {before['rejected'] + len(bad)}")
        # The commander carries on: a valid goal, its quaternion 0.05 % off unit length (normalised).
        T = CELL.fk("left_arm", A_L)
        pose = pose_msg(T)
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = (1.0005 * v for v in (o.x, o.y, o.z, o.w))
        self.wait_reached(self.send(None, "left_arm", pose=pose), 15.0, "(valid goal after the malformed ones)")
        self.assert_tool_at("left_arm", T, "the valid goal")
        after = self.counters()
        self.assertEqual(after["received"], before["received"] + len(bad) + 1)
        self.assertEqual(after["reached"], before["reached"] + 1)
        for key in ("discarded", "cleared", "expired"):
            self.assertEqual(after[key], before[key], f"a malformed goal ended {key}")
        self.assert_no_collisions()

    def test_2_frames_tf_resolves_are_accepted(self):
        # A left-arm goal in the left arm's base frame (published by robot_state_publisher on /tf_static), one in
        # the right arm's tool frame (moving, /tf: latest transform), and "/world".
        T_left = CELL.fk("left_arm", A_L)
        world_T_base = np.eye(4)
        world_T_base[:3, 3] = [-0.25, 0.0, 0.025]  # the left base (contract), identity orientation
        goal = self.send(np.linalg.inv(world_T_base) @ T_left, "left_arm", frame="left_base_link")
        self.wait_reached(goal, 15.0, "(pose in left_base_link)")
        self.assert_tool_at("left_arm", T_left, "the pose given in left_base_link")

        T_right = CELL.fk("right_arm", A_R)
        goal = self.send(T_right, "right_arm", frame="/world")
        self.wait_reached(goal, 15.0, "(pose in /world)")
        self.assert_tool_at("right_arm", T_right, "the pose given in /world")

        # 5 cm along the right tool's own z axis, in the tool's frame: where the right tool points.
        tool_T_goal = np.eye(4)
        tool_T_goal[2, 3] = 0.05
        time.sleep(0.5)  # the right arm at rest long enough for tf's latest transform to be the rest pose
        expected = CELL.fk("right_arm", self.monitor.joints("right_arm")) @ tool_T_goal
        goal = self.send(tool_T_goal, "right_arm", frame="right_tool0")
        self.wait_reached(goal, 15.0, "(pose in right_tool0)")
        self.assert_tool_at("right_arm", expected, "the pose given in right_tool0")
        self.assert_no_collisions()

    def test_3_goal_where_the_other_arm_rests_is_retried_then_discarded(self):
        # A left-arm pose whose every IK solution collides with the right arm at home, where it rests (an arm at
        # home does not make way).
        before = self.counters()
        goal = self.send_q("left_arm", LEFT_INTO_RIGHT_HOME, priority=0)
        out = self.wait_outcome(goal, 30.0)
        self.assertEqual(out["outcome"], "discarded", out["entry"])
        self.assertIn("collides with where right_arm will rest", out["reason"])
        self.assertEqual(out["arm"], "left_arm")
        self.assert_logged(goal, "discarded (")
        # Retried (5 attempts at priority 0), not rejected: the right arm may move on.
        attempts = self.rosout.matching(f"goal {goal}: the goal configuration collides with where right_arm")
        self.assertEqual(len(attempts), 5, [a[2] for a in attempts])
        after = self.counters()
        self.assertEqual(after["discarded"], before["discarded"] + 1)
        self.assertEqual(after["rejected"], before["rejected"])
        self.wait_reached(self.send_q("left_arm", A_L), 15.0, "(valid goal after the discarded one)")
        self.assert_no_collisions()

    def log_lines(self, goal_id):
        """The commander's log lines about goal `goal_id`: [(stamp, text)]."""
        tag = re.compile(rf"\bgoal {goal_id}\b")
        return [(t, text) for t, _, text in self.rosout.matching(f"goal {goal_id}") if tag.search(text)]

    def first_attempt(self, goal_id):
        """When the commander first dispatched goal `goal_id`: its first log line but the one saying it was queued."""
        stamps = [t for t, text in self.log_lines(goal_id) if "queued goal" not in text]
        return min(stamps) if stamps else None

    def test_4_priorities_255_and_0_are_accepted_and_honoured(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        low = self.send_q("left_arm", LEFT_SIDE["a"], priority=0)
        high = self.send_q("left_arm", LEFT_SIDE["b"], priority=255)
        self.wait_received()
        self.wait_for(lambda: [g.priority for g in self.status.get().queue] == [255, 0], 2.0,
                      "the queue showing priorities [255, 0]")
        self.assertIsNone(self.status.outcome(long_goal), "the long move ended before the goals were queued")
        for p, g in ((255, high), (0, low)):
            self.wait_reached(g, 30.0, f"(priority {p})")
        # Honoured: the arm took the priority-255 goal first (a refused attempt may let the other overtake it later).
        time.sleep(0.3)
        self.assertLess(self.first_attempt(high), self.first_attempt(low), "the priority-0 goal was taken first")
        self.assert_no_collisions()

    def test_5_goal_waiting_past_goal_timeout_expires(self):
        # The left arm is kept busy with long moves (priority 5), two always waiting behind the one under way, so
        # none waits long and a refused one (retried after a pause) still has another to stand in for it; the
        # priority-0 goal behind them waits until it expires, never taken.
        self.prepare_long_move()
        moves = [self.start_long_move()]  # to LONG_TO
        targets = itertools.cycle([LONG_FROM, LONG_TO])
        waiting = [self.send_q("left_arm", next(targets), priority=5) for _ in range(2)]
        before = self.counters()
        victim = self.send_q("left_arm", LEFT_SIDE["a"], priority=0)
        t_sent = time.time()
        while self.status.outcome(victim) is None and time.time() - t_sent < GOAL_TIMEOUT + 10.0:
            self.wait_busy("left_arm", waiting[0], timeout=10.0)
            moves.append(waiting.pop(0))
            waiting.append(self.send_q("left_arm", next(targets), priority=5))
        out = self.wait_outcome(victim, 3.0)
        waited = out["seen"] - t_sent
        self.assertEqual(out["outcome"], "expired", out["entry"])
        self.assertEqual(out["reason"], f"waited more than {GOAL_TIMEOUT:g} s in the queue")
        self.assertGreater(waited, GOAL_TIMEOUT - 0.5)
        self.assertLess(waited, GOAL_TIMEOUT + 3.0)
        self.assert_logged(victim, f"expired ({out['reason']})")
        dispatched = [text for _, text in self.log_lines(victim)
                      if "queued goal" not in text and ": expired (" not in text]
        self.assertEqual(dispatched, [], "the expired goal was dispatched")
        for goal in moves + waiting:
            self.wait_reached(goal, 15.0, "(a long move)")
        self.wait_idle()
        after = self.counters()
        self.assertEqual(after["expired"], before["expired"] + 1)
        self.assertEqual(after["reached"], before["reached"] + len(moves) + len(waiting))
        self.wait_reached(self.send_q("left_arm", A_L), 15.0, "(valid goal after the expired one)")
        self.assert_no_collisions()

    def test_6_burst_of_10000_goals_in_one_second(self):
        # Left-arm goals alternating between two poses, every tenth with a NaN position. The queue (capacity 1000)
        # fills; the surplus is rejected as it arrives; what waits is cleared once every goal has been received.
        poses = [pose_msg(CELL.fk("left_arm", q)) for q in (A_L, H)]
        burst = []
        for k in range(BURST):
            msg = GoalPose(pose=poses[k % 2], assign_to="left_arm", priority=k % 3)
            if k % 10 == 9:
                msg.pose = pose_msg(CELL.fk("left_arm", A_L))
                msg.pose.pose.position.x = math.nan
            burst.append(msg)
        pid = commander_pid()
        rss_before = rss_mib(pid)
        rss_samples = [rss_before]
        sampling = threading.Event()

        def sample_rss():
            while not sampling.wait(0.05):
                rss_samples.append(rss_mib(pid))
        sampler = threading.Thread(target=sample_rss, daemon=True)
        sampler.start()

        before = self.counters()
        t0 = time.time()
        for chunk in range(10):  # 1000 goals every 0.1 s
            for msg in burst[chunk * 1000:(chunk + 1) * 1000]:
                self.goal_pub.publish(msg)
            time.sleep(max(0.0, t0 + 0.1 * (chunk + 1) - time.time()))
        sent_in = time.time() - t0
        type(self).sent += BURST
        self.wait_for(lambda: self.counters()["received"] == before["received"] + BURST, 60.0,
                      f"all {BURST} goals received")
        received_in = time.time() - t0
        self.clear_pub.publish(Bool(data=True))
        self.wait_for(lambda: not self.status.get().queue, 5.0, "the queue cleared")
        self.wait_idle(timeout=20.0)

        def outcomes():
            after = self.counters()
            return {k: after[k] - before[k] for k in ("received", "reached", "rejected", "discarded", "cleared",
                                                       "expired")}

        def ended():
            return sum(v for k, v in outcomes().items() if k != "received")
        # Every goal ends with one outcome: wait for the last ones (the cleared goals are logged one by one).
        deadline = time.time() + 20.0
        while ended() < BURST and time.time() < deadline:
            time.sleep(0.05)
        accounted_in = time.time() - t0
        sampling.set()
        sampler.join()
        t_end = time.time()
        delta = outcomes()
        gaps = np.diff([t for t, _ in self.status.history if t0 <= t <= t_end])
        rospy.loginfo(f"burst: sent in {sent_in:.2f} s, all received after {received_in:.2f} s, all ended after "
                      f"{accounted_in:.2f} s, outcomes {delta}; status gaps max {gaps.max():.3f} s, mean "
                      f"{gaps.mean():.3f} s; commander RSS {rss_before:.1f} MiB before, "
                      f"peak {max(rss_samples):.1f} MiB")
        self.assertEqual(delta["received"], BURST)
        self.assertEqual(ended(), BURST, f"goals without an outcome (silently dropped?): {delta}")
        self.assertEqual(delta["discarded"] + delta["expired"], 0, delta)
        # At most 1000 waiting at once, and a slot frees only when the arm takes a goal: the rest was rejected.
        self.assertGreaterEqual(delta["rejected"], BURST - 1000 - delta["reached"], delta)
        self.assertGreater(delta["cleared"], 900, delta)
        self.assertGreaterEqual(delta["reached"], 1, delta)
        self.assertLess(gaps.max(), 1.0, "the status stalled during the burst")
        self.assertLess(gaps.mean(), 0.2, "the status fell well below 10 Hz during the burst")
        self.assertLess(max(rss_samples) - rss_before, 100.0, "the commander's memory grew by more than 100 MiB")
        # The log: a flood of rejections summarised, not 9000 lines.
        summaries = self.rosout.matching("more goals rejected in")
        self.assertTrue(summaries, "no summary of the burst's rejections in the log")
        self.assertTrue(any("queue full (1000 goals waiting)" in s[2] for s in summaries), summaries[-1][2])
        self.assertTrue(any("pose has a NaN or infinite value" in s[2] for s in summaries), summaries[-1][2])
        # And the commander carries on.
        self.wait_reached(self.send(FRUIT, ""), 20.0, "(valid goal after the burst)")
        self.assert_no_collisions()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "bad_input", TestBadInput)
