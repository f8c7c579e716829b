"""Simulated arm controllers: one arm's FollowJointTrajectory action server, tracking perfectly.

`SimController` is the controller's logic, ROS-light (it reads goal messages by attribute and needs neither a
master nor rospy): it validates goals, builds the trajectory to execute and advances the simulated arm along it.
`SimControllerNode` wires it to ROS: an `actionlib.ActionServer` on `<arm>_controller/follow_joint_trajectory` and
`sensor_msgs/JointState` on `joint_states`, both relative to the node's namespace (`/two_arms` in the default cell),
published at the control rate. One node per arm (launch/sim_controllers.launch), so several arms move at once.

Behaviour, after ros_controllers' joint_trajectory_controller (JTC):

* Time. `trajectory.header.stamp` is the absolute start (0 = the moment the goal arrives); `time_from_start` is
  relative to it; `~start_latency` seconds are added to every goal's start. A goal whose end (stamp + last
  time_from_start) is already past is rejected (OLD_HEADER_TIMESTAMP).
* Joining a goal to what the arm does, as JTC does, with `Trajectory.followed_by` (the routine the safety monitor
  models the controllers with): the arm does what it did until the switch, max(start, now), then the goal's points
  after the switch, the first of them reached by a bridge from the arm's state (position, velocity, acceleration)
  at the switch.
  - At rest (no goal running, or the new one starts before the running one has moved): the arm holds where it is
    until the start, then bridges from rest to the first point after the switch.
  - While a goal runs (trajectory replacement): the new goal is accepted at once and the old one reported
    preempted, but the arm follows the old trajectory until the new start (header.stamp), then the new one; a
    start already past is bridged from the state the old trajectory has now. No stop in between: a goal that
    starts where and when the running one ends, at rest, continues it seamlessly.
  - A first point at time_from_start 0 with the start still ahead must match where the arm is then (at rest, or
    where the old trajectory puts it) within the start tolerance (each joint's `path_tolerance` position when
    given, else `start_tolerance`, 1e-3 rad by default); the arm continues from its own state there (JTC would
    jump by at most that much). Beyond the tolerance the goal is rejected (INVALID_GOAL): there is no time to get
    there.
* Interpolation: the executed trajectory is a `multi_arm_planner.Trajectory` (the system's one trajectory type):
  `Trajectory.from_msg` of the goal, reordered to the arm's joint order and joined as above, sampled with
  `Trajectory.state` at every control cycle. With speed scaling 1 the published positions are
  `Trajectory.from_msg(goal).sample(stamp)` exactly at each JointState's stamp wherever the goal's own spline runs.
* Validation, before anything moves (a rejected goal leaves a running goal running): `Trajectory.from_msg` is the
  one validator of the message (its ValueError -> INVALID_GOAL); this arm's checks: the joint names must be this
  arm's joints, each once, in any order (else INVALID_JOINTS); no negative time_from_start; positions within
  [lower, upper] and speeds within the velocity limit (Cell.joint_limits) at every point and on the spline,
  checked with `Trajectory.state` every `check_step` (2 ms) over everything the arm will execute from now (the old
  trajectory's remainder and the bridge included) -> INVALID_GOAL. Accelerations are not limited (JTC does not
  limit them either). Tolerance entries naming joints outside the arm -> INVALID_JOINTS; non-finite tolerances or
  a negative goal_time_tolerance -> INVALID_GOAL.
* Success: once the trajectory's end is reached the actual state must be within `goal_tolerance` (position;
  default 1e-3 rad; velocity only when given > 0; a negative value disables the check, 0 means the default)
  within `goal_time_tolerance` (0 means the default 0.5 s), else the goal aborts with GOAL_TOLERANCE_VIOLATED.
  The simulated arm tracks perfectly, so it succeeds on the cycle that reaches the end; for the same reason
  `path_tolerance` (validated) can never be violated. Afterwards the arm holds the final positions.
* Cancel: the arm stops as JTC's stop trajectory stops it, straight on and decelerating, every joint within
  `~stop_deceleration` times its acceleration limit, all at rest at once (`Trajectory.stopping`, the model the
  commander certifies its protective stops with; `SimController._stop`, the one place it stops). The goal is
  reported canceled at once; a goal arriving during the stop continues from the stopping motion.
  `~stop_deceleration` 0 stops instantly (positions hold, velocity jumps to zero), as no real arm can.
* Speed scaling (`~speed_scaling`, like UR's): the arm runs the trajectory's time axis at this rate (0 pauses it),
  and says so on `<arm>_controller/speed_scaling_factor` (std_msgs/Float64, latched, on every change), as
  ur_robot_driver publishes `speed_scaling_factor`.
  It is re-read every control cycle from rospy's parameter cache (`rospy.get_param_cached`: the master pushes
  changes, so `rosparam set` works at run time without polling the master); a change takes effect from the
  moment it is seen, the trajectory time integrated piecewise. Published velocities are the trajectory's times
  the scaling (the arm's real speed). Goals are limit-checked unscaled; a scaling above 1 can exceed the limits.
  A goal replacing a running one runs on the same trajectory clock; its start is the trajectory time the clock
  would show at header.stamp at the scaling of its arrival (like UR's scaled JTC, which counts in scaled time).
  `~start_latency` is read from the same cache when a goal arrives; `~start_latency_jitter` adds to it, per goal, a
  random latency uniform in [0, jitter] (seeded by `~seed`), as a loaded PC or network delivers goals.
* Publishing: the control loop runs on a fixed 1/rate grid; cycles the OS delayed (up to 0.25 s) are run late,
  each stamped with and sampled at its own grid time, so joint_states average the full rate (see `spin`).
* Measurement as a real arm's (`JointStateChannel`, all 0 = off): `~tracking_noise` (rad) adds to every published
  position a Gaussian error of that standard deviation (clipped at 3 sigma), as tracking error and encoder noise
  (the arm itself, its goal checks and its feedback follow the trajectory exactly); `~joint_state_drop` drops
  each message with that probability; `~joint_state_jitter` (s) delays each message by a random [0, jitter] s,
  in order, released on the control cycles (stamps stay the time the state belongs to), as a driver on a loaded
  PC or network delivers them. Seeded by `~seed`; re-read every cycle, like `~speed_scaling`.
* Parameters (private): `~rate` (control and publish rate, default 125 Hz), `~speed_scaling` (1.0),
  `~start_latency` (0 s), `~start_latency_jitter` (0 s), `~seed` (0), `~start_tolerance` (1e-3 rad),
  `~stop_deceleration` (1.0), `~tracking_noise` (0 rad), `~joint_state_drop` (0), `~joint_state_jitter` (0 s),
  `~initial_positions` (default the arm's home from the cell configuration), `~arm`,
  `~config` (read by scripts/sim_controller).
"""

import collections
import math
import os
import signal
import threading

import numpy as np

from .cell import load_for_node
from .trajectory import Trajectory

SUCCESSFUL = 0
INVALID_GOAL = -1
INVALID_JOINTS = -2
OLD_HEADER_TIMESTAMP = -3
PATH_TOLERANCE_VIOLATED = -4
GOAL_TOLERANCE_VIOLATED = -5

# One control cycle's report: `desired` and `actual` are (positions, velocities, accelerations) in wall time,
# `time_from_start` the trajectory time reached (s).
Feedback = collections.namedtuple("Feedback", "handle joint_names time_from_start desired actual")
# A goal that ended on its own: status "succeeded" or "aborted".
Outcome = collections.namedtuple("Outcome", "handle status error_code error_string")


class GoalRejected(Exception):
    """A goal that cannot be executed: `code` is the FollowJointTrajectory error code, `message` says why."""

    def __init__(self, code, message):
        super().__init__(message)
        self.code = code
        self.message = message


class _TrajectoryClock:
    """Trajectory time as a function of wall time under a speed scaling that changes now and then: piecewise
    linear from (start, start). With scaling 1 the result is bit-for-bit the wall time (start + (t - start) is
    exact when t and start are close), so the arm samples the trajectory exactly at its published stamps."""

    def __init__(self, start, scale):
        self.t0 = start
        self.tau0 = start
        self.scale = scale

    def __call__(self, t):
        return self.tau0 + self.scale * (t - self.t0) if t > self.t0 else self.tau0

    def extrapolated(self, t):
        """The trajectory time at wall time t if the scaling stays as it is (before the start too)."""
        return self.tau0 + self.scale * (t - self.t0)

    def set_scale(self, t, scale):
        if t > self.t0:
            self.tau0, self.t0 = self(t), t
        self.scale = scale


class _Goal:
    """An accepted goal: the trajectory the arm executes from its arrival on (Trajectory.followed_by: the remainder
    of what ran before it, then the goal), run on `clock`; the arm holds until the wall time `hold_until` (the start
    of a goal accepted at rest); `start` is the goal's own start on the clock."""

    def __init__(self, trajectory, start, clock, hold_until, goal_position_tolerance, goal_velocity_tolerance,
                 goal_time_tolerance):
        self.handle = None
        self.trajectory = trajectory
        self.start = start
        self.clock = clock
        self.hold_until = hold_until
        self.goal_position_tolerance = goal_position_tolerance
        self.goal_velocity_tolerance = goal_velocity_tolerance
        self.goal_time_tolerance = goal_time_tolerance
        self.end_reached_at = None  # wall time when the trajectory time first reached the end


def _finite(values):
    return all(math.isfinite(float(v)) for v in values)


def _setting(label, value, top=math.inf):
    """`value` as a float when it is a finite number in [0, top]; else ValueError naming `label`."""
    value = float(value)
    if not (math.isfinite(value) and 0.0 <= value <= top):
        raise ValueError(f"{label} must be a finite number " + (f"in [0, {top:g}]" if top < math.inf else ">= 0")
                         + f", got {value!r}")
    return value


class JointStateChannel:
    """What an observer receives of the arm's state (see the module's "Measurement"): `push` one control cycle's
    state, get the (stamp, positions, velocities) to publish now, in order."""

    def __init__(self, tracking_noise=0.0, drop=0.0, jitter=0.0, seed=0):
        self.tracking_noise = self.drop = self.jitter = 0.0
        self.set_tracking_noise(tracking_noise)
        self.set_drop(drop)
        self.set_jitter(jitter)
        self._rng = np.random.default_rng([seed, 1])  # a stream of its own: the goals' latencies stay as they were
        self._held = collections.deque()  # (release time, message), release times non-decreasing
        self._last_release = -math.inf

    def set_tracking_noise(self, sigma):
        self.tracking_noise = _setting("tracking_noise", sigma)

    def set_drop(self, probability):
        self.drop = _setting("joint_state_drop", probability, 1.0)

    def set_jitter(self, jitter):
        self.jitter = _setting("joint_state_jitter", jitter)

    def push(self, stamp, positions, velocities):
        """The state measured at `stamp` (s); returns the messages due at `stamp`."""
        if self.drop > 0 and self._rng.random() < self.drop:
            return self.due(stamp)
        positions = np.array(positions, dtype=float)
        if self.tracking_noise > 0:
            sigma = self.tracking_noise
            positions += np.clip(self._rng.normal(0.0, sigma, positions.shape), -3 * sigma, 3 * sigma)
        release = stamp + (self._rng.uniform(0.0, self.jitter) if self.jitter > 0 else 0.0)
        self._last_release = max(self._last_release, release)  # a connection keeps the order
        self._held.append((self._last_release, (stamp, positions, np.array(velocities, dtype=float))))
        return self.due(stamp)

    def due(self, now):
        out = []
        while self._held and self._held[0][0] <= now:
            out.append(self._held.popleft()[1])
        return out


class SimController:
    """One simulated arm and its trajectory controller. Not thread safe: serialise every call (the node does,
    with the action server's lock). Times are seconds on the cell's clock (ROS time)."""

    def __init__(self, cell, arm, initial_positions=None, speed_scaling=1.0, start_latency=0.0,
                 start_tolerance=1e-3, goal_tolerance=1e-3, goal_time_tolerance=0.5, check_step=0.002,
                 stop_deceleration=1.0, start_latency_jitter=0.0, seed=0):
        if arm not in cell.arms:
            raise ValueError(f"unknown arm {arm!r}: the cell has {cell.arms}")
        self.arm = arm
        self.joint_names = cell.arm_joint_names(arm)
        limits = np.asarray(cell.joint_limits(arm), dtype=float)
        self.lower, self.upper, self.max_velocity, self.max_acceleration = limits[:, :4].T.copy()
        n = len(self.joint_names)
        if initial_positions is None:
            q0 = np.asarray(cell.home, dtype=float)[cell.arm_slice(arm)]
        else:
            try:
                q0 = np.asarray(initial_positions, dtype=float).ravel()
            except (TypeError, ValueError):
                raise ValueError(f"initial_positions must be {n} numbers, got {initial_positions!r}") from None
            if q0.shape != (n,) or not _finite(q0):
                raise ValueError(f"initial_positions must be {n} finite numbers, got {initial_positions!r}")
            bad = [j for j in range(n) if not self.lower[j] <= q0[j] <= self.upper[j]]
            if bad:
                j = bad[0]
                raise ValueError(f"initial position {q0[j]} of {self.joint_names[j]} is outside its limits "
                                 f"[{self.lower[j]}, {self.upper[j]}]")
        for label, value in (("start_tolerance", start_tolerance), ("goal_tolerance", goal_tolerance),
                             ("goal_time_tolerance", goal_time_tolerance), ("check_step", check_step)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{label} must be a positive number, got {value!r}")
        self.stop_deceleration = _setting("stop_deceleration", stop_deceleration)
        self.position = q0.copy()
        self.velocity = np.zeros(n)
        self.acceleration = np.zeros(n)
        self.speed_scaling = 1.0
        self.start_latency = 0.0
        self.start_latency_jitter = 0.0
        self._rng = np.random.default_rng(seed)
        self.set_speed_scaling(speed_scaling)
        self.set_start_latency(start_latency)
        self.set_start_latency_jitter(start_latency_jitter)
        self.start_tolerance = float(start_tolerance)
        self.goal_tolerance = float(goal_tolerance)
        self.goal_time_tolerance = float(goal_time_tolerance)
        self.check_step = float(check_step)
        self._goal = None
        self._stepped = None  # the time of the latest control cycle

    # --- settings -------------------------------------------------------------------------------------------
    def set_speed_scaling(self, scale, now=None):
        """The rate at which the arm runs trajectory time (1 = as planned, 0 = paused), from wall time `now` on
        (`now` is needed while a goal is active)."""
        scale = float(scale)
        if not (math.isfinite(scale) and scale >= 0):
            raise ValueError(f"speed_scaling must be a finite number >= 0, got {scale!r}")
        if scale == self.speed_scaling:
            return
        if self._goal is not None:
            if now is None:
                raise ValueError("set_speed_scaling needs the time `now` while a goal is active")
            self._goal.clock.set_scale(float(now), scale)
        self.speed_scaling = scale

    def set_start_latency(self, latency):
        """Seconds added to the start of every goal accepted from now on."""
        self.start_latency = _setting("start_latency", latency)

    def set_start_latency_jitter(self, jitter):
        """Each goal accepted from now on starts a further uniform random [0, jitter] s late."""
        self.start_latency_jitter = _setting("start_latency_jitter", jitter)

    @property
    def active_handle(self):
        """The handle of the goal being executed (or waiting for its start), else None (also while stopping)."""
        return None if self._goal is None else self._goal.handle

    @property
    def trajectory(self):
        """The Trajectory being executed (or waiting for its start, or the stop under way), else None."""
        return None if self._goal is None else self._goal.trajectory

    # --- goals ----------------------------------------------------------------------------------------------
    def accept(self, handle, goal, now):
        """Validates a FollowJointTrajectory goal received at `now` and makes it the active one. Raises
        GoalRejected (the running goal, if any, goes on); else returns the handle of the goal it replaces (to be
        reported preempted at once: the arm still follows that goal's trajectory until the new start), or None."""
        planned = self.plan(goal, now)
        previous = self.active_handle
        planned.handle = handle
        self._goal = planned
        return previous

    def cancel(self, handle):
        """Stops the arm where it is if `handle` is the active goal; True when it was."""
        if self._goal is None or not (self._goal.handle == handle):
            return False
        self._stop()
        return True

    def stop(self):
        """Stops whatever runs; returns the handle of the goal that was active, or None."""
        return self._stop()

    def _stop(self):
        """The one place the arm stops (cancel, stop): from its state at the latest control cycle, along
        Trajectory.stopping (a goal without a handle, which step() follows and then drops); instantly, where it is,
        with stop_deceleration 0 or at rest."""
        previous = None if self._goal is None else self._goal.handle
        t = self._stepped
        moving = np.abs(self.velocity).max(initial=0.0) > 0 or np.abs(self.acceleration).max(initial=0.0) > 0
        s = self.speed_scaling
        if self.stop_deceleration > 0 and moving and t is not None and s > 0:
            # On the trajectory clock at the speed scaling, like every motion of the arm: in trajectory time the
            # state is (q, v / s, a / s^2) and the limit a_max / s^2, so the wall-clock stop keeps a_max.
            stop = Trajectory.stopping(self.joint_names, (self.position, self.velocity / s, self.acceleration / s ** 2),
                                       t, self.stop_deceleration * self.max_acceleration / s ** 2)
            self._goal = _Goal(stop, t, _TrajectoryClock(t, s), t, math.inf, math.inf, 0.0)
        else:
            self._halt()
        return previous

    def _halt(self):
        self._goal = None
        self.velocity = np.zeros(len(self.joint_names))
        self.acceleration = np.zeros(len(self.joint_names))

    def plan(self, goal, now):
        """The _Goal for a goal received at `now`: its trajectory joined to what the arm is doing (a running goal's
        trajectory, or rest) as JTC joins them, and its tolerances; raises GoalRejected with the matching error
        code."""
        msg = goal.trajectory
        self._check_joint_names([str(name) for name in msg.joint_names])
        path_pos, _ = self._tolerances(goal.path_tolerance, "path_tolerance", self.start_tolerance)
        goal_pos, goal_vel = self._tolerances(goal.goal_tolerance, "goal_tolerance", self.goal_tolerance)
        goal_time = goal.goal_time_tolerance.to_sec()
        if not (math.isfinite(goal_time) and goal_time >= 0):
            raise GoalRejected(INVALID_GOAL, f"goal_time_tolerance must be >= 0, got {goal_time:.9g} s")
        goal_time = goal_time or self.goal_time_tolerance
        try:
            parsed = Trajectory.from_msg(msg)  # the one validator of JointTrajectory messages
        except ValueError as e:
            raise GoalRejected(INVALID_GOAL, f"malformed trajectory: {e}") from None
        times = np.array(parsed.times, dtype=float)
        if times[0] < 0:
            raise GoalRejected(INVALID_GOAL, f"point 0 has a negative time_from_start ({times[0]:.9g} s)")
        stamp = msg.header.stamp.to_sec() or now  # stamp 0: start now
        late = now - stamp
        if late > 0 and times[-1] <= late:
            raise GoalRejected(OLD_HEADER_TIMESTAMP,
                               f"the trajectory ended {late - times[-1]:.3f} s ago (header.stamp {stamp:.3f} + last "
                               f"time_from_start {times[-1]:.3f} s is before now, {now:.3f})")
        parsed = parsed.reordered(self.joint_names)
        start = stamp + self.start_latency + (self._rng.uniform(0.0, self.start_latency_jitter)
                                              if self.start_latency_jitter > 0 else 0.0)

        running = self._goal
        if running is not None and max(start, now) > running.hold_until:
            # The running goal goes on until the new start, on its clock; at a speed scaling the start is where
            # the clock will be at `start` if the scaling stays.
            clock, hold_until, base = running.clock, running.hold_until, running.trajectory
            begin = clock.extrapolated(start)
        else:  # from rest, holding until the start
            clock, hold_until = _TrajectoryClock(start, self.speed_scaling), start
            base = Trajectory(self.joint_names, [0.0], [self.position], now)
            begin = start
        # The goal joins the arm's motion at its latest control cycle: the node runs cycles the OS delayed late,
        # stamped at their own (earlier) times, and every cycle from here on must sample the joined trajectory.
        at = clock.extrapolated(now if self._stepped is None else min(now, self._stepped))
        if begin >= at and times[0] == 0:
            expected = base.sample(begin)
            deviation = np.abs(parsed.positions[0] - expected)
            bad = np.flatnonzero(deviation > path_pos)
            if bad.size:
                j = bad[0]
                raise GoalRejected(INVALID_GOAL,
                                   f"the first point has time_from_start 0 but {self.joint_names[j]} is "
                                   f"{deviation[j]:.6g} rad away from where the arm is then (tolerance "
                                   f"{path_pos[j]:.6g}): give it a time_from_start > 0 to move there from that "
                                   f"state")
        parsed.start_time = begin
        try:
            trajectory = base.followed_by(parsed, at)
        except ValueError as e:
            raise GoalRejected(OLD_HEADER_TIMESTAMP, str(e)) from None
        self._check_limits(trajectory)
        return _Goal(trajectory, begin, clock, hold_until, goal_pos, goal_vel, goal_time)

    def _check_joint_names(self, names):
        """The arm-specific check: the trajectory names each joint of this arm exactly once, in any order."""
        unknown = [n for n in names if n not in self.joint_names]
        if unknown:
            raise GoalRejected(INVALID_JOINTS, f"joints {unknown} are not joints of {self.arm} "
                                               f"({self.joint_names})")
        missing = [n for n in self.joint_names if n not in names]
        if missing:
            raise GoalRejected(INVALID_JOINTS, f"the trajectory lacks joints {missing} of {self.arm}")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise GoalRejected(INVALID_JOINTS, f"joint names repeated: {repeated}")

    def _tolerances(self, entries, field, default_position):
        """Per-joint (position, velocity) tolerances in the arm's joint order: entry > 0 is used, 0 means the
        default (position) or unchecked (velocity), < 0 means unchecked (inf)."""
        n = len(self.joint_names)
        position = np.full(n, default_position)
        velocity = np.full(n, math.inf)
        for entry in entries:
            if entry.name not in self.joint_names:
                raise GoalRejected(INVALID_JOINTS, f"{field} names {entry.name!r}, not a joint of {self.arm}")
            if not _finite([entry.position, entry.velocity, entry.acceleration]):
                raise GoalRejected(INVALID_GOAL, f"{field} of {entry.name} holds a NaN or infinite value")
            j = self.joint_names.index(entry.name)
            if entry.position != 0:
                position[j] = entry.position if entry.position > 0 else math.inf
            if entry.velocity > 0:
                velocity[j] = entry.velocity
        return position, velocity

    def _check_limits(self, trajectory, eps=1e-9):
        """Positions within [lower, upper] and speeds within the velocity limit at every point and on the spline
        every check_step; raises GoalRejected(INVALID_GOAL) naming the first violation."""
        start = trajectory.start_time
        points = np.asarray(trajectory.times, dtype=float)
        rel = np.concatenate([points, np.arange(points[0], points[-1], self.check_step)])
        Q, QD, _ = trajectory.states(start + rel)  # all at once: a goal is answered in about a millisecond
        outside = (Q < self.lower - eps) | (Q > self.upper + eps)
        fast = np.abs(QD) > self.max_velocity * (1 + eps)
        bad = np.flatnonzero(outside.any(axis=1) | fast.any(axis=1))
        if bad.size:  # the first instant that breaks a limit, named
            k = bad[0]
            where = f"point {k}" if k < len(points) else f"t = {rel[k]:.3f} s"
            q, qd = Q[k], QD[k]
            for j in np.flatnonzero(outside[k]):
                raise GoalRejected(INVALID_GOAL, f"{self.joint_names[j]} at {q[j]:.6g} rad ({where} of the executed "
                                                 f"trajectory) is outside its limits [{self.lower[j]:.6g}, "
                                                 f"{self.upper[j]:.6g}]")
            for j in np.flatnonzero(fast[k]):
                raise GoalRejected(INVALID_GOAL, f"{self.joint_names[j]} moves at {qd[j]:.6g} rad/s ({where} of the "
                                                 f"executed trajectory), beyond its velocity limit "
                                                 f"{self.max_velocity[j]:.6g} rad/s")

    # --- the control cycle ----------------------------------------------------------------------------------
    def step(self, now):
        """Advances the arm to wall time `now`. Returns (Feedback or None, Outcome or None); the arm's state is
        then in position / velocity / acceleration."""
        self._stepped = now
        g = self._goal
        if g is None:
            return None, None
        if now < g.hold_until:  # accepted at rest, waiting for its start: hold
            held = (self.position.copy(), self.velocity.copy(), self.acceleration.copy())
            return Feedback(g.handle, self.joint_names, 0.0, held, held), None
        tau = g.clock(now)
        q, qd, qdd = g.trajectory.state(tau)
        s = g.clock.scale
        self.position = np.array(q, dtype=float)
        self.velocity = np.array(qd, dtype=float) * s
        self.acceleration = np.array(qdd, dtype=float) * s * s
        if g.handle is None:  # a stop: no goal to report on; at rest at its end
            if tau >= g.trajectory.end_time:
                self.position = np.asarray(g.trajectory.positions[-1], dtype=float).copy()
                self._halt()
            return None, None
        state = (self.position.copy(), self.velocity.copy(), self.acceleration.copy())
        feedback = Feedback(g.handle, self.joint_names, max(tau - g.start, 0.0), state, state)
        if tau < g.trajectory.end_time:
            return feedback, None
        # At the end: the sim tracks perfectly, so the actual state is the final point.
        if g.end_reached_at is None:
            g.end_reached_at = now
        final = np.asarray(g.trajectory.positions[-1], dtype=float)
        position_error = np.abs(self.position - final)
        ok = bool(np.all(position_error <= g.goal_position_tolerance)
                  and np.all(np.abs(self.velocity) <= g.goal_velocity_tolerance))
        if ok:
            handle = g.handle
            self.position = final.copy()
            self._halt()
            return feedback, Outcome(handle, "succeeded", SUCCESSFUL, "")
        if now - g.end_reached_at > g.goal_time_tolerance:
            handle = g.handle
            self._halt()
            j = int(np.argmax(position_error - g.goal_position_tolerance))
            return feedback, Outcome(handle, "aborted", GOAL_TOLERANCE_VIOLATED,
                                     f"{self.joint_names[j]} is {position_error[j]:.6g} rad from its goal "
                                     f"{g.goal_time_tolerance:.3f} s after the trajectory's end")
        return feedback, None


class SimControllerNode:
    """The ROS face of one SimController (call after rospy.init_node): the action server
    `<arm>_controller/follow_joint_trajectory` and `joint_states`, relative to the node's namespace."""

    def __init__(self, cell, arm):
        import actionlib
        import rospy
        from sensor_msgs.msg import JointState

        from multi_arm_planner.msg import FollowJointTrajectoryAction

        self._rospy = rospy
        self._JointState = JointState
        self.rate = float(rospy.get_param("~rate", 125.0))
        seed = int(rospy.get_param("~seed", 0))
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError(f"~rate must be a positive number, got {self.rate!r}")
        self.controller = SimController(
            cell, arm, initial_positions=rospy.get_param("~initial_positions", None),
            speed_scaling=rospy.get_param("~speed_scaling", 1.0), start_latency=rospy.get_param("~start_latency", 0.0),
            start_tolerance=float(rospy.get_param("~start_tolerance", 1e-3)),
            stop_deceleration=float(rospy.get_param("~stop_deceleration", 1.0)),
            start_latency_jitter=rospy.get_param("~start_latency_jitter", 0.0), seed=seed)
        self.channel = JointStateChannel(rospy.get_param("~tracking_noise", 0.0),
                                         rospy.get_param("~joint_state_drop", 0.0),
                                         rospy.get_param("~joint_state_jitter", 0.0), seed)
        # Written back so the parameter cache (re-read every cycle) sees them, and changes, from the start.
        rospy.set_param("~speed_scaling", self.controller.speed_scaling)
        rospy.set_param("~start_latency", self.controller.start_latency)
        rospy.set_param("~start_latency_jitter", self.controller.start_latency_jitter)
        rospy.set_param("~tracking_noise", self.channel.tracking_noise)
        rospy.set_param("~joint_state_drop", self.channel.drop)
        rospy.set_param("~joint_state_jitter", self.channel.jitter)
        self._bad_params = set()
        self._publisher = rospy.Publisher("joint_states", JointState, queue_size=50)
        # As ur_robot_driver publishes it (std_msgs/Float64, latched), on every change.
        from std_msgs.msg import Float64
        self._Float64 = Float64
        self._scaling_publisher = rospy.Publisher(f"{arm}_controller/speed_scaling_factor", Float64, queue_size=1,
                                                  latch=True)
        self._scaling_publisher.publish(Float64(self.controller.speed_scaling))
        self._published_scaling = self.controller.speed_scaling
        self._server = actionlib.ActionServer(f"{arm}_controller/follow_joint_trajectory", FollowJointTrajectoryAction,
                                              self._on_goal, self._on_cancel, auto_start=False)
        self._lock = self._server.lock  # actionlib calls our callbacks holding it; the control cycle takes it too
        self._server.start()
        rospy.loginfo("sim_controller %s: %s at %.0f Hz, joints %s", arm, self._server.ns, self.rate,
                      self.controller.joint_names)

    # Cycles the OS delayed by less than this are made up at once (stamped at their own grid times); a longer
    # stall is skipped.
    MAX_CATCH_UP = 0.25

    def spin(self):
        """The control loop, on a fixed grid of 1/rate s (integer nanoseconds, so it never drifts). Like a real
        arm's controller, which keeps its clock while the PC that receives its states stalls, cycles that the
        OS delayed (this machine's VM pauses for up to ~0.1 s now and then) are run late, each stamped with and
        sampled at its own grid time, so the published rate averages ~rate and every message's stamp is the
        time its state belongs to (never in the future)."""
        rospy = self._rospy
        period = int(round(1e9 / self.rate))
        tick = rospy.Time.now().to_nsec()
        launcher = os.getppid()
        # rospy's SIGINT/SIGTERM handler shuts the node down from inside whatever the main thread is doing; at
        # 125 Hz that is often a publish holding its connection's lock, which the shutdown then waits for: nodes
        # hung so after test runs, orphaned. Here a signal only sets a flag, and the loop shuts down between cycles.
        signalled = []
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                signal.signal(number, lambda received, _frame: signalled.append(received))
        while not rospy.is_shutdown():
            if signalled:
                rospy.signal_shutdown(f"signal {signal.Signals(signalled[0]).name}")
                break
            if os.getppid() != launcher:  # killed outright, the launcher could not stop us: do not run on orphaned
                rospy.signal_shutdown("the process that launched this controller is gone")
                break
            now = rospy.Time.now().to_nsec()
            if now < tick - 2 * period or now - tick > self.MAX_CATCH_UP * 1e9:
                tick = now  # the clock jumped (backwards, or a long stall): restart the grid
            while tick <= now:
                self.cycle(rospy.Time(0, tick))
                tick += period
            try:
                rospy.sleep(rospy.Duration(0, tick - rospy.Time.now().to_nsec()))
            except rospy.ROSInterruptException:
                break
            except rospy.ROSTimeMovedBackwardsException:
                tick = rospy.Time.now().to_nsec()

    def cycle(self, stamp=None):
        """One control cycle at `stamp` (rospy.Time; default now): step, publish joint_states and feedback."""
        rospy = self._rospy
        stamp = rospy.Time.now() if stamp is None else stamp
        now = stamp.to_sec()
        with self._lock:
            self._read_params(now)
            feedback, outcome = self.controller.step(now)
            c = self.controller
            for measured, positions, velocities in self.channel.push(now, c.position, c.velocity):
                js = self._JointState()
                js.header.stamp = rospy.Time.from_sec(measured) if measured != now else stamp
                js.name = list(c.joint_names)
                js.position = positions.tolist()
                js.velocity = velocities.tolist()
                self._publisher.publish(js)
            if feedback is not None:
                feedback.handle.publish_feedback(self._feedback_msg(stamp, feedback))
            if outcome is not None:
                self._finish(outcome)

    def _read_params(self, now, names=None):
        """Applies the re-readable settings `names` (default: every one) from the parameter cache."""
        setters = {"speed_scaling": lambda v: self.controller.set_speed_scaling(v, now),
                   "start_latency": self.controller.set_start_latency,
                   "start_latency_jitter": self.controller.set_start_latency_jitter,
                   "tracking_noise": self.channel.set_tracking_noise, "joint_state_drop": self.channel.set_drop,
                   "joint_state_jitter": self.channel.set_jitter}
        for name in names or setters:
            setter = setters[name]
            value = self._rospy.get_param_cached("~" + name, None)
            try:
                setter(value)
                self._bad_params.discard(name)
                if name == "speed_scaling" and self.controller.speed_scaling != self._published_scaling:
                    self._published_scaling = self.controller.speed_scaling
                    self._scaling_publisher.publish(self._Float64(self._published_scaling))
            except (TypeError, ValueError) as e:
                if name not in self._bad_params:  # say it once, keep the last good value
                    self._bad_params.add(name)
                    self._rospy.logwarn("sim_controller %s: ignoring ~%s: %s", self.controller.arm, name, e)

    def _feedback_msg(self, stamp, feedback):
        from trajectory_msgs.msg import JointTrajectoryPoint

        from multi_arm_planner.msg import FollowJointTrajectoryFeedback

        def point(state):
            return JointTrajectoryPoint(positions=state[0].tolist(), velocities=state[1].tolist(),
                                        accelerations=state[2].tolist(),
                                        time_from_start=self._rospy.Duration.from_sec(feedback.time_from_start))

        msg = FollowJointTrajectoryFeedback()
        msg.header.stamp = stamp
        msg.joint_names = list(feedback.joint_names)
        msg.desired = point(feedback.desired)
        msg.actual = point(feedback.actual)
        msg.error = point(tuple(d - a for d, a in zip(feedback.desired, feedback.actual)))
        return msg

    @staticmethod
    def _result(code, text):
        from multi_arm_planner.msg import FollowJointTrajectoryResult

        return FollowJointTrajectoryResult(error_code=code, error_string=text)

    def _finish(self, outcome):
        result = self._result(outcome.error_code, outcome.error_string)
        if outcome.status == "succeeded":
            outcome.handle.set_succeeded(result, "trajectory executed")
        else:
            self._rospy.logwarn("sim_controller %s: goal aborted: %s", self.controller.arm, outcome.error_string)
            outcome.handle.set_aborted(result, outcome.error_string)

    def _on_goal(self, handle):
        now = self._rospy.Time.now().to_sec()
        with self._lock:
            # Speed scaling changes on the control cycle's clock only.
            self._read_params(now, ["start_latency", "start_latency_jitter"])
            try:
                previous = self.controller.accept(handle, handle.get_goal(), now)
            except Exception as e:  # noqa: BLE001 -- a goal we cannot read must still get an answer
                if not isinstance(e, GoalRejected):
                    e = GoalRejected(INVALID_GOAL, f"cannot execute the goal: {type(e).__name__}: {e}")
                self._rospy.logwarn("sim_controller %s: goal rejected: %s", self.controller.arm, e.message)
                handle.set_rejected(self._result(e.code, e.message), e.message)
                return
            if previous is not None:
                text = "preempted by a newer goal: the arm follows this one until the newer one's start"
                previous.set_canceled(self._result(SUCCESSFUL, text), text)
            handle.set_accepted("")

    def _on_cancel(self, handle):
        with self._lock:
            if self.controller.cancel(handle):
                text = "canceled: the arm stops, decelerating within its limits"
                handle.set_canceled(self._result(SUCCESSFUL, text), text)


def load_cell(config=None):
    """The Cell of a configuration file (default: the package's config/two_arms.yaml)."""
    return load_for_node("sim_controller", config)

