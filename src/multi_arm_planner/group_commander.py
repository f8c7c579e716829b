"""The paper's GroupCommander (II-A): one arm — its state, its current pose, its naive trajectory, and the
execution of a trajectory through its FollowJointTrajectory action, keeping the trajectory it executes (the
committed motion the other arms plan against).

Talks to control_msgs/FollowJointTrajectory when that package is importable (real UR controllers), else to this
package's action of the same fields (the simulated controllers)."""

import collections
import threading

import numpy as np
import rospy
from actionlib import ActionClient, CommState
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseStamped

from .goal_input import quaternion_from_matrix
from .msg import GroupCommanderStatus

HOLD_TOLERANCE = 0.05  # rad: a measured state this close to the held point is that point, arriving late
_RUNNING = (GoalStatus.PENDING, GoalStatus.ACTIVE, GoalStatus.PREEMPTING, GoalStatus.RECALLING)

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
        self._q_stamp = 0.0              # when the latest joint state arrived (freshness)
        self._q_time = 0.0               # when it was true: its header stamp (progress along a trajectory)
        self._trajectory = None          # the committed (and then executed) trajectory
        self._hold = None                # where the controller holds the arm after a motion that succeeded
        self._executing = False
        self._late = False               # the running motion fell behind its plan: its timing is not to be trusted
        self._handle = None              # the goal being executed, and why it was stopped (when it was)
        self._stop_reason = ""
        self._own_goals = collections.deque(maxlen=64)  # ids of the goals this commander sent
        self._foreign = []               # running goals someone else sent (e.g. a commander before a restart)
        self._client = ActionClient(action_name, FollowJointTrajectoryAction)
        self._action_name = action_name
        self._status_sub = rospy.Subscriber(action_name + "/status", GoalStatusArray, self._on_action_status,
                                            queue_size=5)

    # --- state -------------------------------------------------------------------------------------
    def on_joint_state(self, msg):
        """Feeds /joint_states; messages without this arm's joints are ignored."""
        index = {n: i for i, n in enumerate(msg.name)}
        if not all(n in index for n in self.joint_names):
            return
        with self._lock:
            self._q = np.array([msg.position[index[n]] for n in self.joint_names])
            self._q_stamp = rospy.get_time()
            # A loaded machine delivers joint states late; the stamp says when the arm was there.
            self._q_time = msg.header.stamp.to_sec() or self._q_stamp
            if self.status == "unavailable" and self._client.wait_for_server(rospy.Duration(0.001)):
                self.status = "idle"

    def _on_action_status(self, msg):
        running = [s.goal_id.id for s in msg.status_list if s.status in _RUNNING]
        with self._lock:
            foreign = [g for g in running if g not in self._own_goals]
            if foreign and not self._foreign:
                self.log("warn", f"{self.name}: its controller runs a motion this commander did not send; waiting "
                                 "for it to end")
            elif self._foreign and not foreign:
                self.log("info", f"{self.name}: the motion this commander did not send has ended")
            self._foreign = foreign

    def available(self):
        with self._lock:
            fresh = self._q is not None and rospy.get_time() - self._q_stamp < self.state_timeout
            foreign = bool(self._foreign)
        return fresh and not foreign and self._client.wait_for_server(rospy.Duration(0.001))

    def position_known(self):
        """False while nobody can say where along its path the arm will be: a motion this commander did not send
        runs (it restarted while the arm moved), the running motion fell behind its plan (re-timed: its timing
        is a guess), or the arm runs past its trajectory's end. An arm whose controller died counts as known: it
        stays where it was last seen."""
        with self._lock:
            return not self._foreign and not (self._executing and self._late) and not self.overdue()

    def measured(self):
        """(the latest measured joints, the clock time they were measured: the joint state's stamp), or (None, 0)."""
        with self._lock:
            return (None if self._q is None else self._q.copy()), self._q_time

    def executing_trajectory(self):
        """The committed trajectory while it is being executed, else None."""
        with self._lock:
            return self._trajectory if self._executing else None

    def retime(self, trajectory):
        """The arm is late: `trajectory` is its real progress from now on (what the others' commits are checked
        against); until this motion ends nobody plans against it anew."""
        with self._lock:
            if self._executing:
                self._trajectory = trajectory
                self._late = True

    def stop(self, reason):
        """Stops the running motion (cancel: the controller stops the arm); execute() returns (False, reason)."""
        with self._lock:
            if not self._executing or self._handle is None:
                return
            self._stop_reason = reason
            handle = self._handle
        self.log("warn", f"{self.name}: stopping: {reason}")
        handle.cancel()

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

    def execute(self, trajectory, on_sent=None):
        """Sends the committed trajectory (header.stamp = its absolute start) and blocks until the controller is
        done: (True, '') when it reached the end, else (False, why). A failed motion's committed trajectory is
        truncated to where the arm really is, so nobody plans against a motion that will not happen. `on_sent()`
        runs once the goal is on its way: anything else waits until then, as the goal must beat its start time."""
        done = threading.Event()
        goal = FollowJointTrajectoryGoal()
        goal.trajectory = trajectory.to_msg()

        def transition(handle):
            if handle.get_comm_state() == CommState.DONE:
                done.set()
            elif handle.get_goal_status() == GoalStatus.ACTIVE and rospy.get_time() >= trajectory.start_time:
                with self._lock:
                    self.status = "moving"

        # Not under the lock: actionlib calls transition() from its own threads. The goal's id is known before the
        # controller's first status message that lists it can arrive.
        handle = self._client.send_goal(goal, transition_cb=transition)
        with self._lock:
            self._own_goals.append(handle.comm_state_machine.action_goal.goal_id.id)
            self._handle, self._stop_reason = handle, ""
        if on_sent is not None:
            on_sent()
        while not done.wait(timeout=0.05):
            lost = self._controller_lost(trajectory)
            if lost:
                handle.cancel()
                return self._finish(False, lost)
        result, status = handle.get_result(), handle.get_goal_status()
        with self._lock:
            stopped = self._stop_reason
        if stopped:
            return self._finish(False, f"stopped: {stopped}")
        if status == GoalStatus.SUCCEEDED and (result is None or result.error_code == 0):
            return self._finish(True, "")
        text = handle.get_goal_status_text()
        if result is not None:
            text = f"error {result.error_code}: {result.error_string or text}"
        return self._finish(False, text or f"goal ended in state {status}")

    def _controller_lost(self, sent):
        """'' while the controller looks alive, else why not: joint states stopped, the action server went away,
        or no result long after the (possibly re-timed) trajectory's end."""
        now = rospy.get_time()
        with self._lock:
            silent = now - self._q_stamp
            end = (self._trajectory or sent).end_time
        if silent > self.state_timeout:
            return f"controller lost: no joint states for {silent:.1f} s"
        if not self._client.wait_for_server(rospy.Duration(0.001)):
            return f"controller lost: {self._action_name} went away"
        if now > end + 5.0:
            return f"no result from {self._action_name} {now - end:.1f} s after the trajectory's end"
        return ""

    def _finish(self, ok, reason):
        with self._lock:
            self._handle, self._late = None, False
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
        # Recomputed here: an idle arm whose joint states stopped is unavailable even if nothing else happened.
        msg.status = "unavailable" if self.status == "idle" and not self.available() else self.status
        msg.is_moving = self.status == "moving"
        msg.goals_list = list(self.goals_list[-50:])
        msg.current_pose = self.current_pose()
        with self._lock:
            msg.joint_positions = list(self._q) if self._q is not None else []
        msg.current_goal = current_goal
        return msg
