"""The Commander's waiting queue (paper II-C): poses ordered by priority (higher first, first come first among
equals), each with retries; when a pose's retries run out it is discarded at priority 0, otherwise its priority
drops by one and its retries reset. Thread safe. ROS-free: a goal is any object; the queue keeps its bookkeeping."""

import bisect
import itertools
import threading


class Goal:
    """One received goal and its fate. `outcome` is set once: reached, rejected, discarded, cleared or expired."""

    _ids = itertools.count(1)

    def __init__(self, pose, assign_to, priority, retries, received):
        self.id = next(Goal._ids)
        self.pose = pose
        self.assign_to = assign_to
        self.priority = int(priority)
        self.retries = int(retries)
        self.received = float(received)
        self.outcome = ""
        self.reason = ""
        self.arm = ""          # the arm that took it (last attempt)
        self.attempts = 0
        self.unfit = {}        # arm -> why that arm can never reach this pose
        self.reason_code = ""  # why the last attempt failed, machine-readable
        self.waiting_for = {}  # arm -> what must change before that arm tries it again (Commander._ready)
        self.min_estimate = 0.0  # seconds the next attempt's planning estimate gets at least (a rework ran out)
        self.planned_against = None  # the cell's motions as its current planning attempt found them (Commander)
        self.make_way_tries = 0  # make-way moves home for it that failed to be planned
        self.planning_started = 0.0
        self.msg = None        # the GoalPose as received
        self.reach = {}        # arm -> s of its fastest move from home to the pose (inf: out of its reach), cached

    def describe(self):
        where = f" at {[round(float(v), 4) for v in self.pose[:3, 3]]}" if self.pose is not None else ""
        return f"goal {self.id} (priority {self.priority}, {self.assign_to or 'any arm'}){where}"


class GoalQueue:
    def __init__(self, retries=5, capacity=1000):
        if retries < 1 or capacity < 1:
            raise ValueError("retries and capacity must be at least 1")
        self.default_retries = int(retries)
        self.capacity = int(capacity)
        # (-priority, sequence, goal), kept sorted: higher priority first, then older first. Inserting by bisection
        # keeps a put cheap when a burst of goals arrives at a full-sized queue.
        self._items = []
        self._seq = itertools.count()
        self._lock = threading.Lock()

    def __len__(self):
        with self._lock:
            return len(self._items)

    def full(self):
        with self._lock:
            return len(self._items) >= self.capacity

    def new_goal(self, pose, assign_to, priority, now):
        return Goal(pose, assign_to, priority, self.default_retries, now)

    def put(self, goal):
        """Queues a goal; False (and the goal untouched) when the queue is full."""
        with self._lock:
            if len(self._items) >= self.capacity:
                return False
            # Sequences are unique, so tuples never compare their goals.
            bisect.insort(self._items, (-goal.priority, next(self._seq), goal))
            return True

    def take(self, accept):
        """Removes and returns the first goal (in priority order) for which accept(goal) is true, or None. A goal
        waiting for a busy arm is skipped, not blocking goals another arm could take."""
        with self._lock:
            for i, (_, _, goal) in enumerate(self._items):
                if accept(goal):
                    del self._items[i]
                    return goal
        return None

    def remove(self, goal):
        """Takes `goal` out of the queue; False when it is not there (any more)."""
        with self._lock:
            for i, (_, _, g) in enumerate(self._items):
                if g is goal:
                    del self._items[i]
                    return True
        return False

    def retry(self, goal, reason):
        """A failed attempt: requeued with one retry less, or with lower priority and fresh retries, or discarded
        (returns False) when its retries are spent at priority 0."""
        goal.retries -= 1
        goal.reason = reason
        if goal.retries <= 0:
            if goal.priority <= 0:
                goal.outcome = "discarded"
                return False
            goal.priority -= 1
            goal.retries = self.default_retries
        if not self.put(goal):
            goal.outcome = "rejected"
            goal.reason = "queue full on retry"
            return False
        return True

    def clear(self):
        """Empties the queue; returns the cleared goals (outcome 'cleared')."""
        with self._lock:
            goals = [g for _, _, g in self._items]
            self._items.clear()
        for g in goals:
            g.outcome = "cleared"
        return goals

    def expire(self, now, timeout):
        """Removes goals that waited longer than `timeout` seconds since received; returns them ('expired')."""
        if timeout <= 0:
            return []
        with self._lock:
            old = [e for e in self._items if now - e[2].received > timeout]
            self._items = [e for e in self._items if now - e[2].received <= timeout]
        for _, _, g in old:
            g.outcome = "expired"
            g.reason = f"waited more than {timeout:g} s in the queue"
        return [g for _, _, g in old]

    def snapshot(self):
        """The waiting goals in priority order."""
        with self._lock:
            return [g for _, _, g in self._items]
