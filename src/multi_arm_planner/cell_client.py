"""The one Python client of the running cell: what the demo, the test suite, the benchmarks and the rostests use
to drive it through its ROS interface (namespace /two_arms in the default cell).

Goals go in through `dual_commander/submit_goal` (the id comes back at once) or, as a user's `rostopic pub` does,
`dual_commander/goal_pose`; what happens to them comes back typed on `dual_commander/events` (GoalEvent); the
status, the safety monitor's verdict, the joint states and the environment are kept as they arrive. Subscriber
callbacks only store (under one lock); waiting happens in the caller's thread. Nothing here reads a log line or a
goals_list string.

The caller's node must be initialised (rospy.init_node) before a CellClient is made.

    client = CellClient.for_cell(Cell.load())
    client.wait_ready()
    goal_id = client.send(pose, assign_to="", priority=1)   # pose: 4x4 tool pose in the cell frame
    event = client.wait_outcome(goal_id)                    # its final GoalEvent: event.event == "reached", ...
"""

import collections
import threading
import time

import numpy as np

from . import goal_events as ev
from .goal_input import quaternion_from_matrix

JOINT_HISTORY = 200000  # joint states kept per arm (~25 min at 125 Hz)
STATUS_HISTORY = 6000   # status messages kept (10 min at 10 Hz)


class CellClient:
    def __init__(self, arm_joints, ns="/two_arms", frame="world"):
        """arm_joints: {arm: its joint names in order} (Cell.arm_joint_names); ns: the cell's namespace."""
        import rospy
        from sensor_msgs.msg import JointState

        from .msg import DualCommanderStatus, Environment, GoalEvent, GoalPose, SafetyStatus
        from .srv import SubmitGoal

        self._rospy, self._goal_type = rospy, GoalPose
        self.ns = ns.rstrip("/") + "/"
        self.frame = frame
        self.arm_joints = {arm: list(names) for arm, names in arm_joints.items()}
        self._lock = threading.Lock()
        self._status = None
        self._statuses = collections.deque(maxlen=STATUS_HISTORY)
        self._environment = None
        self._safety = (None, 0.0)  # (SafetyStatus, time.monotonic() received)
        self._events = []           # every GoalEvent, in order of arrival
        self._by_goal = collections.defaultdict(list)
        self._outcomes = {}         # goal id -> its final GoalEvent
        self._listeners = []
        self._joints = {arm: collections.deque(maxlen=JOINT_HISTORY) for arm in arm_joints}  # (stamp, q)
        self._sent = []             # ids of the goals this client sent
        self._submit_name = self.ns + "dual_commander/submit_goal"
        self._submit_type = SubmitGoal
        self._submit = rospy.ServiceProxy(self._submit_name, SubmitGoal, persistent=True)
        self._subs = [rospy.Subscriber(self.ns + "dual_commander/events", GoalEvent, self._on_event,
                                       queue_size=100000),
                      rospy.Subscriber(self.ns + "dual_commander/status", DualCommanderStatus, self._on_status,
                                       queue_size=50),
                      rospy.Subscriber(self.ns + "safety", SafetyStatus, self._on_safety, queue_size=20),
                      rospy.Subscriber(self.ns + "joint_states", JointState, self._on_joints, queue_size=2000),
                      rospy.Subscriber(self.ns + "environment", Environment, self._on_environment, queue_size=2)]
        self._goal_pub = rospy.Publisher(self.ns + "dual_commander/goal_pose", GoalPose, queue_size=20000)

    @classmethod
    def for_cell(cls, cell, ns="/two_arms"):
        return cls({arm: cell.arm_joint_names(arm) for arm in cell.arms}, ns, cell.config.get("frame", "world"))

    # -- callbacks
    def _on_event(self, msg):
        with self._lock:
            self._events.append(msg)
            self._by_goal[msg.goal_id].append(msg)
            if msg.event in ev.OUTCOMES and msg.goal_id and msg.goal_id not in self._outcomes:
                self._outcomes[msg.goal_id] = msg
            listeners = list(self._listeners)
        for listener in listeners:
            listener(msg)

    def _on_status(self, msg):
        with self._lock:
            self._status = msg
            self._statuses.append(msg)

    def _on_safety(self, msg):
        with self._lock:
            self._safety = (msg, time.monotonic())

    def _on_environment(self, msg):
        with self._lock:
            self._environment = msg

    def _on_joints(self, msg):
        names = list(msg.name)
        for arm, joints in self.arm_joints.items():
            if set(joints) <= set(names):
                index = {n: i for i, n in enumerate(names)}
                q = np.array([msg.position[index[n]] for n in joints])
                with self._lock:
                    self._joints[arm].append((msg.header.stamp.to_sec(), q))

    # -- waiting
    def wait_until(self, predicate, timeout):
        """predicate()'s first true value, polled until `timeout` s have passed (then its last value)."""
        deadline = time.monotonic() + timeout
        while not self._rospy.is_shutdown():
            value = predicate()
            if value or time.monotonic() > deadline:
                return value
            time.sleep(0.01)
        return None

    def missing(self):
        """What is not there yet for the cell to take goals: [] when it is ready."""
        with self._lock:
            status, safety = self._status, self._safety[0]
            heard = all(self._joints.values())
        what = []
        if status is None or not status.arms or any(a.status != "idle" for a in status.arms):
            what.append("the commander idle")
        if not heard:
            what.append("joint states of every arm")
        if safety is None:
            what.append("the safety monitor")
        if self._goal_pub.get_num_connections() == 0 or any(s.get_num_connections() == 0 for s in self._subs):
            what.append("topic connections")
        elif not self._commander_sends_events():
            what.append("the commander's connection to this client's events")
        return what

    def _commander_sends_events(self):
        """Whether the commander itself holds its end of the events connection to this node (its XML-RPC
        getBusInfo): this side counts the connection before that side may (an event published in between is lost
        to this client; seen once: a demo missed its first second of events)."""
        import xmlrpc.client

        import rosgraph

        me = self._rospy.get_name()
        try:
            uri = rosgraph.Master(me).lookupNode(self.ns + "dual_commander")
            code, _, connections = xmlrpc.client.ServerProxy(uri).getBusInfo(me)
        except (OSError, xmlrpc.client.Error, rosgraph.MasterException):
            return False
        return code == 1 and any(c[1] == me and c[2] == "o" and c[4] == self.ns + "dual_commander/events"
                                 for c in connections)

    def wait_ready(self, timeout=60.0):
        """Until the commander reports every arm idle, every arm's joints and the safety monitor have been heard, the
        submit service answers and the topic connections stand (the events one on the commander's side too).
        Returns '' or what is missing."""
        if not self.wait_until(lambda: not self.missing(), timeout):
            return "waited for " + ", ".join(self.missing())
        try:
            self._rospy.wait_for_service(self._submit_name, timeout=max(timeout, 1.0))
        except self._rospy.ROSException:
            return f"waited for the service {self._submit_name}"
        time.sleep(0.3)  # let the subscriber connections settle both ways
        return ""

    def wait_outcome(self, goal_id, timeout=30.0):
        """The goal's final GoalEvent (reached, rejected, discarded, cleared, expired), or None at the timeout."""
        return self.wait_until(lambda: self.outcome(goal_id), timeout)

    def wait_outcomes(self, goal_ids, timeout=60.0):
        """{goal id: final GoalEvent} once every goal has one (missing ones left out at the timeout)."""
        ids = list(goal_ids)
        self.wait_until(lambda: all(self.outcome(g) for g in ids), timeout)
        return {g: self.outcome(g) for g in ids if self.outcome(g)}

    def wait_event(self, goal_id, kinds, timeout=30.0):
        """The goal's first event of one of `kinds` (or its outcome, whichever comes first), or None."""
        kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)

        def seen():
            return next((e for e in self.events(goal_id) if e.event in kinds or e.event in ev.OUTCOMES), None)
        return self.wait_until(seen, timeout)

    def wait_committed(self, goal_id, timeout=30.0):
        """The goal's first `committed` event, or None if it ended (or timed out) without one."""
        event = self.wait_event(goal_id, (ev.COMMITTED,), timeout)
        return event if event is not None and event.event == ev.COMMITTED else None

    def wait_idle(self, timeout=60.0):
        """Until every goal this client sent has an outcome, the queue is empty and every arm is idle. True then."""
        def idle():
            s = self.status()
            return (s is not None and not s.queue and all(a.status == "idle" for a in s.arms)
                    and all(self.outcome(g) for g in self.sent()))
        return bool(self.wait_until(idle, timeout))

    def wait_safety_after(self, t, timeout=3.0):
        """The first SafetyStatus received after time.monotonic() t (its dense checks lag the motion a little)."""
        return self.wait_until(lambda: self.safety()[1] > t and self.safety()[0], timeout)

    # -- state
    def status(self):
        with self._lock:
            return self._status

    def status_history(self, t0=-np.inf, t1=np.inf):
        """The status messages stamped (header.stamp, ROS time) between t0 and t1, in order."""
        with self._lock:
            return [m for m in self._statuses if t0 <= m.header.stamp.to_sec() <= t1]

    def forget(self):
        """Forgets every event, outcome, id sent and status heard: a restarted commander numbers goals from 1
        again, and its ids must not meet the old one's outcomes."""
        with self._lock:
            self._events.clear()
            self._by_goal.clear()
            self._outcomes.clear()
            self._sent.clear()
            self._status = None
            self._statuses.clear()

    def counters(self):
        s = self.status()
        return {k: getattr(s, k) for k in ("received",) + ev.OUTCOMES + ("reworks",)}

    def environment(self):
        """The latest Environment message (every obstacle), or None."""
        with self._lock:
            return self._environment

    def safety(self):
        """(the latest SafetyStatus, time.monotonic() it arrived)."""
        with self._lock:
            return self._safety

    def events(self, goal_id=None, kinds=None):
        """Every GoalEvent so far (of one goal, of some kinds), in order."""
        with self._lock:
            events = list(self._events if goal_id is None else self._by_goal.get(goal_id, ()))
        return events if kinds is None else [e for e in events if e.event in kinds]

    def outcome(self, goal_id):
        with self._lock:
            return self._outcomes.get(goal_id)

    def committed(self, goal_id):
        """The goal's `committed` events (one per commit; a retried goal can be committed again)."""
        return self.events(goal_id, (ev.COMMITTED,))

    def refusals(self, goal_id):
        """The goal's `refused` and `failed` events: why its attempts did not work (retried or final)."""
        return self.events(goal_id, (ev.REFUSED, ev.FAILED))

    def listen(self, callback):
        """callback(GoalEvent) for every event from now on (in a rospy thread: it must not block)."""
        with self._lock:
            self._listeners.append(callback)

    def sent(self):
        with self._lock:
            return list(self._sent)

    def joints(self, arm, after=None):
        """The arm's latest joint state (numpy), stamped after `after` (ROS time) if given; None if none yet."""
        with self._lock:
            latest = self._joints[arm][-1] if self._joints[arm] else None
        if latest is None or (after is not None and latest[0] <= after):
            return None
        return latest[1]

    def joint_history(self, arm, t0=-np.inf, t1=np.inf):
        """[(stamp, q)] of the arm between ROS times t0 and t1."""
        with self._lock:
            return [(t, q) for t, q in self._joints[arm] if t0 <= t <= t1]

    def now(self):
        return self._rospy.get_time()

    # -- goals
    def goal_msg(self, pose, assign_to="", priority=0):
        """A GoalPose for a 4x4 tool pose in the cell frame."""
        pose = np.asarray(pose, dtype=float)
        msg = self._goal_type(assign_to=assign_to, priority=int(priority))
        msg.pose.header.frame_id = self.frame
        msg.pose.header.stamp = self._rospy.Time.now()
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        p.x, p.y, p.z = (float(v) for v in pose[:3, 3])
        o.x, o.y, o.z, o.w = quaternion_from_matrix(pose[:3, :3])
        return msg

    def send(self, pose, assign_to="", priority=0):
        """Submits a goal for `assign_to` ('' for any arm) to bring its tool to the 4x4 `pose`; returns its id."""
        return self.send_msg(self.goal_msg(pose, assign_to, priority)).goal_id

    def send_msg(self, msg):
        """Submits a GoalPose as it is (malformed ones too); returns the SubmitGoal response (goal_id, accepted,
        reason_code, reason)."""
        rospy = self._rospy
        try:
            response = self._submit(msg)
        except (rospy.ServiceException, rospy.ROSException):
            # A persistent connection does not survive a restart of the commander: connect again, once.
            self._submit.close()
            rospy.wait_for_service(self._submit_name, timeout=10.0)
            self._submit = rospy.ServiceProxy(self._submit_name, self._submit_type, persistent=True)
            response = self._submit(msg)
        with self._lock:
            self._sent.append(response.goal_id)
        return response

    def edit_environment(self, operation, name, kind="", dimensions=(), pose=None, timeout=10.0, **mesh):
        """Adds (kind, dimensions, 4x4 pose; a mesh also `mesh` or `vertices` and `triangles`), moves (pose) or
        removes (name only) an obstacle through the cell's edit_environment service; returns its response (success,
        error, objects). The `environment` topic shows the change a moment later (environment())."""
        from .environment_mirror import object_msg
        from .srv import EditEnvironment

        msg = object_msg(name, kind, dimensions, pose, **mesh)
        self._rospy.wait_for_service(self.ns + "edit_environment", timeout=timeout)
        return self._rospy.ServiceProxy(self.ns + "edit_environment", EditEnvironment)(operation=operation, object=msg)

    def apply_environment(self, objects, replace=False, timeout=10.0):
        """Adds several EnvironmentObject messages at once, all or none (an existing name is replaced; `replace`
        first removes every object added at run time); returns the response (success, error, objects)."""
        from .srv import ApplyEnvironment

        self._rospy.wait_for_service(self.ns + "apply_environment", timeout=timeout)
        return self._rospy.ServiceProxy(self.ns + "apply_environment", ApplyEnvironment)(objects=list(objects),
                                                                                          replace=bool(replace))

    def attach_object(self, operation, name, link="", kind="", dimensions=(), pose=None, touch_links=(), timeout=10.0,
                      **mesh):
        """Attaches (link, kind, dimensions, 4x4 pose in the link's frame, touch_links; a mesh also `mesh` or
        `vertices` and `triangles`) or detaches (name only) an object through the cell's attach_object service;
        returns its response (success, error, attached)."""
        from .environment_mirror import object_msg
        from .msg import AttachedObject
        from .srv import AttachObject

        msg = AttachedObject(link=link, object=object_msg(name, kind, dimensions, pose, **mesh),
                             touch_links=list(touch_links))
        self._rospy.wait_for_service(self.ns + "attach_object", timeout=timeout)
        return self._rospy.ServiceProxy(self.ns + "attach_object", AttachObject)(operation=operation, object=msg)

    def publish(self, msg):
        """Publishes a GoalPose on goal_pose, as `rostopic pub` does: no id comes back (see `received`)."""
        self._goal_pub.publish(msg)

    def received(self, since=0.0):
        """The `received` events stamped at or after ROS time `since`: the ids of goals that came by the topic."""
        return [e for e in self.events(kinds=(ev.RECEIVED,)) if e.header.stamp.to_sec() >= since]
