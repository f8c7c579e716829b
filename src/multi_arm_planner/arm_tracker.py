"""One arm as the commander tracks it (the state of the paper's GroupCommander), ROS-free.

Fed with the arm's joint states, whether its controller's action server is up, the goals its controller runs that
someone else sent, and what the commander commits, sends and hears back, it answers what the arm is doing and
where it will be: `status` (idle, planning, waiting, moving, unavailable), whether its timing can be planned
against (`position_known`), and the motion the other arms must plan against (`motion`). Times are seconds on the
cell's clock, from the `clock` callable. Thread safe: every method takes the tracker's lock.

`group_commander.GroupCommander` is the thin actionlib adapter around it."""

import threading

import numpy as np

HOLD_TOLERANCE = 0.05  # rad: a measured state this close to the held point is that point, arriving late
OVERDUE_TOLERANCE = 0.05  # s past a trajectory's end before an arm still executing it counts as overdue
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
        self._planning = False
        self._trajectory = None   # the committed (and then executed) trajectory
        self._executing = False
        self._started = False     # its start time has come and been reported
        self._late = False        # the running motion fell behind its plan: its timing is not to be trusted
        self._hold = None         # where the controller holds the arm after a motion that succeeded
        self._stop_reason = ""

    # --- inputs ---------------------------------------------------------------------------------------------
    def on_joint_state(self, q, stamp):
        """A joint state of this arm (its joints in order), true at `stamp` (0: unknown, taken as now)."""
        with self._lock:
            self._q = np.asarray(q, dtype=float).copy()
            self._q_arrival = self.clock()
            # A loaded machine delivers joint states late; the stamp says when the arm was there.
            self._q_time = float(stamp) or self._q_arrival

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

    def commit(self, trajectory):
        """The commander committed `trajectory`: from now on it is what the others plan against."""
        with self._lock:
            self._hold = None
            self._trajectory = trajectory
            self._executing = True
            self._started = False
            self._late = False
            self._stop_reason = ""

    def retime(self, trajectory):
        """The arm is late: `trajectory` is its real progress from now on; until this motion ends nobody plans
        against it anew."""
        with self._lock:
            if self._executing:
                self._trajectory = trajectory
                self._late = True

    def request_stop(self, reason):
        """Marks the running motion as stopped for `reason`; False when nothing runs."""
        with self._lock:
            if not self._executing:
                return False
            self._stop_reason = reason
            return True

    def stop_reason(self):
        with self._lock:
            return self._stop_reason

    def finish(self, ok):
        """The controller is done with the motion: on success the arm rests at its last point (the controller
        holds it exactly); otherwise the arm stays where it is, and nobody plans against a motion that will not
        happen any more."""
        with self._lock:
            if ok and self._trajectory is not None:
                self._hold = np.array(self._trajectory.positions[-1], dtype=float)
            if not ok:
                self._trajectory = None
            self._executing = self._late = self._started = False

    def start_due(self):
        """True once, when the executing trajectory's start time has come (the arm starts moving)."""
        with self._lock:
            if self._executing and not self._started and self.clock() >= self._trajectory.start_time:
                self._started = True
                return True
            return False

    # --- queries --------------------------------------------------------------------------------------------
    def has_state(self):
        with self._lock:
            return self._q is not None

    def available(self):
        """Fresh joint states, the action server up and no motion someone else sent."""
        with self._lock:
            fresh = self._q is not None and self.clock() - self._q_arrival < self.state_timeout
            return fresh and self._server and not self._foreign

    def silent_for(self):
        """Seconds since the latest joint state arrived."""
        with self._lock:
            return self.clock() - self._q_arrival

    def status(self):
        """idle, planning, waiting (a committed motion not started yet), moving (from its start time until the
        controller reports its end) or unavailable."""
        with self._lock:
            if self._executing:
                return "moving" if self.clock() >= self._trajectory.start_time else "waiting"
            if not self.available():
                return "unavailable"
            return "planning" if self._planning else "idle"

    def executing(self):
        with self._lock:
            return self._executing

    def busy(self):
        with self._lock:
            return self._executing or not self.available()

    def overdue(self):
        """True while the arm is still executing after its trajectory should have ended (it started late or runs
        slow): until the controller reports, nobody knows where along its path it is."""
        with self._lock:
            return self._executing and self.clock() > self._trajectory.end_time + OVERDUE_TOLERANCE

    def position_known(self):
        """False while nobody can say where along its path the arm will be: a motion this commander did not send
        runs, the running motion fell behind its plan (re-timed: its timing is a guess), or the arm runs past its
        trajectory's end. An arm whose controller died counts as known: it stays where it was last seen."""
        with self._lock:
            return not self._foreign and not (self._executing and self._late) and not self.overdue()

    def measured(self):
        """(the latest measured joints, the time they were measured: the joint state's stamp), or (None, 0)."""
        with self._lock:
            return (None if self._q is None else self._q.copy()), self._q_time

    def executing_trajectory(self):
        """The committed trajectory while it is being executed, else None."""
        with self._lock:
            return self._trajectory if self._executing else None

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
        """What the other arms must plan against: the committed trajectory until it ends, then where the arm is
        (home until a joint state has been heard)."""
        with self._lock:
            if self._trajectory is not None and self._trajectory.end_time > self.clock():
                return self._trajectory
            return self.joints() if self._q is not None else self._home.copy()
