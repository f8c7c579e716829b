#!/usr/bin/python3
"""rostest of bad input to the whole running cell (launch/two_arms.launch with goal_timeout 10 s, namespace /two_arms).

Every scenario sends goals the DualCommander must refuse or handle specially, then checks: the submit_goal answer,
the goal's events (its final event's reason_code and reason, the attempts it was given), the counters, that the
commander carries on (a valid goal sent afterwards is reached) and that nothing collided (the safety monitor's
/two_arms/safety and the test's own full-cell check of every joint state).

The scenarios: malformed goals (NaN or infinite position, zero quaternion, a quaternion far from unit length, an
empty PoseStamped, an unknown frame_id or assign_to), a tool point inside the base box, inside the ground or below
z = 0 (all rejected as they arrive); frames tf resolves and near-unit quaternions (accepted); a goal inside where the
other arm rests while nothing moves (refused, then discarded at once); priorities 255 and 0; a goal waiting past goal_timeout (expired); a burst
of 10,000 goals in one second (status still at 10 Hz, every goal accounted for, memory bounded).

The scenario helpers (homing before each scenario, sending, waiting, the safety assertion) are test_two_arms', so both
tests judge the cell alike. A pose no arm can reach is test_two_arms' scenario 7a.
"""
import collections
import itertools
import math
import threading
import time
import xmlrpc.client

import numpy as np
import rosgraph
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Bool

from multi_arm_planner.msg import GoalPose
from test_two_arms import (A_L, A_R, CELL, FRUIT, H, LEFT_INTO_RIGHT_HOME, LEFT_SIDE, LONG_FROM, LONG_TO, NS,
                           CellTestCase, describe, now, pose_msg)

GOAL_TIMEOUT = 10.0  # bad_input.test's goal_timeout
BURST = 10000
COMMANDER_NODE = NS + "dual_commander"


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
        bad = [("NaN position", variant(x=math.nan), "left_arm", "malformed", "pose has a NaN or infinite value"),
               ("infinite position", variant(z=-math.inf), "left_arm", "malformed",
                "pose has a NaN or infinite value"),
               ("zero quaternion", variant(q=(0.0, 0.0, 0.0, 0.0)), "left_arm", "malformed",
                "pose orientation is a zero quaternion"),
               ("quaternion of norm 1.5", variant(q=(1.5 * o.x, 1.5 * o.y, 1.5 * o.z, 1.5 * o.w)), "left_arm",
                "malformed", "quaternion has norm 1.5, expected 1"),
               ("empty PoseStamped", PoseStamped(), "", "malformed", "pose orientation is a zero quaternion"),
               ("unknown frame", variant(frame="nowhere_link"), "left_arm", "unknown_frame",
                "unknown frame_id 'nowhere_link'"),
               ("unknown assign_to", variant(), "middle_arm", "unknown_arm", "unknown assign_to 'middle_arm'"),
               ("tool inside the base box", pose_at((0.0, 0.0, 0.012)), "", "placement",
                "lies inside the environment object 'base_box'"),
               ("tool inside the ground", pose_at((0.0, 0.6, -0.02)), "right_arm", "placement",
                "lies inside the environment object 'ground'"),
               ("tool below the ground", pose_at((0.0, 0.5, -0.05)), "left_arm", "placement",
                "is below the ground (z < -0.015)")]
        before = self.counters()
        for what, pose, assign_to, code, reason in bad:
            answer = self.client.send_msg(GoalPose(pose=pose, assign_to=assign_to))
            self.assertFalse(answer.accepted, f"{what}: accepted")
            self.assertEqual(answer.reason_code, code, f"{what}: {answer.reason}")
            self.assertIn(reason, answer.reason, what)
            out = self.wait_outcome(answer.goal_id, 3.0)
            self.assertEqual((out.event, out.reason_code, out.reason), ("rejected", code, answer.reason), what)
            self.assertEqual(out.goal.assign_to, assign_to, f"{what}: the event does not carry the goal as received")
            kinds = [e.event for e in self.client.events(answer.goal_id)]
            self.assertEqual(kinds, ["received", "rejected"], f"{what}: not rejected as it arrived")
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

    def test_3_goal_where_the_other_arm_rests_is_discarded_when_nothing_will_move(self):
        # A left-arm pose whose every IK solution collides with the right arm at home, where it rests (an arm at
        # home does not make way), and nothing in the cell moves: refused once, not rejected (the right arm could
        # move on), and discarded at once, as nothing in the cell will change what blocks it.
        before = self.counters()
        goal = self.send_q("left_arm", LEFT_INTO_RIGHT_HOME, priority=0)
        out = self.wait_outcome(goal, 30.0)
        self.assertEqual((out.event, out.reason_code), ("discarded", "goal_blocked"), describe(out))
        self.assertIn("collides with where right_arm will rest", out.reason)
        self.assertTrue(out.reason.endswith("nothing in the cell will change that"), out.reason)
        self.assertEqual(out.arm, "left_arm")
        attempts = self.refusals(goal)
        self.assertEqual([(e.reason_code, e.arm) for e in attempts], [("goal_blocked", "left_arm")],
                         [describe(e) for e in attempts])
        self.wait_for(lambda: self.counters()["discarded"] == before["discarded"] + 1, 2.0, "discarded + 1")
        after = self.counters()
        self.assertEqual(after["discarded"], before["discarded"] + 1)
        self.assertEqual(after["rejected"], before["rejected"])
        self.wait_reached(self.send_q("left_arm", A_L), 15.0, "(valid goal after the discarded one)")
        self.assert_no_collisions()

    def first_attempt(self, goal_id):
        """When the commander's first planning attempt of goal `goal_id` ended (planned or refused), or None."""
        stamps = [e.header.stamp.to_sec() for e in self.client.events(goal_id, ("planned", "refused"))]
        return min(stamps) if stamps else None

    def test_4_priorities_255_and_0_are_accepted_and_honoured(self):
        self.prepare_long_move()
        long_goal = self.start_long_move()
        self.fill_pipeline()
        low = self.send_q("left_arm", LEFT_SIDE["a"], priority=0)
        high = self.send_q("left_arm", LEFT_SIDE["b"], priority=255)
        self.wait_for(lambda: [g.priority for g in self.client.status().queue] == [255, 0], 2.0,
                      "the queue showing priorities [255, 0]")
        self.assertIsNone(self.client.outcome(long_goal), "the long move ended before the goals were queued")
        for p, g in ((255, high), (0, low)):
            self.wait_reached(g, 30.0, f"(priority {p})")
        # Honoured: the arm took the priority-255 goal first (a refused attempt may let the other overtake it later).
        self.assertLess(self.first_attempt(high), self.first_attempt(low), "the priority-0 goal was taken first")
        self.assert_no_collisions()

    def test_5_goal_waiting_past_goal_timeout_expires(self):
        # The left arm is kept busy (priority 5), three goals always waiting uncommitted: each is replaced once it
        # is committed, which with pipelining is while the arm still runs the one before. The moves are short (the
        # pose of LONG_TO is reached nearest by turning the wrist 0.28 rad), so a replacement sent only once the
        # arm had started a goal came late twice in four runs, and the priority-0 goal was taken. It must wait
        # behind them until it expires, never taken; none of them waits long.
        self.prepare_long_move()
        moves = [self.start_long_move()]  # to LONG_TO
        targets = itertools.cycle([LONG_FROM, LONG_TO])
        waiting = [self.send_q("left_arm", next(targets), priority=5) for _ in range(3)]
        before = self.counters()
        t_sent = now()
        victim = self.send_q("left_arm", LEFT_SIDE["a"], priority=0)
        while self.client.outcome(victim) is None and now() - t_sent < GOAL_TIMEOUT + 10.0:
            for goal in [g for g in waiting if self.client.committed(g)]:
                waiting.remove(goal)
                moves.append(goal)
                waiting.append(self.send_q("left_arm", next(targets), priority=5))
            time.sleep(0.01)
        out = self.wait_outcome(victim, 3.0)
        waited = out.header.stamp.to_sec() - t_sent
        self.assertEqual((out.event, out.reason_code), ("expired", "timeout"), describe(out))
        self.assertEqual(out.reason, f"waited more than {GOAL_TIMEOUT:g} s in the queue")
        self.assertGreater(waited, GOAL_TIMEOUT - 0.5)
        self.assertLess(waited, GOAL_TIMEOUT + 3.0)
        self.assertEqual([e.event for e in self.client.events(victim)], ["received", "queued", "expired"],
                         "the expired goal was dispatched")
        for goal in moves + waiting:
            self.wait_reached(goal, 15.0, "(a long move)")
        self.wait_idle()
        # The status comes at 10 Hz and on a topic of its own: the one showing the arm idle may predate the last
        # outcome's count (seen once in a fresh clone: 41 reached, then 42).
        reached = before["reached"] + len(moves) + len(waiting)
        self.client.wait_until(lambda: self.counters()["reached"] >= reached, 2.0)
        after = self.counters()
        self.assertEqual(after["expired"], before["expired"] + 1)
        self.assertEqual(after["reached"], reached)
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
        t0, t0_ros = time.time(), now()
        for chunk in range(10):  # 1000 goals every 0.1 s, on the goal_pose topic (as rostopic pub would)
            for msg in burst[chunk * 1000:(chunk + 1) * 1000]:
                self.client.publish(msg)
            time.sleep(max(0.0, t0 + 0.1 * (chunk + 1) - time.time()))
        sent_in = time.time() - t0
        self.wait_for(lambda: self.counters()["received"] == before["received"] + BURST, 60.0,
                      f"all {BURST} goals received")
        received_in = time.time() - t0
        self.clear_pub.publish(Bool(data=True))
        self.wait_for(lambda: not self.client.status().queue, 5.0, "the queue cleared")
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
        delta = outcomes()
        gaps = np.diff([m.header.stamp.to_sec() for m in self.client.status_history(t0_ros, now())])
        rospy.loginfo(f"burst: sent in {sent_in:.2f} s, all received after {received_in:.2f} s, all ended after "
                      f"{accounted_in:.2f} s, outcomes {delta}; status gaps max {gaps.max():.3f} s, mean "
                      f"{gaps.mean():.3f} s; commander RSS {rss_before:.1f} MiB before, "
                      f"peak {max(rss_samples):.1f} MiB")
        self.assertEqual(delta["received"], BURST)
        self.assertEqual(ended(), BURST, f"goals without an outcome (silently dropped?): {delta}")
        self.assertEqual(delta["discarded"], 0, delta)
        # At most 1000 waiting at once, and a slot frees only when the arm takes a goal or a waiting goal expires:
        # the rest was rejected. The waiting ones are cleared — or expired, when taking the burst in took longer
        # than goal_timeout (a loaded machine; checked below against each goal's own events).
        self.assertGreaterEqual(delta["rejected"], BURST - 1000 - delta["reached"] - delta["expired"], delta)
        self.assertLessEqual(delta["cleared"], 1000, delta)
        self.assertGreater(delta["cleared"] + delta["expired"], 900, delta)
        self.assertGreaterEqual(delta["reached"], 1, delta)
        self.assertLess(gaps.max(), 1.0, "the status stalled during the burst")
        self.assertLess(gaps.mean(), 0.2, "the status fell well below 10 Hz during the burst")
        self.assertLess(max(rss_samples) - rss_before, 100.0, "the commander's memory grew by more than 100 MiB")
        # Every goal of the burst has its events: received, and one final event, each rejection with its code.
        # The events are published by a thread of their own, behind the goals: give them the time to arrive.
        self.client.wait_until(lambda: len(self.client.received(t0_ros)) >= BURST, 60.0)
        ids = [e.goal_id for e in self.client.received(t0_ros)]
        self.assertEqual(len(ids), BURST, "received events of the burst")
        finals = self.client.wait_outcomes(ids, 10.0)
        self.assertEqual(len(finals), BURST, "goals of the burst without a final event")
        received_at = {e.goal_id: e.header.stamp.to_sec() for e in self.client.received(t0_ros)}
        waited = [e.header.stamp.to_sec() - received_at[i] for i, e in finals.items() if e.event == "expired"]
        self.assertFalse([w for w in waited if w <= GOAL_TIMEOUT], "goals expired before goal_timeout")
        codes = collections.Counter(e.reason_code for e in finals.values() if e.event == "rejected")
        self.assertEqual(codes["malformed"], BURST // 10, codes)  # every tenth had a NaN position
        self.assertEqual(codes["queue_full"], delta["rejected"] - BURST // 10, codes)
        self.assertEqual(collections.Counter(e.event for e in finals.values()),
                         {k: v for k, v in delta.items() if k != "received" and v}, "events and counters disagree")
        # And the commander carries on.
        self.wait_reached(self.send(FRUIT, ""), 20.0, "(valid goal after the burst)")
        self.assert_no_collisions()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "bad_input", TestBadInput)
