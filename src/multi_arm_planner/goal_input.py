"""Turning a received GoalPose into a 4x4 tool pose in the cell frame, or a reason it is rejected.

ROS-free apart from reading the message's fields, so every bad input has a unit test."""

import math

import numpy as np

UNIT_TOLERANCE = 1e-3  # quaternions within this of unit length are normalised, others rejected


def pose_from_goal(msg, cell_frame, arms, resolve_frame=None):
    """(pose 4x4, '') or (None, reason). resolve_frame(frame_id) -> 4x4 cell_T_frame or None, for tf frames."""
    if msg.assign_to and msg.assign_to not in arms:
        return None, f"unknown assign_to {msg.assign_to!r} (expected '' or one of {', '.join(arms)})"
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if not all(math.isfinite(v) for v in values):
        return None, "pose has a NaN or infinite value"
    q = np.array([o.w, o.x, o.y, o.z])
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        return None, "pose orientation is a zero quaternion"
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        return None, f"pose orientation quaternion has norm {norm:.4g}, expected 1"
    pose = matrix_from_pose(msg.pose.pose)
    frame = msg.pose.header.frame_id.lstrip("/")
    if frame in ("", cell_frame):
        return pose, ""
    to_cell = resolve_frame(frame) if resolve_frame else None
    if to_cell is None:
        return None, f"unknown frame_id {msg.pose.header.frame_id!r} (use {cell_frame!r} or a frame tf knows)"
    return to_cell @ pose, ""


def matrix_from_pose(pose):
    """4x4 of a geometry_msgs/Pose; the quaternion is normalised (the caller has rejected a zero one)."""
    p, o = pose.position, pose.orientation
    w, x, y, z = np.array([o.w, o.x, o.y, o.z]) / np.linalg.norm([o.w, o.x, o.y, o.z])
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = [p.x, p.y, p.z]
    return m


def quaternion_from_matrix(r):
    """(x, y, z, w) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    return x, y, z, w
