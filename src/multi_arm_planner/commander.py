"""The paper's Commander (II-C): Dispatch (Fig. 2) and SelectGroup over GroupCommanders, concurrently.

ROS-free: groups are objects with `name`, `busy()`, `overdue()` (still executing after its trajectory should have
ended), `joints()`, `motion()` (the committed Trajectory, or the joints when the arm rests), `commit(trajectory)`
and `execute(trajectory)` (blocking; returns (ok, reason)). One worker thread per arm
takes goals from the shared queue, so both arms plan and move at once and a goal waiting for a busy arm never
blocks goals the other arm could take.

Concurrency rule: `_commit_lock` guards every arm's committed motion and `_version`. Planning runs outside it on a
snapshot; the commit re-checks the plan if anything was committed meanwhile, so two plans are never both
committed against a stale view of each other."""

import random
import threading

from .planner import Planner

# Naive-plan errors that no waiting can cure: the arm cannot reach the pose at all (the other arms do not matter).
PERMANENT_ERRORS = ("unreachable", "outside_limits", "goal_in_collision")


class Commander:
    def __init__(self, cell, groups, planner, queue, clock, log=None, rng=None, on_outcome=None, send_lead=0.15,
                 on_commit=None, on_refused=None):
        """`on_commit(arm, goal, trajectory, plan_result)` after each commit and `on_refused(arm, goal, reason)`
        after each failed attempt observe the commander (visualization, recording); they must not block."""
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
        for goal in self.queue.clear():
            self.finish(goal, "cleared", "queue cleared")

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

    def stop(self):
        self._stop = True
        self._notify()
        for t in self._threads:
            t.join(timeout=5.0)

    def _notify(self):
        with self._wake:
            self._wake.notify_all()

    def select_group(self, goal, arm):
        """SelectGroup seen from a free arm: an assigned goal only by its arm; an any-arm goal by this arm when it
        is free — among several free arms one at random, so both do not race for it."""
        if goal.assign_to:
            return goal.assign_to == arm
        if arm in goal.unfit:
            return False
        free = [n for n, g in self.groups.items()
                if n not in goal.unfit and not g.busy() and self.current[n] is None]
        return arm in free and (len(free) == 1 or self.rng.choice(free) == arm)

    def _work(self, arm):
        group = self.groups[arm]
        while not self._stop:
            goal = None
            # An arm running behind its trajectory has no known position to plan against: wait for it.
            others_known = not any(g.overdue() for n, g in self.groups.items() if n != arm)
            if not group.busy() and others_known:
                goal = self.queue.take(lambda g: self.select_group(g, arm))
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
        group = self.groups[arm]
        goal.arm, goal.attempts = arm, goal.attempts + 1
        with self._commit_lock:
            snapshot = {n: g.motion() for n, g in self.groups.items() if n != arm}
            version = self._version
        goal.planning_started = self.clock()
        result = self.planner.plan(arm, group.joints(), goal.pose, snapshot, now=goal.planning_started)
        if result.trajectory is None and result.error in PERMANENT_ERRORS:
            return self._unfit(goal, arm, result.reason)
        if result.trajectory is None:
            return self._retry(goal, result.reason)
        if result.to_wait < 0:
            return self._retry(goal, f"planning took {-result.to_wait:.3f} s longer than estimated")
        with self._commit_lock:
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
                    return self._retry(goal, "the plan conflicts with what was committed while it was made")
            group.commit(trajectory)
            self._version += 1
            self.reworks += result.reworks
        self.on_commit(arm, goal, trajectory, result)
        self.log("info", f"{arm}: goal {goal.id} planned in {result.planning_time * 1e3:.1f} ms, "
                         f"{result.reworks} rework(s), starts in {trajectory.start_time - self.clock():.3f} s")
        ok, reason = group.execute(trajectory)
        if ok:
            return self.finish(goal, "reached", "")
        return self._retry(goal, f"execution failed: {reason}")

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

    def _retry(self, goal, reason):
        self.log("warn", f"goal {goal.id}: {reason}")
        self.on_refused(goal.arm, goal, reason)
        if self.queue.retry(goal, reason):
            self._notify()
        else:
            self.finish(goal, goal.outcome or "discarded", goal.reason)

    def finish(self, goal, outcome, reason):
        """Gives a goal its one outcome (reached, rejected, discarded, cleared, expired), logs and reports it."""
        goal.outcome, goal.reason = outcome, reason
        self.log("info" if outcome == "reached" else "warn", f"{goal.describe()}: {outcome}"
                 + (f" ({reason})" if reason else ""))
        self.on_outcome(goal)
        return goal
