"""Keeping a Python Cell's environment equal to state_validity_server's: one collision model for every caller.

state_validity_server owns the environment (service edit_environment) and publishes it whole, latched, on
`environment` (multi_arm_planner/Environment) after every edit. `apply_environment` makes a Cell hold exactly those
objects (ROS-free); `EnvironmentMirror` subscribes and hands each new version to a callback."""

import collections

import numpy as np

from .goal_input import matrix_from_pose, quaternion_from_matrix

# One environment object as the cell publishes it; a mesh has its (scaled) triangles inline.
EnvironmentEntry = collections.namedtuple("EnvironmentEntry", "name type dimensions pose mesh vertices triangles",
                                          defaults=("", None, None))


def entry_from_msg(o):
    """The EnvironmentEntry of one EnvironmentObject message."""
    vertices = np.array([(v.x, v.y, v.z) for v in o.vertices], dtype=float).reshape(-1, 3) if o.vertices else None
    triangles = np.asarray(o.triangles, dtype=np.uint32).reshape(-1, 3) if o.triangles else None
    return EnvironmentEntry(o.name, o.type, list(o.dimensions), matrix_from_pose(o.pose), o.mesh, vertices, triangles)


def objects_from_msg(msg):
    """[EnvironmentEntry] of an Environment message."""
    return [entry_from_msg(o) for o in msg.objects]


def attached_from_msg(msg):
    """The attached objects of an Environment message, as Cell.set_attached takes them."""
    out = []
    for a in msg.attached:
        o = entry_from_msg(a.object)
        out.append({"name": o.name, "link": a.link, "type": o.type, "dimensions": o.dimensions, "pose": o.pose,
                    "mesh": o.mesh, "vertices": o.vertices, "triangles": o.triangles,
                    "touch_links": list(a.touch_links)})
    return out


def _same_attached(have, want):
    def key(o):
        mesh = o.get("vertices")
        return (o["name"], o["link"], o["type"], [round(float(d), 12) for d in o["dimensions"]],
                np.round(np.asarray(o["pose"], dtype=float), 12).tolist(), sorted(o.get("touch_links", ())),
                None if mesh is None else np.asarray(mesh).tolist())
    return sorted(map(key, have), key=repr) == sorted(map(key, want), key=repr)


def object_msg(name, kind="", dimensions=(), pose=None, mesh="", vertices=None, triangles=None):
    """The multi_arm_planner/EnvironmentObject of one object (4x4 pose; a mesh's vertices N x 3, triangles M x 3)."""
    from geometry_msgs.msg import Point, Pose

    from .msg import EnvironmentObject

    msg = EnvironmentObject(name=name, type=kind, dimensions=[float(d) for d in dimensions], pose=Pose(), mesh=mesh)
    msg.pose.orientation.w = 1.0
    if pose is not None:
        pose = np.asarray(pose, dtype=float)
        p, o = msg.pose.position, msg.pose.orientation
        p.x, p.y, p.z = (float(v) for v in pose[:3, 3])
        o.x, o.y, o.z, o.w = quaternion_from_matrix(pose[:3, :3])
    if vertices is not None:
        msg.vertices = [Point(*(float(c) for c in v)) for v in np.asarray(vertices, dtype=float).reshape(-1, 3)]
        msg.triangles = [int(i) for i in np.asarray(triangles).ravel()]
    return msg


def _same_shape(have, want):
    if have["type"] != want.type:
        return False
    if want.type != "mesh":
        return np.allclose(have["dimensions"], want.dimensions)
    return (want.vertices is not None and np.array_equal(have["vertices"], want.vertices)
            and np.array_equal(have["triangles"], want.triangles))


def apply_environment(cell, objects, attached=None):
    """Makes `cell` hold exactly `objects` (EnvironmentEntry, or (name, type, dimensions, 4x4) tuples): removes the
    others, adds the new, replaces those whose shape changed and moves those whose pose did; and, unless None,
    exactly the `attached` objects (attached_from_msg). Returns the names that changed."""
    changed = []
    if attached is not None and not _same_attached(cell.attached_objects(), attached):
        cell.set_attached(attached)
        changed += [a["name"] for a in attached] or ["attached objects"]
    wanted = {}
    for entry in objects:
        entry = EnvironmentEntry(*entry)
        wanted[entry.name] = entry._replace(dimensions=[float(d) for d in entry.dimensions],
                                            pose=np.asarray(entry.pose, dtype=float))
    have = {o["name"]: o for o in cell.objects()}
    for name in have:
        if name not in wanted:
            cell.remove_object(name)
            changed.append(name)
    for name, want in wanted.items():
        old = have.get(name)
        if old is not None and _same_shape(old, want):
            if not np.allclose(old["pose"], want.pose, atol=1e-12):
                cell.move_object(name, want.pose)
                changed.append(name)
            continue
        if old is not None:
            cell.remove_object(name)
        cell.add_object(name, want.type, want.dimensions, want.pose, mesh=want.mesh, vertices=want.vertices,
                        triangles=want.triangles)
        changed.append(name)
    return changed


class EnvironmentMirror:
    """Calls on_change(objects, version, attached) for every new environment version on the `environment` topic."""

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
            self._on_change(objects_from_msg(msg), msg.version, attached_from_msg(msg))
        except ValueError as e:  # a malformed object must not stop the mirror: keep the last good environment
            self._log("error", f"cannot mirror environment version {msg.version}: {e}")
            return
        self.version = msg.version
        self._log("info", f"environment version {msg.version}: {len(msg.objects)} objects")
