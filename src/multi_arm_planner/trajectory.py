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
        times = np.asarray(times, dtype=float).ravel()
        shape = (len(times), len(names))
        rows = []
        for label, values in (("positions", positions), ("velocities", velocities),
                              ("accelerations", accelerations)):
            if values is None or not names:  # no joint names: the core's validator says so
                rows.append([[]] * len(times) if names else [])
                continue
            values = np.asarray(values, dtype=float)
            if values.shape != shape:
                raise ValueError(f"{label} must be a {shape} array (points, joints), got shape {values.shape}")
            rows.append(values.tolist())
        # The rest (names, points, finite values, increasing times) is the one validator of from_msg too.
        core = _core.trajectory_from_message(names, times.tolist() if names else [], *rows, float(start_time))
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

    def states(self, times):
        """state() at many absolute times at once: (positions, velocities, accelerations), one row per time."""
        return self._core.sample_many(np.asarray(times, dtype=float))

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
        """From a trajectory_msgs/JointTrajectory whose header.stamp is its absolute start time (0 stays 0: a
        caller that starts such a trajectory on receipt sets start_time itself), columns in the message's joint
        order. Checked by the core's one validator (core::trajectoryFromMessage); ValueError with its message
        unless:
          * joint_names is non-empty, no name is empty, no name appears twice;
          * there is at least one point;
          * every point has one position per joint name, and velocities and accelerations each either empty (the
            point's are zeros) or one per joint name — point by point;
          * every value is finite (positions, velocities, accelerations, time_from_start);
          * time_from_start is >= 0 and strictly increasing from point to point.
        It does not check joint limits or which arm the names belong to: see Trajectory.reordered and
        Cell.check_limits."""
        points = msg.points
        core = _core.trajectory_from_message(
            list(msg.joint_names), [p.time_from_start.to_sec() for p in points], [p.positions for p in points],
            [p.velocities for p in points], [p.accelerations for p in points], msg.header.stamp.to_sec())
        return cls.wrap(msg.joint_names, core)

    @classmethod
    def stopping(cls, joint_names, state, t, max_acceleration):
        """How an arm in `state` (positions, velocities, accelerations) at absolute time t stops when its goal is
        cancelled, as joint_trajectory_controller's stop trajectory does it: straight on, every joint at rest at the
        same instant T later at q + v T / 2, with the shortest T that keeps each joint within its acceleration
        limit (`max_acceleration`, per joint; the acceleration of a quintic from speed v to rest scales as 1 / T).
        An arm at rest stays where it is (a one-point trajectory). The simulated controllers stop so; the commander
        certifies these stops before it stops an arm to protect another. An arm whose own acceleration is beyond
        the limit (a goal that reached its controller after its start, bridged from rest as JTC bridges it) has no
        such stop: it still stops, along the shortest of those that exceed the limit least — a cancel always
        stops the arm."""
        q, v, a = (np.asarray(x, dtype=float) for x in state)
        limit = np.asarray(max_acceleration, dtype=float)
        if not (np.abs(v).max(initial=0.0) > 1e-9 or np.abs(a).max(initial=0.0) > 1e-9):
            return cls(joint_names, [0.0], [q], t)
        duration = max(float(np.max(np.abs(v) / limit)), 1e-3)
        zero = np.zeros_like(q)
        least, least_ratio = None, math.inf
        for _ in range(30):
            stop = cls(joint_names, [0.0, duration], [q, q + v * duration / 2], t, [v, zero], [a, zero])
            _, _, acc = stop.states(t + np.linspace(0.0, duration, 257))
            ratio = float(np.max(np.abs(acc) / limit))
            if ratio <= 1.0:
                return stop
            if ratio > 0.99 * least_ratio:  # longer stops no longer help: the starting acceleration binds
                break
            least, least_ratio = stop, ratio
            duration *= min(ratio, 2.0) * 1.01
        return least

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
        # Times relative to `at`, each the difference of the two absolute starts plus a trajectory's own times: at
        # ROS time (~1.8e9 s) an absolute time has only ~2e-7 s of precision, and points moved by that much bend
        # a move at its minimum duration past a velocity limit (what concatenate avoids too).
        new_offset = float(new.start_time) - at
        new_times = new_offset + np.asarray(new.times, dtype=float)
        if new_times[-1] < 0.0:
            raise ValueError(f"the trajectory ended {-new_times[-1]:.3f} s before it arrived")
        switch = max(new_offset, 0.0)
        own_times = (float(self.start_time) - at) + np.asarray(self.times, dtype=float)
        own = [(t, self.positions[k], self.velocities[k], self.accelerations[k])
               for k, t in enumerate(own_times) if 0.0 < t < switch]
        ends = [(0.0, *self.state(at))] + own + ([(switch, *self.state(at + switch))] if switch > 0.0 else [])
        later = [(t, new.positions[k], new.velocities[k], new.accelerations[k])
                 for k, t in enumerate(new_times) if t > switch]
        points = ends + later
        return Trajectory(self.joint_names, [p[0] for p in points], [p[1] for p in points], at,
                          [p[2] for p in points], [p[3] for p in points])


def concatenate(pieces):
    """One trajectory from pieces that follow each other, each starting where the previous one ends (at rest
    where there is a pause between them: the arm holds there until the next starts). Times are accumulated from
    the pieces' own durations where they follow without a pause, never from absolute times: at ROS time (~1.8e9 s)
    a difference of absolute times has only ~2e-7 s of precision, enough to push a move at its minimum duration
    past a limit."""
    first = pieces[0]
    times, q, qd, qdd = [first.times], [first.positions], [first.velocities], [first.accelerations]
    offset = first.duration
    end = first.end_time
    for p in pieces[1:]:
        pause = p.start_time - end
        if pause > 1e-6:
            offset += pause
            times.append(p.times + offset)
            q.append(p.positions)
            qd.append(p.velocities)
            qdd.append(p.accelerations)
        else:
            times.append(p.times[1:] + offset)
            q.append(p.positions[1:])
            qd.append(p.velocities[1:])
            qdd.append(p.accelerations[1:])
        offset += p.duration
        end = p.end_time
    return Trajectory(first.joint_names, np.concatenate(times), np.vstack(q), first.start_time, np.vstack(qd),
                      np.vstack(qdd))
