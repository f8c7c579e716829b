"""The system's one trajectory type, as Python sees it.

Points carry positions, velocities and accelerations; between points the motion is the quintic spline through
them (what ROS's joint_trajectory_controller does with such points). Times are relative to `start_time`, an
absolute time on the cell's clock. ROS-free, except `to_msg` / `from_msg`, which import trajectory_msgs lazily."""

import math

import numpy as np

from . import _core


class Trajectory:
    """Trajectory(joint_names, times, positions, start_time=0.0, velocities=None, accelerations=None).

    `times` are seconds from `start_time` and must increase strictly; missing velocities and accelerations are
    zero (the arm stops at every point)."""

    def __init__(self, joint_names, times, positions, start_time=0.0, velocities=None, accelerations=None):
        names = [str(n) for n in joint_names]
        if not names or len(set(names)) != len(names):
            raise ValueError("joint_names must be a non-empty list of distinct names")
        times = np.asarray(times, dtype=float).ravel()
        positions = np.asarray(positions, dtype=float)
        if positions.ndim != 2 or positions.shape != (len(times), len(names)):
            raise ValueError(f"positions must be a ({len(times)}, {len(names)}) array, got shape {positions.shape}")
        if not times.size:
            raise ValueError("a trajectory needs at least one point")
        if not math.isfinite(float(start_time)):
            raise ValueError("start_time must be finite")
        extra = []
        for label, values in (("velocities", velocities), ("accelerations", accelerations)):
            if values is None:
                extra.append([None] * len(times))
                continue
            values = np.asarray(values, dtype=float)
            if values.shape != positions.shape:
                raise ValueError(f"{label} must have the shape of positions {positions.shape}, got {values.shape}")
            extra.append(list(values))
        core = _core.Trajectory(len(names), float(start_time))
        for t, q, qd, qdd in zip(times, positions, extra[0], extra[1]):
            core.add_point(float(t), q, qd, qdd)  # raises ValueError on non-increasing times or non-finite values
        self._init(names, core)

    def _init(self, joint_names, core):
        self.joint_names = list(joint_names)
        self._core = core

    @classmethod
    def wrap(cls, joint_names, core):
        """A Trajectory around a core trajectory returned by the bindings."""
        t = cls.__new__(cls)
        t._init(joint_names, core)
        return t

    def __len__(self):
        return len(self._core)

    @property
    def start_time(self):
        return self._core.start_time

    @start_time.setter
    def start_time(self, value):
        self._core.start_time = float(value)

    @property
    def times(self):
        return self._core.times

    @property
    def positions(self):
        return self._core.positions

    @property
    def velocities(self):
        return self._core.velocities

    @property
    def accelerations(self):
        return self._core.accelerations

    @property
    def duration(self):
        return self._core.duration

    @property
    def end_time(self):
        return self._core.end_time

    def sample(self, t):
        """Positions at absolute time t (first point before the start, last after the end)."""
        return self._core.sample(float(t))[0]

    def state(self, t):
        """(positions, velocities, accelerations) at absolute time t."""
        return self._core.sample(float(t))

    def rest_points(self):
        """Indices of the points where the arm is at rest: the waypoints of its path."""
        return list(self._core.rest_points())

    def reordered(self, joint_names):
        """The same motion with its columns in the order of `joint_names` (the same set of names)."""
        names = list(joint_names)
        if names == self.joint_names:
            return self
        if sorted(names) != sorted(self.joint_names):
            raise ValueError(f"trajectory joints {self.joint_names} are not the joints {names}")
        order = [self.joint_names.index(n) for n in names]
        return Trajectory(names, self.times, self.positions[:, order], self.start_time,
                          self.velocities[:, order], self.accelerations[:, order])

    def spliced(self, current, at, start_time=None):
        """What joint_trajectory_controller executes when it receives this trajectory `at` seconds of trajectory
        time after its start (negative: before it starts) with the arm at rest at `current`: the current state at
        trajectory time max(at, 0), then every later point. The controllers and the safety monitor both use it."""
        at = max(float(at), 0.0)
        times = self.times
        keep = times > at
        if not keep.any():
            raise ValueError(f"the trajectory ended {at - times[-1]:.3f} s before it arrived")
        zeros = np.zeros((1, len(self.joint_names)))
        return Trajectory(self.joint_names, np.concatenate([[at], times[keep]]),
                          np.vstack([np.asarray(current, dtype=float)[None, :], self.positions[keep]]),
                          self.start_time if start_time is None else start_time,
                          np.vstack([zeros, self.velocities[keep]]), np.vstack([zeros, self.accelerations[keep]]))

    def progressed(self, at, start_time, rate=1.0):
        """The rest of this motion from `at` seconds of trajectory time on, run from absolute `start_time` at
        `rate` times its speed (0 < rate). The same path and, since a quintic cut at `at` or stretched in time is
        still the quintic through the same states, the same spline: what an arm that is late or slowed executes."""
        rate = float(rate)
        if not rate > 0.0:
            raise ValueError(f"rate must be positive, got {rate}")
        at = min(max(float(at), 0.0), self.duration)
        q, qd, qdd = self.state(self.start_time + at)
        times = self.times
        keep = times > at + 1e-9
        return Trajectory(self.joint_names, np.concatenate([[0.0], (times[keep] - at) / rate]),
                          np.vstack([q[None, :], self.positions[keep]]), start_time,
                          np.vstack([qd[None, :] * rate, self.velocities[keep] * rate]),
                          np.vstack([qdd[None, :] * rate ** 2, self.accelerations[keep] * rate ** 2]))

    def to_msg(self, stamp_from_time=None):
        """trajectory_msgs/JointTrajectory; header.stamp is the absolute start time."""
        import rospy
        from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

        msg = JointTrajectory()
        msg.header.stamp = rospy.Time.from_sec(self.start_time) if stamp_from_time is None else stamp_from_time
        msg.joint_names = list(self.joint_names)
        for t, q, qd, qdd in zip(self.times, self.positions, self.velocities, self.accelerations):
            msg.points.append(JointTrajectoryPoint(positions=list(q), velocities=list(qd), accelerations=list(qdd),
                                                   time_from_start=rospy.Duration.from_sec(float(t))))
        return msg

    @classmethod
    def from_msg(cls, msg):
        """From a trajectory_msgs/JointTrajectory whose header.stamp is its absolute start time."""
        n = len(msg.joint_names)
        times = [p.time_from_start.to_sec() for p in msg.points]
        positions = [list(p.positions) for p in msg.points]
        if any(len(q) != n for q in positions):
            raise ValueError(f"every point needs {n} positions")

        def optional(field):
            rows = [list(getattr(p, field)) for p in msg.points]
            if all(not r for r in rows):
                return None
            if any(len(r) != n for r in rows):
                raise ValueError(f"every point needs {n} {field} (or none at all)")
            return rows

        return cls(msg.joint_names, times, positions, msg.header.stamp.to_sec(),
                   optional("velocities"), optional("accelerations"))

    def followed_by(self, new, at):
        """What joint_trajectory_controller executes when, running this trajectory, it accepts `new` at absolute
        time `at` (`new.start_time` on the same clock): this trajectory until the switch, max(new's start, `at`),
        then `new`'s points after the switch, the first of them reached by a quintic bridge from the state
        (position, velocity, acceleration) this trajectory has at the switch. A point of `new` at the switch itself
        (time_from_start 0 of a start still ahead) is taken to be that state: JTC would jump to it, a real arm
        cannot, and the controllers accept it only within their start tolerance. The result starts at `at`, in this
        trajectory's joint order; an arm at rest at q runs the one-point Trajectory(names, [0], [q]). The simulated
        controllers and the safety monitor both use it. ValueError when `new` ends before `at`."""
        new = new.reordered(self.joint_names)
        at = float(at)
        new_times = new.start_time + np.asarray(new.times, dtype=float)
        if new_times[-1] < at:
            raise ValueError(f"the trajectory ended {at - new_times[-1]:.3f} s before it arrived")
        switch = max(float(new.start_time), at)
        own_times = self.start_time + np.asarray(self.times, dtype=float)
        own = [(t, self.positions[k], self.velocities[k], self.accelerations[k])
               for k, t in enumerate(own_times) if at < t < switch]
        ends = [(at, *self.state(at))] + own + ([(switch, *self.state(switch))] if switch > at else [])
        later = [(t, new.positions[k], new.velocities[k], new.accelerations[k])
                 for k, t in enumerate(new_times) if t > switch]
        points = ends + later
        return Trajectory(self.joint_names, [p[0] - at for p in points], [p[1] for p in points], at,
                          [p[2] for p in points], [p[3] for p in points])
