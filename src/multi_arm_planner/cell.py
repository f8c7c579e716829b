"""The cell as Python sees it: kinematics and state validity, backed by the C++ core (`_core`).

ROS-free. Every method validates its input and raises ValueError saying what is wrong."""

import numpy as np

from . import _core, cell_config, urdf_generator


class Cell:
    """One cell: its arms, their joints, and the collision scene that judges states.

    Not thread safe: give each thread its own Cell (or its own `copy()`)."""

    def __init__(self, config, config_text, urdf, backend="fcl"):
        self.config = config
        self.config_text = config_text
        self.urdf = urdf
        self._scene = _core.Scene(urdf, config_text, backend)
        self.arms = list(self._scene.arms)
        self.joint_names = list(self._scene.joint_names)
        self.home = np.asarray(self._scene.home)

    @classmethod
    def load(cls, path=None, backend="fcl"):
        """The cell described by a configuration file (default: config/two_arms.yaml)."""
        config, text = cell_config.load(path)
        return cls(config, text, urdf_generator.generate(config), backend)

    def copy(self, backend=None):
        """An independent cell built afresh from the same configuration: environment edits, padding and
        motion clearance changed since loading are not copied."""
        return Cell(self.config, self.config_text, self.urdf, backend or self.backend)

    @property
    def backend(self):
        return self._scene.backend

    def arm_joint_names(self, arm):
        return list(self._scene.arm_joint_names(arm))

    def arm_slice(self, arm):
        """The slice of a full-cell state that holds `arm`'s joints."""
        start = self._scene.joint_offset(arm)
        return slice(start, start + len(self._scene.arm_joint_names(arm)))

    def joint_limits(self, arm):
        """(lower, upper, velocity, acceleration) per joint of `arm`."""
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

    # --- environment ------------------------------------------------------------------------------
    def add_object(self, name, shape_type, dimensions, pose=None):
        """Adds an obstacle: box [x, y, z], sphere [r], cylinder or capsule [r, length], at a 4x4 pose."""
        self._scene.add_object(name, shape_type, [float(d) for d in dimensions],
                               np.eye(4) if pose is None else np.asarray(pose, dtype=float))

    def move_object(self, name, pose):
        self._scene.move_object(name, np.asarray(pose, dtype=float))

    def remove_object(self, name):
        self._scene.remove_object(name)

    def objects(self):
        return self._scene.objects()
