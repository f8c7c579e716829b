#!/usr/bin/python3
"""Faults and late arms (issue 6), on the cell of faults.test.

* A late arm: the left controller runs at speed scaling 0.5 and starts 300 ms late, in the collision-during-
  execution scenario (left to L_FRONT, right to C_CUT, whose path cuts the left's): the commander sees the left arm
  fall behind its plan, protects the right arm's motion, and both goals are reached without a collision.
* A controller killed mid-motion: the commander notices (no joint states), marks the arm unavailable, keeps the
  other arm working, and takes the arm back (its goal reached) once a controller runs again.
* The commander restarted while an arm moves: the new one shows the arm unavailable and waits for the motion it
  did not send to end before it plans the other arm against it.
* state_validity_server and rework_server restarted: the commander keeps checking in-process meanwhile, and the
  restarted server takes up the edited environment.
* The commander's motion preempted by another client's goal: it ends where the arm stopped, the arm is waited for
  while the other motion runs, and the goal is reached afterwards.
* The left controller's speed scaling drops mid-motion (UR's slider): the controller reports it on
  speed_scaling_factor and the commander re-times the motion at once (a `late` event, reason code speed_scaling).
"""
import os
import signal
import subprocess
import time

import actionlib
import numpy as np
import rosnode
import rospy
import rostest
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import Point, Pose, Quaternion
from trajectory_msgs.msg import JointTrajectoryPoint

from multi_arm_planner.msg import (AttachedObject, Environment, EnvironmentObject, FollowJointTrajectoryAction,
                                   FollowJointTrajectoryGoal)
from multi_arm_planner.srv import AttachObject, CheckStateValidity, EditEnvironment

from test_two_arms import A_R, C_CUT, CELL, H, L_FRONT, LONG_FROM, LONG_TO, NS, CellTestCase, arm_status, describe

LEFT_SIM = NS + "left_arm_controller_sim"


def set_lateness(speed_scaling, start_latency):
    rospy.set_param(LEFT_SIM + "/speed_scaling", float(speed_scaling))
    rospy.set_param(LEFT_SIM + "/start_latency", float(start_latency))


def rosrun(*args):
    """`rosrun multi_arm_planner *args` in a process group of its own (rosrun runs the node as its child: ending
    rosrun alone left the node running after the test, seen with a simulated controller)."""
    return subprocess.Popen(["rosrun", "multi_arm_planner", *args], start_new_session=True)


def stop(process, timeout=10.0):
    """Ends a `rosrun` process group: SIGINT, as roslaunch does, and SIGKILL what is left after `timeout`."""
    for sig in (signal.SIGINT, signal.SIGKILL):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                os.killpg(process.pid, 0)
            except ProcessLookupError:
                process.wait()
                return
            time.sleep(0.1)
    process.wait()


class TestFaults(CellTestCase):
    client_name = "test_faults_client"
    processes = []  # controllers and commanders this test started: they outlive their scenario

    @classmethod
    def tearDownClass(cls):
        for p in cls.processes:
            stop(p)

    def tearDown(self):
        set_lateness(1.0, 0.0)

    def left_status(self):
        return arm_status(self.client.status(), "left_arm").status

    def test_1_late_arm_in_the_collision_during_execution_scenario(self):
        set_lateness(0.5, 0.3)
        time.sleep(0.3)  # the controller's parameter cache sees the change
        t0 = now_()
        left = self.send_q("left_arm", L_FRONT)
        time.sleep(0.02)
        right = self.send_q("right_arm", C_CUT)
        reached = self.wait_reached(left, 40.0, "(the late left arm)")
        self.wait_reached(right, 40.0, "(the right arm, whose plan relied on the left's timing)")
        # The left arm really was late: it arrived well after its committed trajectory's end. (The commander re-times
        # a late arm's trajectory without a goal event unless it stops another arm; a stop must name the lateness.)
        late_by = reached.header.stamp.to_sec() - self.client.committed(left)[-1].end_time.to_sec()
        self.assertGreater(late_by, 0.3, "the left arm was not late: the scenario did not happen")
        stops = [e for e in self.client.events(kinds=("stopped",)) if e.header.stamp.to_sec() >= t0]
        for e in stops:  # for its lateness, or for its speed scaling, which its controller reports
            self.assertEqual(e.reason_code, "late_arm", describe(e))
            self.assertTrue("left_arm is" in e.reason and "behind its plan" in e.reason
                            or "left_arm runs at speed scaling 0.50" in e.reason, describe(e))
        rospy.loginfo(f"test_1: the left arm arrived {late_by:.2f} s after its plan's end; stops: "
                      f"{[describe(e) for e in stops]}")
        self.assert_no_collisions()

    def test_2_controller_killed_mid_motion(self):
        self.wait_reached(self.send_q("left_arm", LONG_FROM), 15.0, "(left to the long move's start)")
        self.wait_idle()
        set_lateness(0.3, 0.0)  # a slow long move, so it is surely under way when the controller dies
        time.sleep(0.3)
        goal = self.send_q("left_arm", LONG_TO)
        self.wait_busy("left_arm", goal)
        self.wait_for(lambda: np.abs(self.monitor.joints("left_arm") - LONG_FROM).max() > 0.2, 10.0,
                      "the left arm under way")
        rosnode.kill_nodes([LEFT_SIM])
        self.wait_for(lambda: self.left_status() == "unavailable", 10.0, "the left arm marked unavailable")
        self.wait_for(lambda: [e for e in self.refusals(goal, "execution_failed") if "controller lost" in e.reason],
                      5.0, f"goal {goal} failed: controller lost")
        stopped_at = self.monitor.joints("left_arm")
        # The other arm keeps working around where the dead arm was last seen.
        self.wait_reached(self.send_q("right_arm", A_R), 20.0, "(right arm while the left controller is dead)")
        self.assertIsNone(self.client.outcome(goal), "the dead arm's goal was given up, not kept for the arm")
        # A controller comes back where the arm stopped: the arm is taken back and its goal reached.
        set_lateness(1.0, 0.0)
        revived = rosrun("sim_controller", "__name:=left_arm_controller_sim", "__ns:=/two_arms", "_arm:=left_arm",
                         f"_initial_positions:={[float(v) for v in stopped_at]}")
        self.processes.append(revived)
        self.wait_reached(goal, 40.0, "(the dead arm's goal, once its controller is back)")
        self.assert_no_collisions()

    def test_3_commander_restarted_while_an_arm_moves(self):
        set_lateness(0.08, 0.0)  # the left motion (~16 s) outlasts the commander's restart (seconds under load)
        time.sleep(0.3)
        left = self.send_q("left_arm", L_FRONT)
        self.wait_busy("left_arm", left)
        self.wait_for(lambda: np.abs(self.monitor.joints("left_arm") - H).max() > 0.05, 10.0, "the left arm under way")
        killed = now_()
        rosnode.kill_nodes([NS + "dual_commander"])
        time.sleep(0.5)
        self.client.forget()  # the new commander numbers its goals from 1 again
        commander = rosrun("dual_commander", "__ns:=/two_arms")
        self.processes.append(commander)
        self.wait_for(lambda: self.client.status() is not None, 60.0, "the restarted commander")
        rospy.wait_for_service(NS + "dual_commander/submit_goal", timeout=30.0)
        # The right goal whose straight path cuts the left's: the new commander must not plan it against the left
        # arm's current position while the left arm still moves.
        right = self.send_q("right_arm", C_CUT)
        out = self.wait_reached(right, 60.0, "(the right arm, after the restart)")
        # The new commander saw the motion it did not send: it showed the left arm unavailable while it ran.
        self.assertIn("unavailable", [arm_status(m, "left_arm").status for m in self.client.status_history(killed)],
                      "the new commander did not see the running motion")
        # The right arm moved only once the left motion it did not know had ended.
        left_end = max(t for t, q in self.monitor.between("left_arm", killed, now_())
                       if np.abs(q - L_FRONT).max() > 1e-3)
        right_states = self.monitor.between("right_arm", killed, now_())
        right_moves = [t for (t, q), (_, q0) in zip(right_states[1:], right_states) if np.abs(q - q0).max() > 1e-6]
        self.assertTrue(right_moves and min(right_moves) >= left_end - 0.05,
                        f"the right arm moved at {min(right_moves) if right_moves else None} while the left arm still "
                        f"moved until {left_end}; {describe(out)}")
        set_lateness(1.0, 0.0)
        self.assert_no_collisions()


    def test_4_servers_restarted(self):
        post = EnvironmentObject(name="post", type="box", dimensions=[0.1, 0.1, 1.0],
                                 pose=Pose(position=Point(0.0, -1.5, 0.5), orientation=Quaternion(0, 0, 0, 1)))
        edit = rospy.ServiceProxy(NS + "edit_environment", EditEnvironment)
        self.assertTrue(edit(operation="add", object=post).success)
        fruit = AttachedObject(link="right_tool0", object=EnvironmentObject(
            name="fruit", type="sphere", dimensions=[0.03], pose=Pose(position=Point(0.0, 0.0, 0.05),
                                                                      orientation=Quaternion(0, 0, 0, 1))))
        attach = rospy.ServiceProxy(NS + "attach_object", AttachObject)
        self.assertTrue(attach(operation="attach", object=fruit).success)
        rosnode.kill_nodes([NS + "state_validity_server", NS + "rework_server"])
        time.sleep(1.0)
        # While the servers are down the commander goes on checking in-process: nothing goes unchecked.
        self.wait_reached(self.send_q("right_arm", A_R), 20.0, "(with the servers down)")
        for node in ("state_validity_server", "rework_server"):
            self.processes.append(rosrun(node, f"__name:={node}", "__ns:=/two_arms"))
        rospy.wait_for_service(NS + "check_state_validity", timeout=30.0)
        rospy.wait_for_service(NS + "rework", timeout=30.0)
        # The restarted server took up the edited environment, and says so on its latched topic.
        environment = rospy.wait_for_message(NS + "environment", Environment, timeout=10.0)
        self.assertIn("post", [o.name for o in environment.objects])
        self.assertEqual([a.object.name for a in environment.attached], ["fruit"])  # the arm still carries it
        self.assertTrue(attach(operation="detach", object=fruit).success)
        check = rospy.ServiceProxy(NS + "check_state_validity", CheckStateValidity)
        answer = check(joint_names=list(CELL.joint_names), positions=list(CELL.home))
        self.assertTrue(answer.valid and answer.error == "", answer)
        self.assertTrue(edit(operation="remove", object=EnvironmentObject(name="post")).success)
        self.assert_no_collisions()


    def test_5_motion_preempted_by_another_client(self):
        # Someone else's goal preempts the commander's on the left controller (as a teach pendant or another
        # program would): the commander's motion ends where the arm stopped, nobody plans against the rest of it,
        # the arm is waited for while the other motion runs, and the goal is then taken up again and reached.
        self.wait_reached(self.send_q("left_arm", LONG_FROM), 15.0, "(left to the long move's start)")
        self.wait_idle()
        set_lateness(0.3, 0.0)
        time.sleep(0.3)
        goal = self.send_q("left_arm", LONG_TO)
        self.wait_busy("left_arm", goal)
        self.wait_for(lambda: np.abs(self.monitor.joints("left_arm") - LONG_FROM).max() > 0.2, 10.0,
                      "the left arm under way")
        other = actionlib.SimpleActionClient(NS + "left_arm_controller/follow_joint_trajectory",
                                             FollowJointTrajectoryAction)
        self.assertTrue(other.wait_for_server(rospy.Duration(5.0)))
        here = self.monitor.joints("left_arm")
        hold = FollowJointTrajectoryGoal()
        hold.trajectory.joint_names = list(CELL.arm_joint_names("left_arm"))
        hold.trajectory.points = [JointTrajectoryPoint(positions=list(here), velocities=[0.0] * 6,
                                                       time_from_start=rospy.Duration(2.0))]
        sent = now_()
        other.send_goal(hold)
        self.wait_for(lambda: self.refusals(goal, "execution_failed"), 10.0,
                      "the commander's motion ending when it was preempted")
        self.wait_for(lambda: "unavailable" in [arm_status(m, "left_arm").status
                                                for m in self.client.status_history(sent)],
                      5.0, "the other client's motion noticed")
        set_lateness(1.0, 0.0)
        self.assertTrue(other.wait_for_result(rospy.Duration(15.0)))
        # The commander waited for it: had its retry been sent at once, it would have preempted the other motion.
        self.assertEqual(other.get_state(), GoalStatus.SUCCEEDED, "the other client's motion was preempted")
        self.wait_reached(goal, 40.0, "(the preempted goal, taken up again)")
        self.assert_no_collisions()

    def test_6_a_speed_scaling_change_re_times_the_motion_at_once(self):
        # The left controller's speed scaling drops to 0.5 mid-motion (UR's slider): it says so on
        # speed_scaling_factor, and the commander re-times the left motion then, not once the lag shows.
        self.wait_reached(self.send_q("left_arm", LONG_FROM), 15.0, "(left to the long move's start)")
        self.wait_idle()
        goal = self.send_q("left_arm", LONG_TO)
        committed = self.client.wait_committed(goal, 10.0)
        self.client.wait_event(goal, ("started",), 10.0)
        changed = now_()
        set_lateness(0.5, 0.0)
        try:
            # Re-timed for the scaling (its reason code; a lag would be `late`), as soon as the controller says so:
            # the parameter's way to it and the message's way back, not the time a lag takes to show.
            late = self.wait_for(lambda: [e for e in self.client.events(goal, ("late",))
                                          if e.reason_code == "speed_scaling"],
                                 5.0, "the re-timing for the new speed scaling")[0]
            self.assertLess(late.header.stamp.to_sec() - changed, 1.0, describe(late))
            self.assertIn("left_arm runs at speed scaling 0.50", late.reason)
            # The rest now takes twice as long: the re-timed end is later than the committed one by about the
            # rest's duration.
            rest = committed.end_time.to_sec() - late.header.stamp.to_sec()
            self.assertGreater(rest, 0.1, "the change came too late in the motion to tell")
            self.assertAlmostEqual(late.end_time.to_sec() - committed.end_time.to_sec(), rest, delta=0.25 * rest + 0.05)
            self.wait_reached(goal, 20.0, "(the slowed left arm)")
        finally:
            set_lateness(1.0, 0.0)
        self.assert_no_collisions()


def now_():
    return rospy.Time.now().to_sec()


if __name__ == "__main__":
    rostest.rosrun("multi_arm_planner", "faults", TestFaults)
