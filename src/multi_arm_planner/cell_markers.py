"""The cell drawn for rviz: the environment, goal poses, the committed trajectories' tool paths and collision
contacts, as visualization_msgs/Marker data.

`CellMarkers` is the logic, ROS-free (it builds message objects, which need no master): feed it what the cell
publishes and `markers()` returns every Marker to show, in the cell frame (`world`), led by a DELETEALL so that one
MarkerArray of them replaces whatever the display showed before. `version` grows whenever the picture changes.
`CellMarkersNode` wires it to ROS, relative to the node's namespace (`/two_arms` in the default cell), and publishes
`cell_markers` (visualization_msgs/MarkerArray, latched) at most `~rate` times a second, when the picture changed:

* `environment` (Environment, latched; state_validity_server publishes it at start and after every edit): every
  object as a solid at its pose (box: CUBE, sphere: SPHERE, cylinder: CYLINDER, capsule: a CYLINDER and a SPHERE at
  each end), in ENVIRONMENT_COLOUR; each new message replaces the previous one (an object removed disappears). The
  node's Cell takes the same objects, so that the contacts it finds are those of the cell.
* `dual_commander/events` (GoalEvent): a goal is drawn from the first event of it seen (`received`, which carries
  the goal as received; every later event carries it too), with the id the commander gave it: an arrow along the
  tool's z axis (the approach) ending at the pose, and a label "goal N: outcome", both coloured by the goal's state
  (OUTCOME_COLOURS; "open" until its final event). Goals that cannot be placed in the cell frame (a value not
  finite, a zero quaternion, another frame: tf is not consulted) are not drawn; every other goal is, the ones the
  commander rejects too. The latest MAX_GOALS goals are drawn. A `committed` event (a goal's or an arm's make-way
  move home) draws the arm's plan as a line strip of its tool path (Cell.fk along the trajectory, sampled every
  PATH_STEP s on the system's one spline) in the arm's colour (ARM_COLOURS), replacing its previous one, with its
  reworked stretches (reworked_start/end, s after the trajectory's start) drawn over it, wider, in REWORKED_COLOUR.
* `safety` (SafetyStatus) with `joint_states`: when the monitor counts a new collision, the contact points of the
  joint state recorded nearest the event's time (SafetyStatus.last_collision_time) that is in contact
  (Cell.check_contacts, states within CONTACT_WINDOW s), as red spheres, and a label "collision #N: last_collision".
  Planned-motion events between the recorded states may have no such state: then only the label is drawn.

Contact points of failed state-validity checks are state_validity_server's own topic (`state_validity_server/
contacts`); the rviz configuration shows it beside `cell_markers`.

Parameters (private): `~config` (the cell configuration, default the package's config/two_arms.yaml), `~rate` (Hz,
default 5). Bad input raises ValueError in `CellMarkers`; the node logs it and carries on.
"""

import collections
import math

import numpy as np
from geometry_msgs.msg import Point, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from . import goal_events as ev
from .cell import load_for_node
from .environment_mirror import apply_environment, attached_from_msg, objects_from_msg
from .goal_input import matrix_from_pose, quaternion_from_matrix
from .trajectory import Trajectory

MAX_GOALS = 50  # goals drawn (the latest)
PATH_STEP = 0.02  # s between the tool path's samples
MAX_PATH_POINTS = 500  # per line strip; longer trajectories are sampled more coarsely
CONTACT_WINDOW = 0.5  # s around a collision event searched for a recorded state in contact
HISTORY = 2000  # full-cell joint states kept for that search (~25 s of the simulated arms' joint_states)
ARROW_LENGTH = 0.15  # m
LABEL_LIFT = 0.06  # m a label floats above its goal or contact
LABEL_ABOVE_CELL = (0.0, 0.0, 1.2)  # where a collision label goes when no contact point was found

ARM_COLOURS = [(0.0, 0.8, 1.0), (1.0, 0.6, 0.0), (0.5, 0.9, 0.3), (0.7, 0.5, 1.0)]  # by arm, in cell order
REWORKED_COLOUR = (1.0, 0.0, 1.0)
CONTACT_COLOUR = (1.0, 0.0, 0.0)
ENVIRONMENT_COLOUR = (0.72, 0.55, 0.35)  # tan: apart from the robot's grey and every marker colour
ATTACHED_COLOUR = (0.95, 0.6, 0.1)  # orange: carried fruit and tools
OUTCOME_COLOURS = {"open": (0.95, 0.95, 0.95), "reached": (0.2, 0.85, 0.2), "rejected": (0.9, 0.1, 0.1),
                   "discarded": (0.6, 0.15, 0.1), "cleared": (0.5, 0.5, 0.5), "expired": (0.55, 0.35, 0.85)}
UNKNOWN_OUTCOME_COLOUR = (0.5, 0.5, 0.5)


_Goal = collections.namedtuple("_Goal", "position approach")


def shape_markers(kind, dimensions, pose, vertices=None, triangles=None):
    """[(Marker type, scale (x, y, z), 4x4 pose, points)] that draw one environment object (a capsule: its cylinder
    and a sphere at each end of it, along the object's z; a mesh: its triangles)."""
    if kind == "mesh":
        if vertices is None or triangles is None:
            raise ValueError("a mesh is drawn from its vertices and triangles")
        return [(Marker.TRIANGLE_LIST, (1.0, 1.0, 1.0), pose, np.asarray(vertices)[np.asarray(triangles).ravel()])]
    d = [float(v) for v in dimensions]
    expected = {"box": 3, "sphere": 1, "cylinder": 2, "capsule": 2}
    if kind not in expected:
        raise ValueError(f"unknown environment object type {kind!r} (expected {', '.join(expected)})")
    if len(d) != expected[kind]:
        raise ValueError(f"a {kind} takes {expected[kind]} dimensions, got {len(d)}")
    if kind == "box":
        return [(Marker.CUBE, tuple(d), pose, ())]
    if kind == "sphere":
        return [(Marker.SPHERE, (2 * d[0],) * 3, pose, ())]
    r, length = d
    out = [(Marker.CYLINDER, (2 * r, 2 * r, length), pose, ())] if length > 0 else []
    if kind == "capsule":
        for end in (-0.5, 0.5):
            at = pose.copy()
            at[:3, 3] = pose[:3, 3] + end * length * pose[:3, 2]
            out.append((Marker.SPHERE, (2 * r,) * 3, at, ()))
    return out


class CellMarkers:
    """The markers' logic over one Cell. Not thread safe: serialise every call."""

    def __init__(self, cell):
        self.cell = cell
        self.frame = str(cell.config.get("frame", "world"))
        self.version = 1  # grows with every change of the picture
        self._environment = []  # [(Marker type, scale, 4x4, points)] of the latest Environment message
        self._attached = []  # [(link, (Marker type, scale, 4x4 in the link's frame, points))]: tf moves them
        self._seen = set()  # ids of every goal seen (drawn or not)
        self._goals = collections.OrderedDict()  # id -> _Goal, oldest first
        self._outcomes = {}  # id -> outcome, for drawn goals
        self._paths = {}  # arm -> (tool path points, [reworked stretch points])
        self._latest = np.full(len(cell.joint_names), np.nan)
        self._index = {name: i for i, name in enumerate(cell.joint_names)}
        self._history = collections.deque(maxlen=HISTORY)  # (t, full-cell state)
        self._collisions = 0
        self._contacts = None  # (contact points, label) of the latest collision event

    # --- the environment ------------------------------------------------------------------------------------
    def on_environment(self, msg):
        """An Environment message: its objects replace the drawn ones, and the Cell holds them (checked on a copy
        first: a bad object changes nothing)."""
        objects = objects_from_msg(msg)
        shapes = [m for o in objects for m in shape_markers(o.type, o.dimensions, o.pose, o.vertices, o.triangles)]
        attached = attached_from_msg(msg)
        carried = [(a["link"], m) for a in attached
                   for m in shape_markers(a["type"], a["dimensions"], a["pose"], a["vertices"], a["triangles"])]
        cell = self.cell.copy()
        apply_environment(cell, objects, attached)  # ValueError on a shape the scene refuses
        self.cell = cell
        self._environment = shapes
        self._attached = carried
        self.version += 1

    # --- goals ----------------------------------------------------------------------------------------------
    def on_event(self, msg):
        """A GoalEvent: a goal not seen before is drawn from the goal it carries; a final event gives it its
        outcome; a `committed` event's trajectory becomes its arm's tool path."""
        path = self._committed_path(msg) if msg.event == ev.COMMITTED else None  # checked before anything changes
        goal_id = int(msg.goal_id)
        changed = False
        if goal_id and goal_id not in self._seen:
            self._seen.add(goal_id)
            changed = self._add_goal(goal_id, msg.goal.pose)
        if path is not None:
            self._paths[msg.arm] = path
            changed = True
        if msg.event in ev.OUTCOMES and goal_id in self._goals and self._outcomes.get(goal_id) != msg.event:
            self._outcomes[goal_id] = msg.event
            changed = True
        if changed:
            self.version += 1

    def _add_goal(self, goal_id, stamped):
        """Draws the goal at a PoseStamped; False when it has no place in the cell frame (without tf)."""
        p, o = stamped.pose.position, stamped.pose.orientation
        values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        if (not all(math.isfinite(v) for v in values) or math.sqrt(sum(v * v for v in values[3:])) < 1e-9
                or stamped.header.frame_id.lstrip("/") not in ("", self.frame)):
            return False
        pose = matrix_from_pose(stamped.pose)
        self._goals[goal_id] = _Goal(pose[:3, 3].copy(), pose[:3, 2].copy())
        while len(self._goals) > MAX_GOALS:
            old, _ = self._goals.popitem(last=False)
            self._outcomes.pop(old, None)
        return True

    def goal_state(self, goal_id):
        """The goal's outcome, or "open"."""
        return self._outcomes.get(goal_id, "open")

    # --- committed plans ------------------------------------------------------------------------------------
    def _committed_path(self, msg):
        """(tool path, [reworked stretch paths]) of a `committed` event's trajectory."""
        arm = msg.arm
        if arm not in self.cell.arms:
            raise ValueError(f"committed plan for unknown arm {arm!r} (the cell has {self.cell.arms})")
        if len(msg.reworked_start) != len(msg.reworked_end):
            raise ValueError(f"reworked_start has {len(msg.reworked_start)} entries but reworked_end "
                             f"{len(msg.reworked_end)}")
        trajectory = Trajectory.from_msg(msg.trajectory).reordered(self.cell.arm_joint_names(arm))
        duration = float(trajectory.duration)
        stretches = []
        for a, b in zip(msg.reworked_start, msg.reworked_end):
            a, b = max(float(a), 0.0), min(float(b), duration)
            if b > a:
                stretches.append(self._tool_path(arm, trajectory, a, b))
        return self._tool_path(arm, trajectory, 0.0, duration), stretches

    def _tool_path(self, arm, trajectory, begin, end):
        """Tool positions along `trajectory` from `begin` to `end` s after its start."""
        n = min(MAX_PATH_POINTS, max(2, math.ceil((end - begin) / PATH_STEP) + 1))
        start = trajectory.start_time
        return [self.cell.fk(arm, trajectory.sample(start + s))[:3, 3] for s in np.linspace(begin, end, n)]

    # --- collisions -----------------------------------------------------------------------------------------
    def on_joint_state(self, names, positions, t):
        """A joint_states message (any subset of the cell's joints) at time t: recorded once every joint was seen."""
        if len(names) != len(positions):
            raise ValueError(f"joint_states with {len(names)} names and {len(positions)} positions")
        for name, value in zip(names, positions):
            i = self._index.get(name)
            if i is not None:
                self._latest[i] = float(value)
        if np.all(np.isfinite(self._latest)):
            self._history.append((float(t), self._latest.copy()))

    def on_safety(self, msg):
        """A SafetyStatus: a new collision event draws its contacts; a count back at 0 (a restarted monitor) clears
        them."""
        collisions = int(msg.collisions)
        if collisions == self._collisions:
            return
        self._collisions = collisions
        if collisions == 0:
            self._contacts = None
        else:
            t = msg.last_collision_time
            self._contacts = (self._contact_points(t), f"collision #{collisions}: {msg.last_collision}")
        self.version += 1

    def _contact_points(self, t):
        """The contact points of the recorded state nearest t (within CONTACT_WINDOW) that is in contact."""
        near = sorted((abs(ts - t), k) for k, (ts, _) in enumerate(self._history) if abs(ts - t) <= CONTACT_WINDOW)
        for _, k in near:
            contacts = self.cell.check_contacts(self._history[k][1])["contacts"]
            if contacts:
                return [np.asarray(c["point"], dtype=float) for c in contacts]
        return []

    # --- output ---------------------------------------------------------------------------------------------
    def markers(self):
        """Every Marker to show now, a DELETEALL first."""
        clear = Marker(action=Marker.DELETEALL)
        clear.header.frame_id = self.frame  # rviz passes every marker, this one too, through its tf filter
        out = [clear]
        for k, (kind, scale, pose, points) in enumerate(self._environment):
            m = self._marker("environment", k, kind, Vector3(*scale), ENVIRONMENT_COLOUR, points)
            m.pose.position = Point(*(float(v) for v in pose[:3, 3]))
            m.pose.orientation = Quaternion(*quaternion_from_matrix(pose[:3, :3]))
            out.append(m)
        for k, (link, (kind, scale, pose, points)) in enumerate(self._attached):
            m = self._marker("attached", k, kind, Vector3(*scale), ATTACHED_COLOUR, points)
            m.header.frame_id = link
            m.pose.position = Point(*(float(v) for v in pose[:3, 3]))
            m.pose.orientation = Quaternion(*quaternion_from_matrix(pose[:3, :3]))
            out.append(m)
        for goal_id, goal in self._goals.items():
            state = self.goal_state(goal_id)
            colour = OUTCOME_COLOURS.get(state, UNKNOWN_OUTCOME_COLOUR)
            out.append(self._marker("goals", goal_id, Marker.ARROW, Vector3(0.02, 0.04, 0.05), colour,
                                    [goal.position - ARROW_LENGTH * goal.approach, goal.position]))
            out.append(self._label("goal_labels", goal_id, f"goal {goal_id}: {state}", colour,
                                   goal.position + [0.0, 0.0, LABEL_LIFT]))
        reworked = 0
        for k, arm in enumerate(self.cell.arms):
            if arm not in self._paths:
                continue
            path, stretches = self._paths[arm]
            out.append(self._marker("tool_paths", k, Marker.LINE_STRIP, Vector3(0.008, 0.0, 0.0),
                                    ARM_COLOURS[k % len(ARM_COLOURS)], path))
            for stretch in stretches:
                out.append(self._marker("reworked", reworked, Marker.LINE_STRIP, Vector3(0.016, 0.0, 0.0),
                                        REWORKED_COLOUR, stretch))
                reworked += 1
        if self._contacts is not None:
            points, text = self._contacts
            if points:
                out.append(self._marker("safety_contacts", 0, Marker.SPHERE_LIST, Vector3(0.03, 0.03, 0.03),
                                        CONTACT_COLOUR, points))
            where = points[0] + [0.0, 0.0, LABEL_LIFT] if points else np.array(LABEL_ABOVE_CELL)
            out.append(self._label("safety_label", 0, text, CONTACT_COLOUR, where))
        return out

    def _marker(self, ns, marker_id, kind, scale, colour, points=()):
        m = Marker(ns=ns, id=int(marker_id), type=kind, action=Marker.ADD, scale=scale, color=_rgba(colour))
        m.header.frame_id = self.frame
        m.pose.orientation = Quaternion(0.0, 0.0, 0.0, 1.0)
        m.points = [Point(*(float(v) for v in p)) for p in points]
        return m

    def _label(self, ns, marker_id, text, colour, position):
        m = self._marker(ns, marker_id, Marker.TEXT_VIEW_FACING, Vector3(0.0, 0.0, 0.04), colour)
        m.pose.position = Point(*(float(v) for v in position))
        m.text = text
        return m


def _rgba(colour):
    return ColorRGBA(float(colour[0]), float(colour[1]), float(colour[2]), 1.0)


def load_cell(config=None):
    """The Cell of a configuration file (default: the package's config/two_arms.yaml)."""
    return load_for_node("cell_markers", config)


class CellMarkersNode:
    """The ROS face of one CellMarkers (call after rospy.init_node); topics relative to the node's namespace."""

    def __init__(self, cell, rate=5.0):
        import threading

        import rospy
        from sensor_msgs.msg import JointState
        from visualization_msgs.msg import MarkerArray

        from .msg import Environment, GoalEvent, SafetyStatus

        rate = float(rate)
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"~rate must be a positive number, got {rate!r}")
        self._rospy = rospy
        self._MarkerArray = MarkerArray
        self._lock = threading.Lock()  # CellMarkers and its Cell are not thread safe; rospy calls back per topic
        self.markers = CellMarkers(cell)
        self._published = 0
        self._publisher = rospy.Publisher("cell_markers", MarkerArray, queue_size=2, latch=True)
        self._subscribers = [
            rospy.Subscriber("environment", Environment,
                             lambda msg: self._guarded("environment", self.markers.on_environment, msg), queue_size=2),
            # A goal's events come in bursts (received, queued, planned, committed within ms): keep them all.
            rospy.Subscriber("dual_commander/events", GoalEvent,
                             lambda msg: self._guarded("goal event", self.markers.on_event, msg), queue_size=1000),
            rospy.Subscriber("safety", SafetyStatus,
                             lambda msg: self._guarded("safety status", self.markers.on_safety, msg), queue_size=10),
            rospy.Subscriber("joint_states", JointState, self._on_joint_state, queue_size=100)]
        self._timer = rospy.Timer(rospy.Duration.from_sec(1.0 / rate), self._on_timer)
        rospy.loginfo("cell_markers: drawing the environment and %s's goals, committed plans and collisions on %s",
                      cell.arms, rospy.resolve_name("cell_markers"))

    @classmethod
    def from_params(cls):
        """The node configured from ~config and ~rate; SystemExit on a bad value."""
        import rospy

        cell = load_cell(rospy.get_param("~config", "") or None)
        try:
            return cls(cell, rospy.get_param("~rate", 5.0))
        except ValueError as e:
            raise SystemExit(f"cell_markers: {e}") from None

    def spin(self):
        self._rospy.spin()

    def _guarded(self, what, handler, *args):
        with self._lock:
            try:
                handler(*args)
            except ValueError as e:
                self._rospy.logwarn("cell_markers: ignoring a %s: %s", what, e)

    def _on_joint_state(self, msg):
        t = msg.header.stamp.to_sec() or self._rospy.get_time()
        self._guarded("joint state", self.markers.on_joint_state, msg.name, msg.position, t)

    def _on_timer(self, event):
        with self._lock:
            if self.markers.version == self._published:
                return
            self._published = self.markers.version
            array = self._MarkerArray(markers=self.markers.markers())
        self._publisher.publish(array)  # one timer thread: arrays leave in order
