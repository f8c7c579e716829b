"""An oracle for tests: the quintic Hermite spline through trajectory points, evaluated here with numpy (each
segment's polynomial solved from its ends' positions, velocities and accelerations), independently of the system's
one interpolation routine (`Trajectory.state`, C++) that the controllers and the safety monitor sample."""

import numpy as np


def spline_state(start, times, positions, velocities, accelerations, t):
    """(positions, velocities, accelerations) at absolute time t of the quintic Hermite spline through the points at
    start + times (held still at the first point before them, at the last one after them). In time from the start,
    as JTC's integer nanoseconds are: at ROS time (~1.8e9 s) an absolute time has only ~2e-7 s of precision."""
    times = np.asarray(times, dtype=float)
    t = t - start
    p, v, a = (np.asarray(x, dtype=float) for x in (positions, velocities, accelerations))
    rest = np.zeros(p.shape[1])
    if len(times) == 1 or t <= times[0]:
        return p[0], rest, rest
    if t >= times[-1]:
        return p[-1], rest, rest
    k = int(np.searchsorted(times, t, side="right")) - 1
    T, x = times[k + 1] - times[k], t - times[k]
    ends = np.array([p[k], v[k], a[k], p[k + 1], v[k + 1], a[k + 1]])
    A = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                  [1, T, T ** 2, T ** 3, T ** 4, T ** 5], [0, 1, 2 * T, 3 * T ** 2, 4 * T ** 3, 5 * T ** 4],
                  [0, 0, 2, 6 * T, 12 * T ** 2, 20 * T ** 3]])
    c = np.linalg.solve(A, ends)  # (6, joints): the polynomial's coefficients
    powers = np.array([x ** i for i in range(6)])
    d1 = np.array([i * x ** (i - 1) if i else 0.0 for i in range(6)])
    d2 = np.array([i * (i - 1) * x ** (i - 2) if i > 1 else 0.0 for i in range(6)])
    return powers @ c, d1 @ c, d2 @ c


def msg_spline_state(msg, t):
    """spline_state of a trajectory_msgs/JointTrajectory (header.stamp = its absolute start; missing velocities or
    accelerations are zero)."""
    n = len(msg.joint_names)

    def column(field):
        return [list(getattr(p, field)) or [0.0] * n for p in msg.points]

    return spline_state(msg.header.stamp.to_sec(), [p.time_from_start.to_sec() for p in msg.points],
                        column("positions"), column("velocities"), column("accelerations"), t)
