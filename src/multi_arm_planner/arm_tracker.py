"""One arm as the commander tracks it (the state of the paper's GroupCommander), ROS-free.

Fed with the arm's joint states, whether its controller's action server is up, the goals its controller runs that
someone else sent, and what the commander commits, sends and hears back, it answers what the arm is doing and
where it will be: `status` (idle, planning, waiting, moving, unavailable), whether its timing can be planned
against (`position_known`), and the motion the other arms must plan against (`motion`). Times are seconds on the
cell's clock, from the `clock` callable. Thread safe: every method takes the tracker's lock.

The commander may commit an arm's next motion while the current one runs (it starts where and when the current one
ends): the committed motions form a queue, executed in order; the head is the one being executed.

`group_commander.GroupCommander` is the thin actionlib adapter around it."""

import threading

import numpy as np

from .trajectory import concatenate

HOLD_TOLERANCE = 0.05  # rad: a measured state this close to the held point is that point, arriving late
OVERDUE_TOLERANCE = 0.05  # s past a trajectory's end before an arm still executing it counts as overdue
# s after a stop's predicted end until the arm counts as at rest: the cancel reaches the controller a little after
# the stop was decided, so the arm comes to rest a little later (and further on) than predicted.
SETTLE_TIME = 0.1
STATUSES = ("idle", "planning", "waiting", "moving", "unavailable")


class ArmTracker:
    def __init__(self, name, home, clock, state_timeout=1.0):
        self.name = name
        self.clock = clock
        self.state_timeout = float(state_timeout)
        self._home = np.asarray(home, dtype=float).copy()
        self._lock = threading.RLock()
        self._q = None            # the latest joint state ...
        self._q_arrival = -np.inf  # ... when it arrived (freshness) ...
        self._q_time = 0.0        # ... and when it was true: its stamp (progress along a trajectory)
        self._server = False      # the controller's action server answers
        self._foreign = ()        # running goals someone else sent (e.g. a commander before a restart)
        self._speed_scaling = 1.0  # the controller's speed scaling, as it reports it (1 when it does not)
        self._planning = False
        self._queue = []          # committed motions not finished yet: [trajectory, tag, sent], the head first
        self._started = False     # the head's start time has come and been reported
        self._late = False        # the head fell behind its plan: its timing is not to be trusted
        self._hold = None         # where the controller holds the arm after a motion that succeeded
        self._stop_reason = ""
        self._stop_motion = None  # how the arm stops when the running motion is stopped as requested ...
        self._settling = None     # ... and, once the controller has given it up, how it is still coming to rest

    # --- inputs ---------------------------------------------------------------------------------------------
    def on_joint_state(self, q, stamp):
        """A joint state of this arm (its joints in order), true at `stamp` (0: unknown, taken as now)."""
        with self._lock:
            self._q = np.asarray(q, dtype=float).copy()
            self._q_arrival = self.clock()
            # A loaded machine delivers joint states late; the stamp says when the arm was there.
            self._q_time = float(stamp) or self._q_arrival

    def on_speed_scaling(self, factor):
        """The controller's speed scaling (UR's speed_scaling_factor): the rate its trajectories run at now."""
        with self._lock:
            self._speed_scaling = float(factor)

    def speed_scaling(self):
        with self._lock:
            return self._speed_scaling

    def on_server(self, up):
        with self._lock:
            self._server = bool(up)

    def on_foreign_goals(self, goal_ids):
        """The ids of running goals this commander did not send; returns 'began', 'ended' or '' (a change)."""
        goal_ids = tuple(goal_ids)
        with self._lock:
            change = "began" if goal_ids and not self._foreign else "ended" if self._foreign and not goal_ids else ""
            self._foreign = goal_ids
        return change

    def set_planning(self, planning):
        with self._lock:
            self._planning = bool(planning)

    def commit(self, trajectory, tag=None):
        """The commander committed `trajectory` (`tag`: what it is for, returned with it): it is executed after
        the motions committed before it, and from now on it is what the others plan against."""
        with self._lock:
            if not self._queue:
                self._hold = None
                self._started = self._late = False
                self._stop_reason = ""
                self._stop_motion = self._settling = None
            self._queue.append([trajectory, tag, False])

    def retime(self, trajectory):
        """The arm is late: `trajectory` is its real progress from now on; until this motion ends nobody plans
        against it anew. Motions committed after it relied on its timing: they are dropped, [(trajectory, tag)]
        returned."""
        with self._lock:
            if not self._queue:
                return []
            self._queue[0][0] = trajectory
            self._late = True
            return self.drop_after_head()

    def postpone(self, trajectory):
        """The head motion, not yet sent, starts later: `trajectory` is it shifted in time. The motions committed
        after it relied on its old end: they are dropped, [(trajectory, tag)] returned."""
        with self._lock:
            if not self._queue:
                return []
            self._queue[0][0] = trajectory
            return self.drop_after_head()

    def drop_after_head(self):
        """Drops the motions committed after the head (its timing changed): [(trajectory, tag)]."""
        with self._lock:
            dropped, self._queue[1:] = self._queue[1:], []
            return [tuple(m[:2]) for m in dropped]

    def request_stop(self, reason, stopping=None):
        """Marks the running motion as stopped for `reason`; False when nothing runs. `stopping`: the trajectory
        along which the arm decelerates to rest (Trajectory.stopping), if it is moving: a controller reports the
        cancel at once, but the arm goes on moving along it, and the others must plan against that, and this arm
        must not plan from where it passes."""
        with self._lock:
            if not self._queue:
                return False
            self._stop_reason = reason
            if stopping is not None and len(stopping.times) > 1:
                self._stop_motion = stopping
            return True

    def stop_reason(self):
        with self._lock:
            return self._stop_reason

    def finish(self, ok):
        """The controller is done with the head motion: on success the arm rests at its last point (the
        controller holds it exactly) until the next one starts; otherwise the arm stays where it is, and the motions
        committed after it are dropped (they start where it would have ended). Returns the dropped ones,
        [(trajectory, tag)]."""
        with self._lock:
            if not self._queue:
                return []
            head = self._queue.pop(0)[0]
            dropped = []
            if ok:
                self._hold = np.array(head.positions[-1], dtype=float)
            else:
                dropped, self._queue = [tuple(m[:2]) for m in self._queue], []
                self._settling = self._stop_motion
            self._started = self._late = False
            self._stop_reason = ""
            self._stop_motion = None
            return dropped

    def settling(self):
        """True while a stopped arm is still coming to rest: until a joint state measured SETTLE_TIME after its
        stop's predicted end has arrived. Until then it takes no new motion (it would be planned from a state the
        arm passes through, at rest, while the arm moves)."""
        with self._lock:
            if self._settling is None or self._queue:
                return False
            if self._q_time < self._settling.end_time + SETTLE_TIME:
                return True
            self._settling = None
            return False

    def start_due(self):
        """True once per motion, when the head trajectory, sent, reaches its start time (the arm starts moving). Not
        before it is sent: until then its start may still move later (ArmTracker.postpone)."""
        with self._lock:
            if self._queue and self._queue[0][2] and not self._started and \
                    self.clock() >= self._queue[0][0].start_time:
                self._started = True
                return True
            return False

    # --- queries --------------------------------------------------------------------------------------------
    def has_state(self):
        with self._lock:
            return self._q is not None

    def available(self):
        """Fresh joint states, the action server up and no motion someone else sent. Fresh: arrived, and measured
        (stamped), within the state timeout: a link that returns first delivers the states it held back (TCP replays
        them), and an arm whose controller was lost may have moved since; planned from such a past, its goal is
        refused (its start is not where the arm is), retry after retry."""
        with self._lock:
            now = self.clock()
            fresh = self._q is not None and now - self._q_arrival < self.state_timeout and \
                now - self._q_time < self.state_timeout
            return fresh and self._server and not self._foreign

    def silent_for(self):
        """Seconds since the latest joint state arrived."""
        with self._lock:
            return self.clock() - self._q_arrival

    def status(self):
        """idle, planning, waiting (a committed motion not started yet), moving (sent, from its start time until
        the controller reports its end) or unavailable."""
        with self._lock:
            if self._queue:
                head = self._queue[0]
                return "moving" if head[2] and self.clock() >= head[0].start_time else "waiting"
            if not self.available():
                return "unavailable"
            if self.settling():
                return "moving"
            return "planning" if self._planning else "idle"

    def executing(self):
        with self._lock:
            return bool(self._queue)

    def queued(self):
        """How many committed motions are not finished (the executing one included)."""
        with self._lock:
            return len(self._queue)

    def busy(self):
        with self._lock:
            return bool(self._queue) or not self.available() or self.settling()

    def overdue(self):
        """True while the arm is still executing after its trajectory should have ended (it started late or runs
        slow): until the controller reports, nobody knows where along its path it is."""
        with self._lock:
            return bool(self._queue) and self.clock() > self._queue[0][0].end_time + OVERDUE_TOLERANCE

    def position_known(self):
        """False while nobody can say where along its path the arm will be: a motion this commander did not send
        runs, the running motion fell behind its plan (re-timed: its timing is a guess), or the arm runs past its
        trajectory's end. An arm whose controller died counts as known: it stays where it was last seen."""
        with self._lock:
            return not self._foreign and not (self._queue and self._late) and not self.overdue()

    def measured(self):
        """(the latest measured joints, the time they were measured: the joint state's stamp), or (None, 0)."""
        with self._lock:
            return (None if self._q is None else self._q.copy()), self._q_time

    def executing_trajectory(self):
        """The head committed trajectory (being executed, or about to be sent), else None."""
        with self._lock:
            return self._queue[0][0] if self._queue else None

    def head(self):
        """(trajectory, tag) of the head motion, or None."""
        with self._lock:
            return tuple(self._queue[0][:2]) if self._queue else None

    def mark_sent(self):
        """The head motion's goal is on its way to the controller."""
        with self._lock:
            if self._queue:
                self._queue[0][2] = True

    def head_sent(self):
        with self._lock:
            return bool(self._queue) and self._queue[0][2]

    def next_motion(self):
        """The motion committed after the head while the head's goal is with the controller (it can be sent only
        once the controller has reported the head's end), else None."""
        with self._lock:
            return self._queue[1][0] if len(self._queue) >= 2 and self._queue[0][2] else None

    def horizon(self):
        """Where and when the arm is free for a new motion: (joints, time) at the end of its last committed motion,
        or (where it is, None) when nothing is committed."""
        with self._lock:
            if self._queue:
                last = self._queue[-1][0]
                return np.array(last.positions[-1], dtype=float), last.end_time
            return self.joints(), None

    def joints(self):
        """Where the arm is. After a successful motion the controller holds its last point exactly; the latest
        joint state may be a few milliseconds older than that (still arriving), so the held point is the truth
        unless the measured state has left it."""
        with self._lock:
            if self._q is None:
                raise RuntimeError(f"{self.name}: no joint state received yet")
            if self._hold is not None and float(np.abs(self._q - self._hold).max()) < HOLD_TOLERANCE:
                return self._hold.copy()
            return self._q.copy()

    def motion(self):
        """What the other arms must plan against: the committed trajectories, one after the other (the arm holds
        between them), until the last ends; then where the arm is (home until a joint state has been heard)."""
        with self._lock:
            now = self.clock()
            pending = [m[0] for m in self._queue if m[0].end_time > now]
            if pending:
                return pending[0] if len(pending) == 1 else concatenate(pending)
            if self.settling() and self._settling.end_time > now:
                return self._settling
            return self.joints() if self._q is not None else self._home.copy()
