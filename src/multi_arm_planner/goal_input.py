"""Turning a received GoalPose into a 4x4 tool pose in the cell frame, or a reason it is rejected (values that are not
finite, a bad quaternion, an unknown frame or arm, a tool point inside the environment or below the ground); and
summarising a flood of rejections in the log.

ROS-free apart from reading the message's fields, so every bad input has a unit test."""

import collections
import math
import threading

import numpy as np

UNIT_TOLERANCE = 1e-3  # quaternions within this of unit length are normalised, others rejected


def pose_from_goal(msg, cell_frame, arms, resolve_frame=None, placement=None):
    """(pose 4x4, '', '') or (None, code, reason), code one of unknown_arm, malformed, unknown_frame, placement.
    resolve_frame(frame_id) -> 4x4 cell_T_frame or None, for tf frames; placement(point) -> why no tool may be at
    that point of the cell frame, '' when it may: the collision scene's answer, `Cell.placement_error` of the cell
    holding the current environment (None: no such check)."""
    if msg.assign_to and msg.assign_to not in arms:
        return None, "unknown_arm", f"unknown assign_to {msg.assign_to!r} (expected '' or one of {', '.join(arms)})"
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if not all(math.isfinite(v) for v in values):
        return None, "malformed", "pose has a NaN or infinite value"
    norm = math.sqrt(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w)
    if norm < 1e-9:
        return None, "malformed", "pose orientation is a zero quaternion"
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        return None, "malformed", f"pose orientation quaternion has norm {norm:.4g}, expected 1"
    pose = matrix_from_pose(msg.pose.pose)
    frame = msg.pose.header.frame_id.lstrip("/")
    if frame not in ("", cell_frame):
        to_cell = resolve_frame(frame) if resolve_frame else None
        if to_cell is None:
            return None, "unknown_frame", \
                f"unknown frame_id {msg.pose.header.frame_id!r} (use {cell_frame!r} or a frame tf knows)"
        pose = to_cell @ pose
    blocked = placement(pose[:3, 3]) if placement else ""
    if blocked:
        return None, "placement", blocked
    return pose, "", ""


def matrix_from_pose(pose):
    """4x4 of a geometry_msgs/Pose; the quaternion is normalised (the caller has rejected a zero one)."""
    p, o = pose.position, pose.orientation
    return _matrix(p.x, p.y, p.z, o.x, o.y, o.z, o.w)


def matrix_from_transform(transform):
    """4x4 of a geometry_msgs/Transform (what tf answers)."""
    t, r = transform.translation, transform.rotation
    return _matrix(t.x, t.y, t.z, r.x, r.y, r.z, r.w)


def _matrix(px, py, pz, x, y, z, w):
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), px],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), py],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), pz],
                     [0.0, 0.0, 0.0, 1.0]])


def quaternion_from_matrix(r):
    """(x, y, z, w) of a rotation matrix."""
    w = math.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2.0
    x = math.copysign(math.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2.0, r[2, 1] - r[1, 2])
    y = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2.0, r[0, 2] - r[2, 0])
    z = math.copysign(math.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2.0, r[1, 0] - r[0, 1])
    return x, y, z, w


class RejectionLog:
    """Logs rejected goals one line each, except in a flood: past `burst` rejections within `window` seconds the
    rest of that window's are counted by reason and summarised in one line, since logging thousands of lines
    would stall the node that receives them. The status counters stay exact either way; call `flush()`
    periodically so a window's summary is written even when no further goal comes."""

    def __init__(self, log, clock, burst=20, window=1.0):
        self._log = log
        self._clock = clock
        self.burst = int(burst)
        self.window = float(window)
        self._lock = threading.Lock()
        self._window_start = -math.inf
        self._in_window = 0
        self._unlogged = collections.Counter()  # reason -> rejections of this window not logged one by one

    def rejected(self, goal):
        now = self._clock()
        with self._lock:
            if now - self._window_start >= self.window:
                self._summarise(now)
                self._window_start, self._in_window = now, 0
            self._in_window += 1
            if self._in_window > self.burst:
                self._unlogged[goal.reason] += 1
                return
        self._log("warn", f"{goal.describe()}: rejected ({goal.reason})")

    def flush(self):
        """Writes the summary of a window that has ended."""
        now = self._clock()
        with self._lock:
            if now - self._window_start >= self.window:
                self._summarise(now)

    def _summarise(self, now):
        if not self._unlogged:
            return
        count = sum(self._unlogged.values())
        reasons = "; ".join(f"{n} x {reason}" for reason, n in self._unlogged.most_common(3))
        others = len(self._unlogged) - 3
        self._log("warn", f"{count} more goals rejected in {now - self._window_start:.1f} s, not logged one by one: "
                          f"{reasons}" + (f"; and {others} other reasons" if others > 0 else ""))
        self._unlogged.clear()
