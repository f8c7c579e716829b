"""The DualCommander node (paper IV-A/B): the Commander behind ROS topics.

Subscribes ~goal_pose (GoalPose) and ~clear_queue (std_msgs/Bool), serves ~submit_goal (SubmitGoal: the same as
~goal_pose, answering the goal's id), publishes ~status (DualCommanderStatus) at 10 Hz and ~events (GoalEvent) as
things happen; one GroupCommander per arm of the cell; every received goal ends in exactly one outcome (reached,
rejected, discarded, cleared, expired), visible in the events, the counters, the log and the status.

Goals are validated as they arrive (goal_input.pose_from_goal: values, quaternion, frame through tf, assign_to, a
tool point inside an obstacle or below the ground) and rejected at once with the reason; a full queue rejects too.
The callback does only that, so a burst of thousands of goals is taken in without loss: the subscriber keeps every
message (queue_size=None; with a limit rospy silently keeps only the newest queue_size messages of each socket
read), and the rejections of a flood are summarised in the log (goal_input.RejectionLog) while the counters stay
exact."""

import os
import queue
import threading

import rospy
import tf2_ros
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from .commander import Commander
from .environment_mirror import EnvironmentMirror, apply_environment
from . import goal_events as ev
from .goal_input import RejectionLog, matrix_from_transform, pose_from_goal
from .goal_queue import GoalQueue
from .group_commander import GroupCommander
from .latency import Latency
from .module_log import ModuleLog
from .msg import DualCommanderStatus, GoalEvent, GoalPose
from .planner import Planner, ReworkTimeEstimator
from .rework_client import ServiceReworker
from .srv import SubmitGoal, SubmitGoalResponse

GOALS_LIST_KEPT = 50  # entries of each arm's goals_list kept (the status shows them all)
# Events waiting to be sent to a slow subscriber before rospy drops the oldest: a burst of 10,000 goals makes two
# each (received, rejected).
EVENT_QUEUE = 50000


class DualCommander:
    def __init__(self, cell, planner="birrt", budget=1.0, retries=5, capacity=1000, goal_timeout=0.0,
                 estimate_scale=2.0, log_dir=None, rework="in_process", make_way=True, time_margin=None,
                 sampler="uniform", controllers=None, speed_scaling_topics=None):
        """`time_margin` (s; None: the configuration's collision.time_margin) is the timing error every plan is
        certified against, and how far behind its plan an arm may fall before the others are protected.
        `controllers` {arm: controller namespace} (default `<arm>_controller`; e.g. ur_robot_driver's
        `scaled_pos_joint_traj_controller`): the FollowJointTrajectory action is `<namespace>/follow_joint_trajectory`.
        `speed_scaling_topics` {arm: topic} (default `<namespace>/speed_scaling_factor`): the controller's speed
        scaling (std_msgs/Float64), which re-times the arm's committed motion at once."""
        self.cell = cell
        if time_margin is not None:
            cell.time_margin = float(time_margin)
        self.frame = cell.config.get("frame", "world")
        self.goal_timeout = float(goal_timeout)
        log_dir = log_dir or os.path.join(os.environ.get("ROS_HOME", os.path.expanduser("~/.ros")), "multi_arm_planner")
        self.log = ModuleLog(log_dir)
        self._log = self.log.for_module("dual_commander")
        self.counters = dict.fromkeys(("received",) + ev.OUTCOMES, 0)
        self._counters_lock = threading.Lock()  # goals end in the subscriber's thread and in every arm's worker
        # Where no tool may be (inside an object, below the ground): asked of a collision scene of its own (the goal
        # callback runs beside the planning threads; a Cell is not thread safe), replaced when the environment is.
        self._placement = cell.copy().placement_error
        self._tf = tf2_ros.Buffer()
        self._tf_listener = tf2_ros.TransformListener(self._tf)
        self._rejections = RejectionLog(self._log, rospy.get_time)
        # Measured, shared by every arm: how long a goal takes to reach a controller, and a result to come back.
        delivery, result_delay = Latency(initial=0.05), Latency(initial=0.05)
        controllers = {arm: f"{arm}_controller" for arm in cell.arms} | dict(controllers or {})
        scaling = {arm: f"{controllers[arm]}/speed_scaling_factor" for arm in cell.arms} | \
            dict(speed_scaling_topics or {})
        unknown = sorted((set(controllers) | set(scaling)) - set(cell.arms))
        if unknown:
            raise ValueError(f"controllers / speed_scaling_topics name arms the cell does not have: {unknown}")
        self.groups = [GroupCommander(cell, arm, f"{controllers[arm]}/follow_joint_trajectory",
                                      self.log.for_module(f"group_commander.{arm}"), delivery=delivery,
                                      result_delay=result_delay, speed_scaling_topic=scaling[arm])
                       for arm in cell.arms]
        if rework not in ("in_process", "service"):
            raise ValueError(f"rework must be in_process or service, got {rework!r}")
        reworker = ServiceReworker(cell) if rework == "service" else None
        self.planner = Planner(cell, planner, budget, ReworkTimeEstimator(scale=estimate_scale), clock=rospy.get_time,
                               reworker=reworker, sampler=sampler, start_lead=delivery.bound)
        self._events = rospy.Publisher("~events", GoalEvent, queue_size=EVENT_QUEUE)
        self._event_queue = queue.SimpleQueue()
        threading.Thread(target=self._publish_events, name="dual_commander-events", daemon=True).start()
        self.commander = Commander(cell, self.groups, self.planner, GoalQueue(retries, capacity), rospy.get_time,
                                   log=self.log.for_module("commander"), on_event=self._on_event, make_way=make_way,
                                   delivery=delivery, result_delay=result_delay)
        self._joint_states = rospy.Subscriber("joint_states", JointState, self._on_joint_state, queue_size=50)
        self._status = rospy.Publisher("~status", DualCommanderStatus, queue_size=10)
        self._goals = rospy.Subscriber("~goal_pose", GoalPose, self._on_goal, queue_size=None)
        self._submit = rospy.Service("~submit_goal", SubmitGoal, self._on_submit)
        self._clear = rospy.Subscriber("~clear_queue", Bool, self._on_clear, queue_size=10)
        self._timer = rospy.Timer(rospy.Duration(0.1), self._publish_status)
        self._environment = EnvironmentMirror(self._on_environment, self.log.for_module("environment"))
        self._log("info", f"ready: arms {', '.join(cell.arms)}, planner {planner}, time margin {cell.time_margin:g} s, "
                         f"log file {self.log.path}")

    def start(self):
        self.commander.start()

    def stop(self):
        self.commander.stop()
        self._event_queue.put(None)

    def _on_environment(self, objects, version, attached):
        """A new environment from state_validity_server: plans from now on use a fresh cell holding it (plans under
        way keep theirs), and a plan made against the old one is re-checked before it is committed."""
        cell, placement = self.cell.copy(), self.cell.copy()
        apply_environment(cell, objects, attached)
        apply_environment(placement, objects, attached)
        self.commander.environment_changed(cell)
        self._placement = placement.placement_error

    def _on_joint_state(self, msg):
        for g in self.groups:
            g.on_joint_state_msg(msg)

    def _on_goal(self, msg):
        """A goal from ~goal_pose or ~submit_goal: checked, then queued or rejected with the reason; the Goal."""
        with self._counters_lock:
            self.counters["received"] += 1
        pose, code, reason = pose_from_goal(msg, self.frame, self.cell.arms, self._resolve_frame, self._placement)
        goal = self.commander.submit(pose, msg.assign_to, msg.priority, message=msg,
                                     rejection=None if pose is not None else (code, reason))
        if goal.outcome == ev.REJECTED:
            self._rejections.rejected(goal)
        return goal

    def _on_submit(self, req):
        goal = self._on_goal(req.goal)
        rejected = goal.outcome == ev.REJECTED
        return SubmitGoalResponse(goal_id=goal.id, accepted=not rejected,
                                  reason_code=goal.reason_code if rejected else "", reason=goal.reason if rejected else "")

    def _resolve_frame(self, frame):
        """cell_T_frame from tf (its latest transform), or None when tf cannot resolve the frame."""
        try:
            return matrix_from_transform(self._tf.lookup_transform(self.frame, frame, rospy.Time(0)).transform)
        except tf2_ros.TransformException:
            return None

    def _on_event(self, event):
        """A GoalEvent from the commander: an outcome is counted and listed in the goals_list at once; the message
        is made and published by the event thread, in order, so a burst of goals is not slowed by it."""
        if event.final and event.goal is not None:
            self._outcome(event.goal)
        # The trajectory as committed now (its start may be moved later, announced by later events).
        self._event_queue.put((event, event.trajectory.to_msg() if event.trajectory is not None else None))

    def _publish_events(self):
        while True:
            item = self._event_queue.get()
            if item is None:
                return
            event, trajectory = item
            try:
                self._events.publish(self._event_msg(event, trajectory))
            except Exception as e:  # a bad event must not end the stream of the others
                self._log("error", f"cannot publish a {event.event} event of goal {event.goal_id}: {e!r}")

    @staticmethod
    def _event_msg(event, trajectory):
        msg = GoalEvent(goal_id=event.goal_id, event=event.event, arm=event.arm, attempt=event.attempt,
                        priority=event.priority, reason_code=event.reason_code, reason=event.reason,
                        planning_time=event.planning_time, estimate=event.estimate, reworks=event.reworks,
                        reworked_start=[a for a, _ in event.reworked], reworked_end=[b for _, b in event.reworked])
        msg.header.stamp = rospy.Time.from_sec(event.stamp)
        received = getattr(event.goal, "msg", None)
        if received is not None:
            msg.goal = received
        if event.start_time:
            msg.start_time, msg.end_time = rospy.Time.from_sec(event.start_time), rospy.Time.from_sec(event.end_time)
        if trajectory is not None:
            msg.trajectory = trajectory
        return msg

    def _on_clear(self, msg):
        if msg.data:
            self.commander.clear()

    def _outcome(self, goal):
        """Counts the outcome and shows it in the goals_list of the arm that worked on the goal; a goal rejected
        before any arm took it shows in its assigned arm's list, or in every arm's when it was for any arm."""
        entry = f"{goal.id}: {goal.outcome}" + (f" ({goal.reason})" if goal.reason else "")
        if goal.arm:
            names = [goal.arm]
        elif goal.assign_to in self.cell.arms:
            names = [goal.assign_to]
        else:
            names = self.cell.arms
        with self._counters_lock:
            self.counters[goal.outcome] = self.counters.get(goal.outcome, 0) + 1
            for g in self.groups:
                if g.name in names:
                    g.goals_list.append(entry)
                    del g.goals_list[:-GOALS_LIST_KEPT]

    @staticmethod
    def _queued(goal):
        """The goal as it waits now: its pose as received, its priority as retries have lowered it."""
        received = getattr(goal, "msg", None)
        return GoalPose(pose=received.pose if received else None, assign_to=goal.assign_to, priority=goal.priority)

    def _publish_status(self, _event=None):
        self.commander.expire(self.goal_timeout)
        self._rejections.flush()
        msg = DualCommanderStatus()
        msg.header.stamp = rospy.Time.now()
        for g in self.groups:
            current = self.commander.working_on(g.name)
            s = g.status_msg(current.describe() if current else "")
            msg.arms.append(s)
            if g.name == "left_arm":
                msg.left_arm = s
            elif g.name == "right_arm":
                msg.right_arm = s
        msg.queue = [self._queued(goal) for goal in self.commander.queue.snapshot()]
        with self._counters_lock:
            counters = dict(self.counters)
        for key, value in counters.items():
            setattr(msg, key, value)
        msg.reworks = self.commander.reworks
        self._status.publish(msg)
