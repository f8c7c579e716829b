"""The independent safety monitor: a witness of the executed motion that knows nothing of the planner.

Three parts, each in its own module: `joint_state_aligner.JointStateAligner` (every arm's joint states interpolated
to one instant), `controller_model.ControllerModel` (what the controllers were told to do) and, here,
`SafetyMonitor`, the judge that counts collision events with the cell's one collision model (`Cell.check_contacts`,
`Cell.clearance`) over both, and `SafetyMonitorNode`, which wires it to ROS. `SafetyMonitor` is ROS-free: feed it
joint states and the trajectories the controllers were sent, each with an explicit time (seconds on the cell's
clock). The node's topics are relative to its namespace (`/two_arms` in the default cell):

* `joint_states` (sensor_msgs/JointState; each message may carry any subset of the cell's joints, e.g. one arm's):
  until every joint has been seen the monitor waits (and says so once). From then on every message is checked, at
  an aligned time (`JointStateAligner.next_aligned`: the arms publish separately, so the full-cell state is taken at
  the oldest latest stamp, each joint interpolated from its own messages), through `Cell.check_contacts` and
  `Cell.clearance`. A collision (contacts, or invalid while within the limits) is an event of type "joint-state":
  logged as an ERROR with the bodies, depth and time, counted, and remembered as `last_collision` ("body_a /
  body_b at t", the deepest contact). Events, not messages, are counted: a collision that persists over
  consecutive messages is one event until a collision-free state clears it. A state merely outside the joint
  limits is not a collision (a warning, once per episode).
* `<arm>_controller/follow_joint_trajectory/goal` (FollowJointTrajectoryActionGoal) for every arm of the cell: the
  trajectories being executed, read with `Trajectory.from_msg` (the one validator; header.stamp = the absolute
  start, 0 = when received) and joined to what the arm was doing as the controllers join them
  (`ControllerModel`: JTC's trajectory replacement, `Trajectory.followed_by`, the simulated controllers' own
  routine); `.../cancel` (actionlib_msgs/GoalID) ends the running goal; `.../status` reporting a goal REJECTED or
  RECALLED removes it as if it had never been sent.
* Every CHECK_PERIOD (50 ms) the full-cell state is sampled every `dense_step` s (on a fixed grid of multiples of
  dense_step, so successive windows neither overlap nor leave gaps) over the window since the previous check:
  arms on a trajectory at that instant at `Trajectory.sample(t)` (the system's one interpolation routine), the
  others at their latest joint state. Instants when no arm is on a trajectory are skipped (the joint-state checks
  cover resting arms). A collision there is an event of type "planned-motion" -- a witness of what the controllers
  were told to do, between the joint_states samples -- logged and counted the same way (same counter, its own
  debouncing), so one physical collision typically shows up once per type.
* `safety` (multi_arm_planner/SafetyStatus) at `~rate` Hz and after each event: the current minimum arm-arm and
  arm-environment distances of the latest joint state (+inf arm-arm with one arm; NaN while still waiting for
  every joint), the minimum arm-arm distance over every checked joint state, the events so far, last_collision,
  and how close in time the arms came (`time_margin_witness.TimeMarginWitness`: the least delay between one arm's
  body leaving a place and another's reaching it, now and over every joint state, +inf beyond 0.3 s) — how much
  of the planner's time margin was used.

Parameters (private): `~config` (the cell configuration, default the package's config/two_arms.yaml), `~dense_step`
(s, default 0.005), `~rate` (Hz, default 10).

Concurrency: `SafetyMonitor` (and the Cell it holds) is not thread safe; the node serialises every callback with
one lock (`SafetyMonitorNode._lock`), and publishes while holding it so status messages leave in order.
"""

import collections
import logging
import math

from .cell import load_for_node
from .controller_model import PRUNE_MARGIN, ControllerModel
from .environment_mirror import EnvironmentMirror, apply_environment
from .joint_state_aligner import JointStateAligner
from .time_margin_witness import TimeMarginWitness
from .trajectory import Trajectory

CHECK_PERIOD = 0.05  # s between dense checks of the planned motion (the node's timer)
MAX_WINDOW = 10.0  # s: a longer gap between dense checks (a stalled process) only checks its last MAX_WINDOW s
MAX_EVENTS = 1000  # events kept in SafetyMonitor.events (all are counted)
_REJECTED, _RECALLED = 5, 8  # actionlib_msgs/GoalStatus

Event = collections.namedtuple("Event", "number kind time body_a body_b depth contacts")
Event.__doc__ = ("One collision event: its number (1, 2, ...), kind ('joint-state' or 'planned-motion'), time (s), "
                 "the deepest contact's bodies and depth (m), and every contact as (body_a, body_b, depth).")
Status = collections.namedtuple(
    "Status", "min_arm_arm_distance min_arm_environment_distance min_arm_arm_distance_ever collisions last_collision "
              "last_collision_time min_time_margin min_time_margin_ever")
Status.__doc__ = "The fields of multi_arm_planner/SafetyStatus (without the header)."


class _Debounce:
    """Whether one kind of check is inside a collision episode (an event is counted when one begins)."""

    def __init__(self):
        self.colliding = False


class SafetyMonitor:
    """The judge over one Cell: joint states (`joint_states`, a JointStateAligner) and the controllers' goals
    (`controllers`, a ControllerModel) in, collision events and the SafetyStatus fields out. Not thread safe:
    serialise every call.

    `log` has `error`, `warning` and `info` methods taking one string (default: Python logging)."""

    def __init__(self, cell, dense_step=0.005, log=None):
        dense_step = _positive(dense_step, "dense_step")
        if dense_step > CHECK_PERIOD:
            raise ValueError(f"dense_step must be at most the check period {CHECK_PERIOD} s, got {dense_step!r}")
        self.cell = cell
        self.dense_step = dense_step
        self.log = log or logging.getLogger(__name__)
        self.joint_states = JointStateAligner(cell.joint_names)
        self.controllers = ControllerModel(cell)
        self.time_margins = TimeMarginWitness(cell)
        self._slices = {arm: cell.arm_slice(arm) for arm in cell.arms}
        self._said_waiting = False
        self._unknown_names = set()
        self._bad_messages = set()
        self._checked_until = None  # the dense grid is checked up to here
        self._joint_episode = _Debounce()
        self._planned_episode = _Debounce()
        self._outside_limits = False
        self.collisions = 0
        self.events = collections.deque(maxlen=MAX_EVENTS)  # the latest events
        self.min_arm_arm = math.nan
        self.min_arm_environment = math.nan
        self.min_arm_arm_ever = math.inf
        self.last_collision = ""
        self.last_collision_time = 0.0

    # --- state ----------------------------------------------------------------------------------------------
    @property
    def ready(self):
        """True once every joint of the cell has been seen."""
        return self.joint_states.ready

    def status(self):
        return Status(self.min_arm_arm, self.min_arm_environment, self.min_arm_arm_ever, self.collisions,
                      self.last_collision, self.last_collision_time, self.time_margins.latest,
                      self.time_margins.min_time_margin)

    def say_waiting(self):
        """Logs, once, that the monitor waits for joints it has not seen yet."""
        if not self.ready and not self._said_waiting:
            self._said_waiting = True
            self.log.info(f"safety_monitor: waiting for joint_states of every cell joint; missing "
                          f"{self.joint_states.missing_joints()}")

    # --- joint states ---------------------------------------------------------------------------------------
    def on_joint_state(self, names, positions, t):
        """One joint_states message at time t: stores its positions and, once every joint has been seen, checks the
        full-cell state at the next aligned instant. Returns the new Event, or None."""
        names = [str(n) for n in names]
        if len(names) != len(positions):
            self._warn_once("length", f"safety_monitor: ignoring a joint_states message with {len(names)} names "
                                      f"and {len(positions)} positions")
            return None
        values = [float(v) for v in positions]
        if not all(math.isfinite(v) for v in values):
            self._warn_once("finite", "safety_monitor: ignoring a joint_states message holding NaN or inf")
            return None
        unknown = [n for n in names if n not in self.joint_states.index and n not in self._unknown_names]
        if unknown:
            self._unknown_names.update(unknown)
            self.log.warning(f"safety_monitor: ignoring joints {unknown}, not joints of the cell")
        was_ready = self.ready
        t = float(t)
        self.joint_states.add(names, values, t)
        if not self.ready:
            self.say_waiting()
            return None
        if not was_ready:
            self.log.info(f"safety_monitor: every joint seen; monitoring {len(self.cell.joint_names)} joints")
            if self._checked_until is None:
                self._checked_until = t
        return self._check_joint_state(t)

    def _check_joint_state(self, t):
        t, q = self.joint_states.next_aligned(t)
        if q is None:
            return None
        result = self.cell.check_contacts(q)
        clearance = self.cell.clearance(q)
        self.min_arm_arm = float(clearance["arm_arm"])
        self.min_arm_environment = float(clearance["arm_environment"])
        self.min_arm_arm_ever = min(self.min_arm_arm_ever, self.min_arm_arm)
        if not result["within_limits"] and not result["contacts"]:
            if not self._outside_limits:
                self.log.warning(f"safety_monitor: the joint state at t = {t:.3f} is outside the joint limits")
            self._outside_limits = True
        else:
            self._outside_limits = False
        if result["valid"]:
            self.time_margins.add(t, q)
        return self._judge(self._joint_episode, "joint-state", t, result)

    # --- trajectories sent to the controllers --------------------------------------------------------------
    def on_goal(self, arm, trajectory, t, goal_id="", goal_stamp=0.0):
        """The controller of `arm` was sent `trajectory` (a Trajectory, start_time absolute) at time t.
        `goal_id`, `goal_stamp`: actionlib's GoalID, for cancel and status. Returns the trajectory the monitor
        will sample (ControllerModel.on_goal), or None when the goal cannot be executed (a warning says why)."""
        current = self.joint_states.latest()[self._slices[arm]] if arm in self._slices else None
        try:
            return self.controllers.on_goal(arm, trajectory, float(t), current, goal_id, goal_stamp)
        except ValueError as e:
            self.log.warning(f"safety_monitor: ignoring a goal for {arm}: {e}")
            return None

    def planned_state(self, t):
        """(full-cell state at time t, whether any arm is on a trajectory then)."""
        q = self.joint_states.latest()
        moving = False
        for arm, sl in self._slices.items():
            traj = self.controllers.trajectory(arm, t)
            if traj is not None:
                q[sl] = traj.sample(t)
                moving = True
        return q, moving

    def check_planned(self, t_end):
        """Checks the planned motion every dense_step s from the previous check to t_end (the first window starts
        when every joint has been seen). Returns the new Events."""
        if not self.ready:
            self.say_waiting()
            return []
        t_end = float(t_end)
        begin = self._checked_until
        if t_end < begin - MAX_WINDOW:  # the clock went backwards: start afresh
            begin = t_end
        if t_end - begin > MAX_WINDOW:
            self.log.warning(f"safety_monitor: {t_end - begin:.1f} s since the last dense check; checking only the "
                             f"last {MAX_WINDOW:.0f} s")
            begin = t_end - MAX_WINDOW
        events = []
        step = self.dense_step
        k = math.floor(begin / step) + 1
        while k * step <= t_end:
            t = k * step
            k += 1
            q, moving = self.planned_state(t)
            if not moving:
                continue
            if self.cell.check(q):
                self._planned_episode.colliding = False
                continue
            event = self._judge(self._planned_episode, "planned-motion", t, self.cell.check_contacts(q))
            if event is not None:
                events.append(event)
        self._checked_until = max(begin, t_end)
        self.controllers.prune(self._checked_until - PRUNE_MARGIN)
        return events

    # --- events ---------------------------------------------------------------------------------------------
    def _judge(self, episode, kind, t, result):
        contacts = [(str(c["body_a"]), str(c["body_b"]), float(c["depth"])) for c in result["contacts"]]
        colliding = bool(contacts) or (not result["valid"] and result["within_limits"])
        if not colliding:
            episode.colliding = False
            return None
        if episode.colliding:
            return None
        episode.colliding = True
        body_a, body_b, depth = max(contacts, key=lambda c: c[2]) if contacts else ("?", "?", math.nan)
        self.collisions += 1
        event = Event(self.collisions, kind, t, body_a, body_b, depth, contacts)
        self.events.append(event)
        self.last_collision = f"{body_a} / {body_b} at {t:.3f}"
        self.last_collision_time = float(t)
        what = ("in the trajectories sent to the controllers" if kind == "planned-motion"
                else "in the published joint states")
        others = "; ".join(f"{a} / {b} {d:.4f} m" for a, b, d in contacts) or "none reported"
        self.log.error(f"safety_monitor: COLLISION #{event.number} ({kind}, {what}) at t = {t:.3f}: {body_a} / "
                       f"{body_b}, depth {depth:.4f} m (contacts: {others})")
        return event

    def _warn_once(self, key, text):
        if key not in self._bad_messages:
            self._bad_messages.add(key)
            self.log.warning(text)


def _positive(value, label):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be a positive number, got {value!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{label} must be a positive number, got {value!r}")
    return value


def load_cell(config=None):
    """The Cell of a configuration file (default: the package's config/two_arms.yaml)."""
    return load_for_node("safety_monitor", config)


class _RospyLog:
    def __init__(self, rospy):
        self.error, self.warning, self.info = rospy.logerr, rospy.logwarn, rospy.loginfo


class SafetyMonitorNode:
    """The ROS face of one SafetyMonitor (call after rospy.init_node); topics relative to the node's namespace."""

    def __init__(self, cell, dense_step=0.005, rate=10.0):
        import threading

        import rospy
        from actionlib_msgs.msg import GoalID, GoalStatusArray
        from sensor_msgs.msg import JointState

        from multi_arm_planner.msg import FollowJointTrajectoryActionGoal, SafetyStatus

        self._rospy = rospy
        self._SafetyStatus = SafetyStatus
        self._frame = str(cell.config.get("frame", "")) if isinstance(cell.config, dict) else ""
        rate = _positive(rate, "~rate")
        self._lock = threading.Lock()
        self.monitor = SafetyMonitor(cell, dense_step, _RospyLog(rospy))
        rospy.loginfo("safety_monitor: watching %s on %s, dense step %.3f s, publishing %s at %.1f Hz", cell.arms,
                      rospy.resolve_name("joint_states"), self.monitor.dense_step, rospy.resolve_name("safety"), rate)
        self._publisher = rospy.Publisher("safety", SafetyStatus, queue_size=20)
        self._subscribers = [rospy.Subscriber("joint_states", JointState, self._on_joint_state, queue_size=1000)]
        for arm in cell.arms:
            action = f"{arm}_controller/follow_joint_trajectory/"
            self._subscribers += [
                rospy.Subscriber(action + "goal", FollowJointTrajectoryActionGoal, self._on_goal, arm, queue_size=50),
                rospy.Subscriber(action + "cancel", GoalID, self._on_cancel, arm, queue_size=50),
                rospy.Subscriber(action + "status", GoalStatusArray, self._on_status, arm, queue_size=10)]
        with self._lock:
            self.monitor.say_waiting()
        self._environment = EnvironmentMirror(self._on_environment, lambda level, text: getattr(
            rospy, {"error": "logerr", "info": "loginfo"}.get(level, "logwarn"))("safety_monitor: " + text))
        self._timers = [rospy.Timer(rospy.Duration.from_sec(CHECK_PERIOD), self._on_check),
                        rospy.Timer(rospy.Duration.from_sec(1.0 / rate), self._on_publish)]

    @classmethod
    def from_params(cls):
        """The node configured from ~config, ~dense_step and ~rate; SystemExit on a bad value."""
        import rospy

        cell = load_cell(rospy.get_param("~config", "") or None)
        try:
            return cls(cell, rospy.get_param("~dense_step", 0.005), rospy.get_param("~rate", 10.0))
        except ValueError as e:
            raise SystemExit(f"safety_monitor: {e}") from None

    def spin(self):
        self._rospy.spin()

    def _now(self):
        return self._rospy.Time.now().to_sec()

    def _on_environment(self, objects, version, attached):
        cell = self.monitor.cell.copy()  # tried on a copy: a bad message leaves the monitor's world as it was
        apply_environment(cell, objects, attached)
        with self._lock:  # the monitor judges with the same environment (and attached objects) as every caller
            self.monitor.cell = cell

    def _on_joint_state(self, msg):
        t = msg.header.stamp.to_sec() or self._now()
        with self._lock:
            if self.monitor.on_joint_state(msg.name, msg.position, t) is not None:
                self._publish()

    def _on_goal(self, msg, arm):
        t = self._now()
        with self._lock:
            try:
                trajectory = Trajectory.from_msg(msg.goal.trajectory)
            except ValueError as e:
                self._rospy.logwarn("safety_monitor: ignoring a malformed goal for %s: %s", arm, e)
                return
            if msg.goal.trajectory.header.stamp.is_zero():
                trajectory.start_time = t  # stamp 0: start when received
            self.monitor.on_goal(arm, trajectory, t, msg.goal_id.id, msg.goal_id.stamp.to_sec())

    def _on_cancel(self, msg, arm):
        t = self._now()
        with self._lock:
            self.monitor.controllers.on_cancel(arm, t, msg.id, msg.stamp.to_sec())

    def _on_status(self, msg, arm):
        with self._lock:
            for s in msg.status_list:
                if s.status in (_REJECTED, _RECALLED):
                    self.monitor.controllers.on_rejected(arm, s.goal_id.id)

    def _on_check(self, event):
        t = self._now()
        with self._lock:
            if self.monitor.check_planned(t):
                self._publish()

    def _on_publish(self, event):
        with self._lock:
            self._publish()

    def _publish(self):
        s = self.monitor.status()
        msg = self._SafetyStatus(min_arm_arm_distance=s.min_arm_arm_distance,
                                 min_arm_environment_distance=s.min_arm_environment_distance,
                                 min_arm_arm_distance_ever=s.min_arm_arm_distance_ever, collisions=s.collisions,
                                 last_collision=s.last_collision, last_collision_time=s.last_collision_time,
                                 min_time_margin=s.min_time_margin, min_time_margin_ever=s.min_time_margin_ever)
        msg.header.stamp = self._rospy.Time.now()
        msg.header.frame_id = self._frame
        self._publisher.publish(msg)
