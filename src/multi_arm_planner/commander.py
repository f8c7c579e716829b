"""The paper's Commander (II-C): Dispatch (Fig. 2) and SelectGroup over GroupCommanders, concurrently.

ROS-free: groups are objects with `name`, `busy()`, `position_known()` (False while nobody can say where along
its path the arm will be), `joints()`, `measured()` ((joints, time seen)), `motion()` (the committed Trajectory, or
the joints when the arm rests), `executing_trajectory()`, `commit(trajectory)`, `execute(trajectory, on_sent)`
(blocking; calls on_sent() once the goal is sent; returns (ok, reason)), `retime(trajectory)` and `stop(reason)`.
One worker thread per arm takes goals from the shared queue, so both arms plan and move at once and a goal waiting
for a busy arm never blocks goals the other arm could take.

Concurrency rule: `_commit_lock` guards every arm's committed motion and `_version`. Planning runs outside it on a
snapshot; the commit re-checks the plan if anything was committed meanwhile, so two plans are never both
committed against a stale view of each other."""

import random
import threading
import time

import numpy as np

from .execution_monitor import LAG_TOLERANCE, ExecutionMonitor, endangered
from .planner import Planner
from .trajectory import Trajectory

# Naive-plan errors that no waiting can cure: the arm cannot reach the pose at all (the other arms do not matter).
PERMANENT_ERRORS = ("unreachable", "outside_limits", "goal_in_collision")
# Failures an idle arm parked in the way can cure by going home.
BLOCKED_ERRORS = ("goal_blocked", "rework_failed")
# A refused goal is tried again once anything is committed, or after this many seconds (and after the other arms'
# committed motions have ended): retrying against an unchanged cell only spends its retries.
RETRY_PAUSE = 0.5
HOME_TOLERANCE = 1e-3  # rad: an arm this close to home is home
WATCH_PERIOD = 0.02    # s between checks of the executing arms' progress


class Commander:
    def __init__(self, cell, groups, planner, queue, clock, log=None, rng=None, on_outcome=None, send_lead=0.1,
                 on_commit=None, on_refused=None, make_way=True, lag_tolerance=LAG_TOLERANCE):
        """`on_commit(arm, goal, trajectory, plan_result)` after each commit (goal None: a make-way move home) and
        `on_refused(arm, goal, reason)` after each failed attempt observe the commander (visualization, recording);
        they must not block."""
        self.cell = cell
        self.groups = {g.name: g for g in groups}
        self.planner = planner if isinstance(planner, Planner) else Planner(cell, planner)
        self.queue = queue
        self.clock = clock
        self.log = log or (lambda level, msg: None)
        self.rng = rng or random.Random()
        self.on_outcome = on_outcome or (lambda goal: None)
        self.on_commit = on_commit or (lambda arm, goal, trajectory, result: None)
        self.on_refused = on_refused or (lambda arm, goal, reason: None)
        self.send_lead = float(send_lead)  # seconds a committed trajectory's start must leave for sending it
        self._commit_lock = threading.Lock()
        self._version = 0
        self._wake = threading.Condition()
        self._stop = False
        self._threads = []
        self.current = {name: None for name in self.groups}  # goal each arm works on
        self.make_way = bool(make_way)  # an idle arm parked in another arm's way goes home
        self._make_way = set()          # arms asked to do so
        self.monitor = ExecutionMonitor(lag_tolerance)
        self.reworks = 0

    # --- goals in -----------------------------------------------------------------------------------
    def submit(self, pose, assign_to="", priority=0):
        """Queues a goal (a 4x4 tool pose in the cell frame); returns it. A full queue rejects it with a reason."""
        goal = self.queue.new_goal(pose, assign_to, priority, self.clock())
        if assign_to and assign_to not in self.groups:
            return self.finish(goal, "rejected", f"unknown arm {assign_to!r} (known: {', '.join(self.groups)})")
        if not self.queue.put(goal):
            return self.finish(goal, "rejected", f"queue full ({self.queue.capacity} goals waiting)")
        self.log("info", f"queued {goal.describe()}")
        self._notify()
        return goal

    def clear(self):
        goals = self.queue.clear()
        for goal in goals:
            self.finish(goal, "cleared", "queue cleared", log=False)
        if goals:  # one line, not one per goal: a queue of a thousand is cleared at once
            self.log("warn", f"queue cleared: {len(goals)} goal(s), ids {', '.join(str(g.id) for g in goals[:20])}"
                             + (" ..." if len(goals) > 20 else ""))

    def environment_changed(self, cell):
        """The environment changed: plan in `cell` from now on; commits of plans made before re-check."""
        with self._commit_lock:
            self.cell = cell
            self.planner.cell = cell
            self._version += 1

    # --- workers ------------------------------------------------------------------------------------
    def start(self):
        for name in self.groups:
            t = threading.Thread(target=self._work, args=(name,), name=f"commander-{name}", daemon=True)
            t.start()
            self._threads.append(t)
        t = threading.Thread(target=self._watch, name="commander-progress", daemon=True)
        t.start()
        self._threads.append(t)

    def stop(self):
        self._stop = True
        self._notify()
        for t in self._threads:
            t.join(timeout=5.0)

    def _notify(self):
        with self._wake:
            self._wake.notify_all()

    def free_arms(self):
        return [n for n, g in self.groups.items() if not g.busy() and self.current[n] is None]

    def select_group(self, goal, arm, free=None):
        """SelectGroup seen from a free arm: an assigned goal only by its arm; an any-arm goal by this arm when it
        is free — among several free arms one at random, so both do not race for it. `free`: free_arms(), when
        the caller asks for many goals at once."""
        if goal.assign_to:
            return goal.assign_to == arm
        if arm in goal.unfit:
            return False
        free = [n for n in (self.free_arms() if free is None else free) if n not in goal.unfit]
        return arm in free and (len(free) == 1 or self.rng.choice(free) == arm)

    def _ready(self, goal):
        """A refused goal waits until the cell has changed (a commit) or its pause is over."""
        return goal.retry_version != self._version or self.clock() >= goal.retry_after

    def _work(self, arm):
        group = self.groups[arm]
        while not self._stop:
            goal = None
            # An arm whose position along its path nobody can tell is nothing to plan against: wait for it.
            others_known = all(g.position_known() for n, g in self.groups.items() if n != arm)
            if not group.busy() and others_known:
                free = self.free_arms()
                goal = self.queue.take(lambda g: self._ready(g) and self.select_group(g, arm, free))
                if goal is None and arm in self._make_way:
                    self._make_way.discard(arm)
                    self._go_home(arm)
                    continue
            if goal is None:
                with self._wake:
                    self._wake.wait(timeout=0.05)
                continue
            self.current[arm] = goal
            try:
                self.dispatch(goal, arm)
            except Exception as e:  # a bug must not kill the arm's worker: the goal fails with the reason
                self.log("error", f"{arm}: dispatch of goal {goal.id} raised {e!r}")
                self._retry(goal, f"internal error: {e}")
            finally:
                self.current[arm] = None
                self._notify()

    # --- Dispatch (Fig. 2) --------------------------------------------------------------------------
    def dispatch(self, goal, arm):
        goal.arm, goal.attempts = arm, goal.attempts + 1
        goal.planning_started = self.clock()
        trajectory, result, failure, error = self._plan_and_commit(arm, goal.pose, goal.planning_started,
                                                                   goal.min_estimate)
        if trajectory is None and error in PERMANENT_ERRORS:
            return self._unfit(goal, arm, failure)
        if trajectory is None:
            if error == "rework_failed":  # its deadline is the estimate: give the next attempt twice the time
                goal.min_estimate = min(2.0 * max(result.estimate, goal.min_estimate), self.planner.budget)
            if error in BLOCKED_ERRORS:
                self._ask_to_make_way(arm, goal)
            # An overrun is a matter of timing, not of the cell: try again at once.
            return self._retry(goal, failure, pause=error != "overrun")

        def sent():
            self.log("info", f"{arm}: goal {goal.id} planned in {result.planning_time * 1e3:.1f} ms, "
                             f"{result.reworks} rework(s), starts in {trajectory.start_time - self.clock():.3f} s")
            self.on_commit(arm, goal, trajectory, result)
        ok, reason = self.groups[arm].execute(trajectory, on_sent=sent)
        if ok:
            return self.finish(goal, "reached", "")
        return self._retry(goal, f"execution failed: {reason}")

    def _plan_and_commit(self, arm, target, now, min_estimate=0.0):
        """Plan against a snapshot of the others' committed motions, then commit under the lock (re-checked if
        anything was committed meanwhile). (trajectory, PlanResult, '', '') or (None, PlanResult, why, error code:
        the Planner's, or overrun, or commit_conflict)."""
        group = self.groups[arm]
        with self._commit_lock:
            snapshot = {n: g.motion() for n, g in self.groups.items() if n != arm}
            version = self._version
        result = self.planner.plan(arm, group.joints(), target, snapshot, now=now, min_estimate=min_estimate)
        if result.trajectory is None:
            return None, result, result.reason, result.error
        if result.to_wait < 0:
            return None, result, f"planning took {-result.to_wait:.3f} s longer than estimated", "overrun"
        with self._commit_lock:
            uncertain = [n for n, g in self.groups.items() if n != arm and not g.position_known()]
            if uncertain:  # the plan was checked against a timing that is not to be trusted now
                return None, result, f"{', '.join(uncertain)} fell behind its plan while this one was made", \
                    "commit_conflict"
            trajectory = result.trajectory
            recheck = self._version != version
            if trajectory.start_time < self.clock() + self.send_lead:
                # The goal must reach the controller before it starts (a late goal is spliced from where the arm
                # is, which is not what was checked): start a little later, and check that timing.
                trajectory.start_time = self.clock() + self.send_lead
                recheck = True
            if recheck:
                now_committed = {n: g.motion() for n, g in self.groups.items() if n != arm}
                checker = self.planner.collision_checker(arm, now_committed)
                if not (checker.is_trajectory_valid(arm, trajectory)
                        and self.planner.rest_is_free(checker, arm, trajectory, now_committed)):
                    return None, result, "the plan conflicts with what was committed while it was made", \
                        "commit_conflict"
            group.commit(trajectory)
            self._version += 1
            self.reworks += result.reworks
        return trajectory, result, "", ""

    # --- real arms are late -------------------------------------------------------------------------
    def _watch(self):
        while not self._stop:
            time.sleep(WATCH_PERIOD)
            try:
                for arm in self.groups:
                    self._check_progress(arm)
            except Exception as e:  # keep watching: a bug here must not silently end the protection
                self.log("error", f"progress check raised {e!r}")

    def _check_progress(self, arm):
        """When `arm` falls behind its committed trajectory, every other arm whose remaining motion could meet it
        (going on from where it really is, stopped, slowed or at full speed) is stopped — and the late arm too if
        its path runs into where they stop — and its trajectory is re-timed to its real progress."""
        group = self.groups[arm]
        trajectory = group.executing_trajectory()
        q, seen = group.measured()
        if trajectory is None or q is None:
            self.monitor.forget(arm)
            return
        progress = self.monitor.observe(arm, trajectory, q, seen)
        if progress.lag <= self.monitor.lag_tolerance:
            return
        now = self.clock()
        with self._commit_lock:
            if group.executing_trajectory() is not trajectory:
                return
            futures = self.monitor.futures(arm, trajectory, progress, now)
            motions = {}
            for other, g in self.groups.items():
                if other != arm:
                    m = g.motion()
                    if isinstance(m, Trajectory) and m.start_time < now:
                        m = m.progressed(now - m.start_time, now)  # from now on (the rest is past)
                    motions[other] = m
            hit = endangered(self.planner, arm, futures, motions)
            why = f"{arm} is {progress.lag:.2f} s behind its plan"
            for other in hit:
                self.groups[other].stop(f"{why} and could reach it")
            if hit:
                stopped = {o: (self.groups[o].measured()[0] if o in hit else m) for o, m in motions.items()}
                checker = self.planner.collision_checker(arm, stopped)
                rest = trajectory.progressed(progress.at, now)
                if not checker.is_trajectory_valid(arm, rest):
                    group.stop(f"{why} and its path runs into {', '.join(hit)}, stopped")
            group.retime(self.monitor.retimed(trajectory, progress, now))
            self._version += 1
        self.log("warn", f"{why} (at {progress.at:.2f} s of {trajectory.duration:.2f} s, rate {progress.rate:.2f}): "
                         f"re-timed; {'stopped ' + ', '.join(hit) if hit else 'no other arm endangered'}")

    # --- making way -----------------------------------------------------------------------------------
    def _ask_to_make_way(self, arm, goal):
        """`arm` was refused `goal` because another arm is in the way: an idle other arm with nothing it could
        take goes home (its worker does, when it finds no goal), so the goal is not lost to an arm parked for
        good. An arm already home stays (home is where arms wait)."""
        if not self.make_way:
            return
        for name, group in self.groups.items():
            if name == arm or group.busy() or self.current[name] is not None:
                continue
            if float(np.abs(group.joints() - self._home(name)).max()) > HOME_TOLERANCE:
                self._make_way.add(name)
                self.log("info", f"goal {goal.id} for {arm}: asking the idle {name} to make way (go home)")
        self._notify()

    def _home(self, arm):
        return self.cell.home[self.cell.arm_slice(arm)]

    def _go_home(self, arm):
        """The make-way move: home, planned and committed like any goal, but no goal of the user's."""
        trajectory, result, failure, _ = self._plan_and_commit(arm, self._home(arm), self.clock())
        if trajectory is None:
            self.log("warn", f"{arm}: cannot make way: {failure}")
            return

        def sent():
            self.log("info", f"{arm}: making way, home in {trajectory.end_time - self.clock():.2f} s")
            self.on_commit(arm, None, trajectory, result)
        ok, reason = self.groups[arm].execute(trajectory, on_sent=sent)
        if not ok:
            self.log("warn", f"{arm}: making way failed: {reason}")

    def _unfit(self, goal, arm, reason):
        """`arm` can never reach the goal: another arm may still take it (no retry spent); when none can, it is
        rejected with every arm's reason."""
        goal.unfit[arm] = reason
        candidates = [goal.assign_to] if goal.assign_to else list(self.groups)
        if all(a in goal.unfit for a in candidates):
            why = "; ".join(f"{a}: {goal.unfit[a]}" for a in candidates)
            return self.finish(goal, "rejected", f"no arm can reach the pose ({why})")
        self.log("info", f"goal {goal.id}: {arm} cannot reach it ({reason}); left to the other arms")
        if not self.queue.put(goal):
            self.finish(goal, "rejected", "queue full on retry")
        self._notify()

    def _retry(self, goal, reason, pause=True):
        """A failed attempt: the goal goes back to the queue with a retry less, and (`pause`) waits there until
        the cell changes."""
        self.log("warn", f"goal {goal.id}: {reason}")
        self.on_refused(goal.arm, goal, reason)
        if pause:
            with self._commit_lock:
                goal.retry_version = self._version
                ends = [m.end_time for m in (g.motion() for g in self.groups.values()) if isinstance(m, Trajectory)]
                goal.retry_after = max(ends + [self.clock() + RETRY_PAUSE])
        if self.queue.retry(goal, reason):
            self._notify()
        else:
            self.finish(goal, goal.outcome or "discarded", goal.reason)

    def finish(self, goal, outcome, reason, log=True):
        """Gives a goal its one outcome (reached, rejected, discarded, cleared, expired), logs and reports it."""
        goal.outcome, goal.reason = outcome, reason
        if log:
            self.log("info" if outcome == "reached" else "warn", f"{goal.describe()}: {outcome}"
                     + (f" ({reason})" if reason else ""))
        self.on_outcome(goal)
        return goal
