"""Keeping a Python Cell's environment equal to state_validity_server's: one collision model for every caller.

state_validity_server owns the environment (service edit_environment) and publishes it whole, latched, on
`environment` (multi_arm_planner/Environment) after every edit. `apply_environment` makes a Cell hold exactly those
objects (ROS-free); `EnvironmentMirror` subscribes and hands each new version to a callback."""

import numpy as np

from .goal_input import matrix_from_pose


def objects_from_msg(msg):
    """[(name, type, dimensions, 4x4 pose)] of an Environment message."""
    return [(o.name, o.type, list(o.dimensions), matrix_from_pose(o.pose)) for o in msg.objects]


def apply_environment(cell, objects):
    """Makes `cell` hold exactly `objects` ([(name, type, dimensions, 4x4)]): removes the others, adds the new,
    replaces those whose shape changed and moves those whose pose did. Returns the names that changed."""
    wanted = {name: (kind, [float(d) for d in dims], np.asarray(pose, dtype=float))
              for name, kind, dims, pose in objects}
    have = {o["name"]: o for o in cell.objects()}
    changed = []
    for name in have:
        if name not in wanted:
            cell.remove_object(name)
            changed.append(name)
    for name, (kind, dims, pose) in wanted.items():
        old = have.get(name)
        if old is not None and old["type"] == kind and np.allclose(old["dimensions"], dims):
            if not np.allclose(old["pose"], pose, atol=1e-12):
                cell.move_object(name, pose)
                changed.append(name)
            continue
        if old is not None:
            cell.remove_object(name)
        cell.add_object(name, kind, dims, pose)
        changed.append(name)
    return changed


class EnvironmentMirror:
    """Calls on_change(objects, version) for every new environment version on the `environment` topic."""

    def __init__(self, on_change, log=None, topic="environment"):
        import rospy

        from .msg import Environment

        self._on_change = on_change
        self._log = log or (lambda level, text: None)
        self.version = None
        self._sub = rospy.Subscriber(topic, Environment, self._on_msg, queue_size=1)

    def _on_msg(self, msg):
        if msg.version == self.version:
            return
        try:
            self._on_change(objects_from_msg(msg), msg.version)
        except ValueError as e:  # a malformed object must not stop the mirror: keep the last good environment
            self._log("error", f"cannot mirror environment version {msg.version}: {e}")
            return
        self.version = msg.version
        self._log("info", f"environment version {msg.version}: {len(msg.objects)} objects")
