"""The paper's GroupCommander (II-A): one arm — its state, its current pose, its naive trajectory, and the
execution of a trajectory through its FollowJointTrajectory action, keeping the trajectory it executes (the
committed motion the other arms plan against).

Talks to control_msgs/FollowJointTrajectory when that package is importable (real UR controllers), else to this
package's action of the same fields (the simulated controllers)."""

import threading

import numpy as np
import rospy
from actionlib import ActionClient, CommState
from actionlib_msgs.msg import GoalStatus
from geometry_msgs.msg import PoseStamped

from .goal_input import quaternion_from_matrix
from .msg import GroupCommanderStatus

HOLD_TOLERANCE = 0.05  # rad: a measured state this close to the held point is that point, arriving late

try:  # the real controllers' action
    from control_msgs.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal
except ImportError:
    from .msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal


class GroupCommander:
    def __init__(self, cell, arm, action_name, log=None, state_timeout=1.0):
        self.cell = cell
        self.name = arm
        self.joint_names = cell.arm_joint_names(arm)
        self.log = log or (lambda level, text: None)
        self.state_timeout = state_timeout
        self.status = "unavailable"      # idle, waiting, moving, unavailable
        self.goals_list = []
        self._lock = threading.RLock()  # re-entrant: busy() and _finish() ask available() while holding it
        self._q = None
        self._q_stamp = 0.0
        self._trajectory = None          # the committed (and then executed) trajectory
        self._hold = None                # where the controller holds the arm after a motion that succeeded
        self._executing = False
        self._client = ActionClient(action_name, FollowJointTrajectoryAction)
        self._action_name = action_name

    # --- state -------------------------------------------------------------------------------------
    def on_joint_state(self, msg):
        """Feeds /joint_states; messages without this arm's joints are ignored."""
        index = {n: i for i, n in enumerate(msg.name)}
        if not all(n in index for n in self.joint_names):
            return
        with self._lock:
            self._q = np.array([msg.position[index[n]] for n in self.joint_names])
            self._q_stamp = rospy.get_time()
            if self.status == "unavailable" and self._client.wait_for_server(rospy.Duration(0.001)):
                self.status = "idle"

    def available(self):
        with self._lock:
            fresh = self._q is not None and rospy.get_time() - self._q_stamp < self.state_timeout
        return fresh and self._client.wait_for_server(rospy.Duration(0.001))

    def busy(self):
        with self._lock:
            return self._executing or not self.available()

    def joints(self):
        """Where the arm is. After a successful motion the controller holds its last point exactly; the latest
        joint state may be a few milliseconds older than that (still arriving), so the held point is the truth
        unless the measured state has left it."""
        with self._lock:
            if self._q is None:
                raise RuntimeError(f"{self.name}: no joint state received yet")
            if self._hold is not None and float(np.abs(self._q - self._hold).max()) < HOLD_TOLERANCE:
                return self._hold.copy()
            return self._q.copy()

    def overdue(self, tolerance=0.05):
        """True while the arm is still executing after its trajectory should have ended (it started late or runs
        slow): until the controller reports, nobody knows where along its path it is."""
        with self._lock:
            return self._executing and self._trajectory is not None and \
                rospy.get_time() > self._trajectory.end_time + tolerance

    def motion(self):
        """What the other arms must plan against: the committed trajectory until it ends, then where the arm is."""
        with self._lock:
            if self._trajectory is not None and self._trajectory.end_time > rospy.get_time():
                return self._trajectory
            return self._q.copy() if self._q is not None else self.cell.home[self.cell.arm_slice(self.name)].copy()

    def current_pose(self):
        pose = PoseStamped()
        pose.header.frame_id = self.cell.config.get("frame", "world")
        pose.header.stamp = rospy.Time.now()
        try:
            t = self.cell.fk(self.name, self.joints())
        except RuntimeError:
            return pose
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = t[:3, 3]
        o = pose.pose.orientation
        o.x, o.y, o.z, o.w = quaternion_from_matrix(t[:3, :3])
        return pose

    # --- execution ---------------------------------------------------------------------------------
    def commit(self, trajectory):
        with self._lock:
            self._hold = None
            self._trajectory = trajectory
            self._executing = True
            self.status = "waiting"

    def execute(self, trajectory):
        """Sends the committed trajectory (header.stamp = its absolute start) and blocks until the controller is
        done: (True, '') when it reached the end, else (False, why). A failed motion's committed trajectory is
        truncated to where the arm really is, so nobody plans against a motion that will not happen."""
        done = threading.Event()
        goal = FollowJointTrajectoryGoal()
        goal.trajectory = trajectory.to_msg()

        def transition(handle):
            if handle.get_comm_state() == CommState.DONE:
                done.set()
            elif handle.get_goal_status() == GoalStatus.ACTIVE and rospy.get_time() >= trajectory.start_time:
                with self._lock:
                    self.status = "moving"

        handle = self._client.send_goal(goal, transition_cb=transition)
        deadline = max(trajectory.end_time - rospy.get_time(), 0.0) + 5.0
        if not done.wait(timeout=deadline):
            handle.cancel()
            return self._finish(False, f"no result from {self._action_name} within {deadline:.1f} s")
        result, status = handle.get_result(), handle.get_goal_status()
        if status == GoalStatus.SUCCEEDED and (result is None or result.error_code == 0):
            return self._finish(True, "")
        text = handle.get_goal_status_text()
        if result is not None:
            text = f"error {result.error_code}: {result.error_string or text}"
        return self._finish(False, text or f"goal ended in state {status}")

    def _finish(self, ok, reason):
        with self._lock:
            if not ok and self._q is not None:
                self._trajectory = None  # the arm stays where it is: plan against that
            if ok and self._trajectory is not None:
                self._hold = np.array(self._trajectory.positions[-1], dtype=float)
            self._executing = False
            self.status = "idle" if self.available() else "unavailable"
        return ok, reason

    def status_msg(self, current_goal=""):
        msg = GroupCommanderStatus()
        msg.arm = self.name
        msg.status = self.status
        msg.is_moving = self.status == "moving"
        msg.goals_list = list(self.goals_list[-50:])
        msg.current_pose = self.current_pose()
        with self._lock:
            msg.joint_positions = list(self._q) if self._q is not None else []
        msg.current_goal = current_goal
        return msg
