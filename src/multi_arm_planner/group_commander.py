"""The paper's GroupCommander (II-A): one arm, executing through its FollowJointTrajectory action. Its state is the
ROS-free `ArmTracker` it extends (joints, committed motions, status); this class only translates: joint states and
the action's status messages in, goals and cancels out, and the latencies it sees measured.

Talks to control_msgs/FollowJointTrajectory when that package is importable (real UR controllers), else to this
package's action of the same fields (the simulated controllers)."""

import collections
import threading

import rospy
from actionlib import ActionClient, CommState
from actionlib_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64

from .arm_tracker import ArmTracker
from .goal_input import quaternion_from_matrix
from .latency import Latency
from .msg import GroupCommanderStatus

_RUNNING = (GoalStatus.PENDING, GoalStatus.ACTIVE, GoalStatus.PREEMPTING, GoalStatus.RECALLING)
RESULT_TIMEOUT = 5.0  # s past the trajectory's end without a result before the controller counts as lost
# s a sent goal may go unlisted in the controller's status before it counts as lost (a goal published before the
# connection to the controller's goal subscriber is made never arrives; actionlib servers list goals at 5 Hz)
ACK_TIMEOUT = 2.0
STALE_CLOCK_WARNING = 3.0  # s: joint states stamped this far in the past are worth a warning (the arm is unavailable)
STATUS_WAIT = 1.0  # s to wait, after a goal ended without our asking, for the controller's status that follows it

try:  # the real controllers' action
    from control_msgs.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal
except ImportError:
    from .msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal


class GroupCommander(ArmTracker):
    def __init__(self, cell, arm, action_name, log=None, state_timeout=1.0, delivery=None, result_delay=None,
                 speed_scaling_topic=None):
        """`delivery` and `result_delay` (latency.Latency) receive what this arm measures: seconds from sending a
        goal until the controller's status lists it, and from a trajectory's end until its result arrives.
        `speed_scaling_topic` (std_msgs/Float64, as ur_robot_driver's speed_scaling_factor): the rate the
        controller runs trajectories at; unpublished, 1."""
        super().__init__(arm, cell.home[cell.arm_slice(arm)], rospy.get_time, state_timeout)
        self.cell = cell
        self.joint_names = cell.arm_joint_names(arm)
        self.log = log or (lambda level, text: None)
        self.goals_list = []
        self.delivery = delivery or Latency(initial=0.05)
        self.result_delay = result_delay or Latency(initial=0.05)
        self._own_goals = collections.deque(maxlen=64)  # ids of the goals this commander sent
        self._in_flight = {}  # goal id -> when it was sent, until the controller's status lists it
        self._goal_lock = threading.Lock()
        self._handle = None
        self._status_seen = threading.Condition()
        self._status_stamp = 0.0  # header.stamp of the latest action status processed
        self._client = ActionClient(action_name, FollowJointTrajectoryAction)
        self._action_name = action_name
        self._status_sub = rospy.Subscriber(action_name + "/status", GoalStatusArray, self._on_action_status,
                                            queue_size=5)
        self._scaling_sub = None if not speed_scaling_topic else rospy.Subscriber(
            speed_scaling_topic, Float64, lambda msg: self.on_speed_scaling(msg.data), queue_size=1)

    # --- inputs ------------------------------------------------------------------------------------------
    def on_joint_state_msg(self, msg):
        """Feeds /joint_states; messages without this arm's joints are ignored."""
        index = {n: i for i, n in enumerate(msg.name)}
        if not all(n in index for n in self.joint_names):
            return
        stamp = msg.header.stamp.to_sec()
        self.on_joint_state([msg.position[index[n]] for n in self.joint_names], stamp)
        behind = rospy.get_time() - stamp
        if stamp and behind > STALE_CLOCK_WARNING:  # the arm is unavailable while its states are this old
            rospy.logwarn_throttle(10.0, f"{self.name}: its joint states arrive stamped {behind:.1f} s in the past "
                                         "(held back by the link, or the controller host's clock is behind): the "
                                         "arm takes no goals")
        if not self.available() and not self.executing():
            self.on_server(self._client.wait_for_server(rospy.Duration(0.001)))

    def _on_action_status(self, msg):
        # Up only once every connection of the action is made: a status message alone does not mean the
        # controller hears our goals yet, and a goal published before that is lost.
        self.on_server(self._client.wait_for_server(rospy.Duration(0.001)))
        now = rospy.get_time()
        with self._goal_lock:
            own = set(self._own_goals)
            for s in msg.status_list:
                sent = self._in_flight.pop(s.goal_id.id, None)
                if sent is not None:
                    self.delivery.add(now - sent)
        change = self.on_foreign_goals(s.goal_id.id for s in msg.status_list
                                       if s.status in _RUNNING and s.goal_id.id not in own)
        if change == "began":
            self.log("warn", f"{self.name}: its controller runs a motion this commander did not send; waiting "
                             "for it to end")
        elif change == "ended":
            self.log("info", f"{self.name}: the motion this commander did not send has ended")
        with self._status_seen:
            self._status_stamp = max(self._status_stamp, msg.header.stamp.to_sec())
            self._status_seen.notify_all()

    def _await_status_after(self, stamp):
        """Waits (at most STATUS_WAIT) until a status message the controller published at or after `stamp` has
        been processed: the result and the status come by different connections, and a goal of another client
        that preempted ours is known only from the status."""
        with self._status_seen:
            self._status_seen.wait_for(lambda: self._status_stamp >= stamp, timeout=STATUS_WAIT)

    # --- execution ---------------------------------------------------------------------------------------
    def stop(self, reason, stopping=None):
        """Stops the head motion (cancel: the controller stops the arm, along `stopping` when it is moving: see
        ArmTracker.request_stop); execute() returns (False, reason). A motion not yet sent is stopped too: execute()
        then does not send it, or cancels it as soon as it is sent."""
        if not self.request_stop(reason, stopping):
            return
        self.log("warn", f"{self.name}: stopping: {reason}")
        with self._goal_lock:
            handle = self._handle
        if handle is not None:
            handle.cancel()

    def execute(self, trajectory, on_sent=None):
        """Sends `trajectory` (header.stamp = its absolute start) and blocks until the controller is done: (True,
        '') when it reached the end, else (False, why). `on_sent()` runs once the goal is on its way. The caller
        then ends the motion in the tracker (`finish`)."""
        if self.stop_reason():
            return False, f"stopped: {self.stop_reason()}"
        done = threading.Event()
        goal = FollowJointTrajectoryGoal()
        goal.trajectory = trajectory.to_msg()

        def transition(handle):
            if handle.get_comm_state() == CommState.DONE:
                done.set()

        # Not under the lock: actionlib calls transition() from its own threads. The goal's id is known before the
        # controller's first status message that lists it can arrive.
        with self._goal_lock:
            handle = self._client.send_goal(goal, transition_cb=transition)
            goal_id = handle.comm_state_machine.action_goal.goal_id.id
            self._own_goals.append(goal_id)
            self._in_flight[goal_id] = rospy.get_time()
            self._handle = handle
        if self.stop_reason():  # stop() ran while it was being sent (it saw no handle yet)
            handle.cancel()
        if on_sent is not None:
            on_sent()
        try:
            while not done.wait(timeout=0.05):
                lost = self._controller_lost(trajectory, goal_id)
                if lost:
                    handle.cancel()
                    return False, lost
            result, status = handle.get_result(), handle.get_goal_status()
            ended = handle.comm_state_machine.latest_result
            if status != GoalStatus.SUCCEEDED and not self.stop_reason() and ended is not None:
                # Not our doing (e.g. another client's goal preempted ours): the arm is not ours again until the
                # controller's status says what runs now.
                self._await_status_after(ended.header.stamp.to_sec())
        finally:
            with self._goal_lock:
                self._handle = None
                self._in_flight.pop(goal_id, None)
            if not self._client.wait_for_server(rospy.Duration(0.001)):
                self.on_server(False)
        stopped = self.stop_reason()
        if stopped:
            return False, f"stopped: {stopped}"
        if status == GoalStatus.SUCCEEDED and (result is None or result.error_code == 0):
            self.result_delay.add(rospy.get_time() - (self.executing_trajectory() or trajectory).end_time)
            return True, ""
        text = handle.get_goal_status_text()
        if result is not None:
            text = f"error {result.error_code}: {result.error_string or text}"
        return False, text or f"goal ended in state {status}"

    def _controller_lost(self, sent, goal_id):
        """'' while the controller looks alive, else why not: joint states stopped, the action server went away,
        the goal was never listed in its status, or no result long after the (possibly re-timed) trajectory's
        end."""
        silent = self.silent_for()
        if silent > self.state_timeout:
            return f"controller lost: no joint states for {silent:.1f} s"
        if not self._client.wait_for_server(rospy.Duration(0.001)):
            return f"controller lost: {self._action_name} went away"
        with self._goal_lock:
            sent_at = self._in_flight.get(goal_id)
        if sent_at is not None and rospy.get_time() - sent_at > ACK_TIMEOUT:
            return f"controller lost: {self._action_name} did not list the goal {ACK_TIMEOUT:.1f} s after it was sent"
        end = (self.executing_trajectory() or sent).end_time
        if rospy.get_time() > end + RESULT_TIMEOUT:
            return f"no result from {self._action_name} {rospy.get_time() - end:.1f} s after the trajectory's end"
        return ""

    # --- status ------------------------------------------------------------------------------------------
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

    def status_msg(self, current_goal=""):
        msg = GroupCommanderStatus()
        msg.arm = self.name
        msg.status = self.status()
        msg.is_moving = msg.status == "moving"
        msg.goals_list = list(self.goals_list[-50:])
        msg.current_pose = self.current_pose()
        q, _ = self.measured()
        msg.joint_positions = list(q) if q is not None else []
        msg.current_goal = current_goal
        return msg
