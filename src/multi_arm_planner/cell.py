"""The cell as Python sees it: kinematics and state validity, backed by the C++ core (`_core`).

ROS-free. Every method validates its input and raises ValueError saying what is wrong."""

import collections

import numpy as np

from . import _core, cell_config, urdf_generator
from .trajectory import Trajectory

ReworkResult = collections.namedtuple("ReworkResult", "success trajectory planning_time reason attempts solution_time")
ReworkResult.__doc__ = ("The paper's Rework answer: a Trajectory (None on failure), seconds spent, why it failed, "
                        "planner runs, and of the seconds those until the first solution (the rest refined it).")
NaivePlan = collections.namedtuple("NaivePlan", "success error reason goal straight trajectory planning_time")
NaivePlan.__doc__ = ("A GroupCommander's naive trajectory. error: '' or one of unreachable, outside_limits, "
                     "goal_in_collision, start_invalid, no_path.")


def load_for_node(node, config=None):
    """The Cell a node runs on (default: the package's config/two_arms.yaml); SystemExit saying which file is
    missing or malformed, so the node stops with a clear message."""
    path = config or cell_config.DEFAULT_CONFIG
    try:
        return Cell.load(path)
    except ValueError as e:
        raise SystemExit(f"{node}: cell configuration {path!r}: {e}") from None


def _pose(pose):
    return np.eye(4) if pose is None else np.asarray(pose, dtype=float)


def _mesh_arrays(vertices, triangles):
    """A mesh's vertices (N x 3) flattened and its triangles (M x 3) as a list of indices, for the core."""
    vertices = np.zeros((0, 3)) if vertices is None else np.asarray(vertices, dtype=float)
    triangles = np.zeros((0, 3), dtype=np.int64) if triangles is None else np.asarray(triangles)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"mesh vertices must be N x 3, got shape {vertices.shape}")
    if triangles.size and (triangles.ndim != 2 or triangles.shape[1] != 3 or triangles.min() < 0):
        raise ValueError(f"mesh triangles must be M x 3 non-negative indices, got shape {triangles.shape}")
    return vertices.ravel(), [int(i) for i in triangles.ravel()]


class Cell:
    """One cell: its arms, their joints, and the collision scene that judges states.

    Not thread safe: give each thread its own Cell (or its own `copy()`)."""

    def __init__(self, config, config_text, urdf, backend="fcl", srdf=""):
        self.config = config
        self.config_text = config_text
        self.urdf = urdf
        self.srdf = srdf
        self._scene = _core.Scene(urdf, config_text, backend, srdf)
        self.arms = list(self._scene.arms)
        self.joint_names = list(self._scene.joint_names)
        self.home = np.asarray(self._scene.home)

    @classmethod
    def load(cls, path=None, backend="fcl"):
        """The cell described by a configuration file (default: config/two_arms.yaml)."""
        return cls.from_text(cell_config.load(path)[1], backend)

    @classmethod
    def from_text(cls, text, backend="fcl"):
        """The cell of a configuration's YAML text (e.g. a running cell's `cell_config` parameter)."""
        config = cell_config.parse(text)
        return cls(config, text, urdf_generator.generate(config), backend, urdf_generator.generate_srdf(config))

    def copy(self, backend=None):
        """An independent cell built afresh from the same configuration, with this one's padding, motion clearance
        and time margin; environment edits made since loading are not copied."""
        out = Cell(self.config, self.config_text, self.urdf, backend or self.backend, self.srdf)
        out.padding, out.motion_clearance, out.time_margin = self.padding, self.motion_clearance, self.time_margin
        if self.attached_objects():
            out.set_attached(self.attached_objects())  # part of the robot, not of the environment
        return out

    @property
    def backend(self):
        return self._scene.backend

    def arm_joint_names(self, arm):
        return list(self._scene.arm_joint_names(arm))

    def arm_of_body(self, body):
        """The arm whose link (or attached object) `body` (a contact's body name) is, or None for an environment
        object."""
        return self._scene.body_arms().get(body)

    def arm_slice(self, arm):
        """The slice of a full-cell state that holds `arm`'s joints."""
        start = self._scene.joint_offset(arm)
        return slice(start, start + len(self._scene.arm_joint_names(arm)))

    def joint_limits(self, arm):
        """(lower, upper, velocity, acceleration, jerk) per joint of `arm`."""
        return self._scene.joint_limits(arm)

    # --- state validity -------------------------------------------------------------------------
    def check(self, q):
        """True when the full-cell state q is within limits and free of any collision."""
        return self._scene.check(np.asarray(q, dtype=float))

    def check_many(self, states):
        """check() for each row of an (N, len(joint_names)) array; returns a bool array."""
        return self._scene.check_many(np.asarray(states, dtype=float))

    def check_contacts(self, q, max_contacts=32):
        """{'valid', 'within_limits', 'contacts': [{'body_a', 'body_b', 'depth', 'point'}]}."""
        return self._scene.check_contacts(np.asarray(q, dtype=float), max_contacts)

    def clearance(self, q):
        """Minimum distances {'arm_arm', 'arm_environment', 'self'} in metres (inf where no such pair)."""
        return self._scene.clearance(np.asarray(q, dtype=float))

    def check_segment(self, q1, q2):
        """Certified check of the straight joint-space motion q1 -> q2 (see docs/collision_model.md)."""
        return self._scene.check_segment(np.asarray(q1, dtype=float), np.asarray(q2, dtype=float))

    @property
    def padding(self):
        return self._scene.padding

    @padding.setter
    def padding(self, value):
        self._scene.padding = float(value)

    @property
    def motion_clearance(self):
        """Clearance (m) beyond the padding that certified motions keep at every instant."""
        return self._scene.motion_clearance

    @motion_clearance.setter
    def motion_clearance(self, value):
        self._scene.motion_clearance = float(value)

    @property
    def time_margin(self):
        """Seconds of timing error every StateChecker made from this cell certifies against: a planned state at t
        is free of the other arms over [t - time_margin, t + time_margin] (config collision.time_margin)."""
        return self._scene.time_margin

    @time_margin.setter
    def time_margin(self, value):
        self._scene.time_margin = float(value)

    def allowed_pairs(self):
        """[(body_a, body_b, reason)] that the allowed-collision matrix never checks."""
        return self._scene.allowed_pairs()

    # --- kinematics -------------------------------------------------------------------------------
    def fk(self, arm, q_arm):
        """4x4 pose of `arm`'s tool link in the world frame."""
        return self._scene.fk(arm, np.asarray(q_arm, dtype=float))

    def link_poses(self, arm, q_arm):
        """{link name: 4x4 world pose} for every link of `arm`."""
        return self._scene.link_poses(arm, np.asarray(q_arm, dtype=float))

    def ik(self, arm, pose, seed=None):
        """Every joint solution within limits that puts `arm`'s tool link at the 4x4 `pose`
        (nearest to `seed` first, when given)."""
        seed = None if seed is None else np.asarray(seed, dtype=float)
        return self._scene.ik(arm, np.asarray(pose, dtype=float), seed)

    def has_analytic_ik(self, arm):
        return self._scene.has_analytic_ik(arm)

    # --- motion in time -----------------------------------------------------------------------------
    def time_parameterize(self, arm, waypoints, start_time=0.0, stop_at_waypoints=True, per_joint=True):
        """The Trajectory through the waypoints (an (N, joints) array), each straight move the time-optimal
        jerk-limited one: resting at every waypoint, or (stop_at_waypoints=False) resting only at both ends, the
        moves overlapping at each corner as far as the limits allow (it passes near the inner waypoints, not
        through them: certify it before use) — each joint by its own overlap (per_joint), or all by one, which
        keeps the motion in the plane of the corner's two segments."""
        core = _core.time_parameterize(self._scene, arm, np.asarray(waypoints, dtype=float), float(start_time),
                                       bool(stop_at_waypoints), bool(per_joint))
        return Trajectory.wrap(self.arm_joint_names(arm), core)

    def timings_without_stops(self, arm, waypoints, start_time=0.0):
        """The path's timings that do not stop at its inner waypoints, in the order to try them (each must still be
        certified): each joint cutting its corners by its own overlap (mostly the quicker), then all together
        (nearer the path)."""
        for per_joint in (True, False):
            yield self.time_parameterize(arm, waypoints, start_time, stop_at_waypoints=False, per_joint=per_joint)

    def check_limits(self, arm, trajectory):
        """'' when `trajectory` stays within every joint's position, velocity, acceleration and jerk limit, else which."""
        return _core.check_limits(self._scene, arm, trajectory._core)

    def naive_plan(self, arm, start, goal, start_time=0.0, budget=1.0):
        """The GroupCommander's naive trajectory from `start` (the arm's joints) to `goal` — a 4x4 tool pose in
        world (to its nearest free IK solution), or the arm's goal joints — ignoring the other arms: a NaivePlan."""
        d = _core.naive_plan(self._scene, arm, np.asarray(start, dtype=float), np.asarray(goal, dtype=float),
                             float(start_time), float(budget))
        trajectory = Trajectory.wrap(self.arm_joint_names(arm), d["trajectory"]) if d["success"] else None
        return NaivePlan(d["success"], d["error"], d["reason"], d["goal"], d["straight"], trajectory,
                         d["planning_time"])

    def state_checker(self):
        """A new StateChecker over this cell's world (every arm parked at home)."""
        from .state_checker import StateChecker

        return StateChecker(self)

    def rework(self, arm, start, start_time, goal, others=None, parked=None, planner="birrt", budget=1.0,
               sampler="uniform", horizon=0.0, refine=0.0):
        """The paper's Rework: a collision-free timed path for `arm` from `start` at absolute `start_time` to the
        configuration `goal`, around the other arms moving along `others` ({arm: Trajectory}); arms in neither
        `others` nor `parked` ({arm: joints}) stay at home. `refine`: seconds of further planner runs after the first
        solution, keeping the trajectory that arrives first. Returns a ReworkResult."""
        from .state_checker import StateChecker

        others, parked = others or {}, parked or {}
        if arm in others:
            raise ValueError(f"others must not hold the planned arm {arm!r}")
        for name, trajectory in others.items():
            if not isinstance(trajectory, Trajectory):
                raise ValueError(f"others[{name!r}] must be a Trajectory, got {type(trajectory).__name__}")
        for name in parked:
            if name == arm or name in others:
                raise ValueError(f"arm {name!r} is the planned arm or already has a trajectory")
        checker = StateChecker.of_world(self, {**parked, **others})
        return checker.rework(arm, start, start_time, goal, planner, budget, sampler, horizon, refine)

    # --- environment ------------------------------------------------------------------------------
    def add_object(self, name, shape_type, dimensions, pose=None, mesh="", vertices=None, triangles=None):
        """Adds an obstacle at a 4x4 pose: box [x, y, z], sphere [r], cylinder or capsule [r, length], or a mesh —
        the STL, DAE or OBJ file `mesh` (a path, file:// or package://), or `vertices` (N x 3, the object's frame)
        and `triangles` (M x 3 indices) — with dimensions its scale [x, y, z] (or [])."""
        self._scene.add_object(name, shape_type, [float(d) for d in dimensions], _pose(pose), str(mesh or ""),
                               *_mesh_arrays(vertices, triangles))

    # --- attached objects: part of an arm ----------------------------------------------------------------
    def attach_object(self, name, link, shape_type, dimensions, pose=None, touch_links=(), mesh="", vertices=None,
                      triangles=None):
        """Attaches an object (shapes as add_object) to an arm link at a 4x4 pose in the link's frame: from now on
        it is part of that arm for every check, plan and rework. It may touch its own link and `touch_links` (e.g.
        the gripper's fingers). Attaching a name that is attached already moves it."""
        if name in {o["name"] for o in self.objects()}:
            raise ValueError(f"{name!r} names an environment object; remove it first")
        entry = {"name": name, "link": link, "type": shape_type, "dimensions": dimensions, "pose": pose,
                 "mesh": mesh, "vertices": vertices, "triangles": triangles, "touch_links": touch_links}
        self.set_attached([a for a in self.attached_objects() if a["name"] != name] + [entry])

    def detach_object(self, name):
        """Detaches (and forgets) an attached object."""
        kept = [a for a in self.attached_objects() if a["name"] != name]
        if len(kept) == len(self.attached_objects()):
            raise ValueError(f"no attached object named {name!r}")
        self.set_attached(kept)

    def attached_objects(self):
        """[{name, link, type, dimensions, pose (in the link's frame), touch_links, (mesh, vertices, triangles)}]."""
        return self._scene.attached()

    def attached_poses(self, q):
        """{attached object name: 4x4 world pose} at the full-cell state q."""
        return self._scene.attached_poses(np.asarray(q, dtype=float))

    def set_attached(self, objects):
        """Exactly these attached objects (dicts as attached_objects gives); a bad one changes nothing."""
        entries = []
        for o in objects:
            vertex_array, triangle_list = _mesh_arrays(o.get("vertices"), o.get("triangles"))
            entries.append({"name": o["name"], "link": o["link"], "type": o["type"],
                            "dimensions": [float(d) for d in o["dimensions"]], "pose": _pose(o.get("pose")),
                            "mesh": str(o.get("mesh") or ""), "vertices": vertex_array, "triangles": triangle_list,
                            "touch_links": [str(t) for t in o.get("touch_links", ())]})
        self._scene.set_attached(entries)

    def move_object(self, name, pose):
        self._scene.move_object(name, np.asarray(pose, dtype=float))

    def remove_object(self, name):
        self._scene.remove_object(name)

    def objects(self):
        return self._scene.objects()

    def configured_objects(self):
        """The names of the objects the configuration itself places (its `environment`, and what the robot
        description fixes to its root outside every arm): a scene loaded with `replace` keeps them."""
        return list(self._scene.configured_objects)

    def placement_error(self, point):
        """Why no tool may be at `point` (x, y, z in the cell frame), '' when it may: strictly inside an environment
        object (its exact shape at its pose), or below the ground — the horizontal plane through the top of the
        environment object named 'ground' (config/two_arms.yaml has one; a cell without one has no ground check).
        Cheap (a few hundred ns in the core): goal intake calls it for every received goal."""
        x, y, z = np.asarray(point, dtype=float).tolist()  # plain floats: a fraction of numpy scalars' cost
        return self._scene.placement_error(x, y, z)
