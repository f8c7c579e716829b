"""The paper's Commander (II-C): Dispatch (Fig. 2) and SelectGroup over GroupCommanders, concurrently.

ROS-free: groups are objects with `name`, `busy()`, `position_known()` (False while nobody can say where along
its path the arm will be), `joints()`, `measured()` ((joints, time seen)), `motion()` (the committed Trajectory, or
the joints when the arm rests), `executing_trajectory()`, `commit(trajectory)`, `execute(trajectory, on_sent)`
(blocking; calls on_sent() once the goal is sent; returns (ok, reason)), `retime(trajectory)`, `stop(reason)`,
`set_planning(flag)` and `start_due()` (True once when its committed trajectory's start time has come).

SelectGroup is decided once, centrally, in priority order (`select`): whenever an arm is free, the waiting goals
are walked from the highest priority down, each given to the free arm among those that may take it that reaches it
soonest; a goal whose arms are all busy waits for the first of them to finish, and no lower goal takes its place
on them. One worker thread per arm plans and executes what it is given, so both arms plan and move at once.

Everything that happens to a goal is one `goal_events.GoalEvent` passed to `on_event` (and a log line for people).

Concurrency rule: `_commit_lock` guards every arm's committed motion and the versions. Planning runs outside it on
a snapshot; the commit re-checks the plan if anything was committed meanwhile, so two plans are never both
committed against a stale view of each other."""

import threading
import time

import numpy as np

from . import goal_events as ev
from .execution_monitor import LAG_TOLERANCE, ExecutionMonitor, endangered
from .planner import Planner
from .trajectory import Trajectory

# Naive-plan errors that no waiting can cure: the arm cannot reach the pose at all (the other arms do not matter).
PERMANENT_ERRORS = ("unreachable", "outside_limits", "goal_in_collision")
# Refusals caused by another arm being in the way: retried once something about the other arms changes.
BLOCKED_ERRORS = ("goal_blocked", "rework_failed", "rest_blocked", "start_blocked")
HOME_TOLERANCE = 1e-3  # rad: an arm this close to home is home
WATCH_PERIOD = 0.02    # s between checks of the executing arms' progress


class Commander:
    def __init__(self, cell, groups, planner, queue, clock, log=None, on_event=None, send_lead=0.1, make_way=True,
                 lag_tolerance=LAG_TOLERANCE):
        """`on_event(GoalEvent)` observes the commander (the node publishes it); it must not block."""
        self.cell = cell
        self.groups = {g.name: g for g in groups}
        self.planner = planner if isinstance(planner, Planner) else Planner(cell, planner)
        self.queue = queue
        self.clock = clock
        self.log = log or (lambda level, msg: None)
        self.on_event = on_event or (lambda event: None)
        self.send_lead = float(send_lead)  # seconds a committed trajectory's start must leave for sending it
        self._commit_lock = threading.Lock()
        self._select_lock = threading.Lock()
        self._version = 0                                    # any commit, re-timing or environment change
        self._arm_version = dict.fromkeys(self.groups, 0)    # each arm's motion changed (commit, end, stop)
        self._environment_version = 0
        self._wake = threading.Condition()
        self._stop = False
        self._threads = []
        self.current = {name: None for name in self.groups}   # goal each arm works on
        self._executing = {name: None for name in self.groups}  # goal whose trajectory each arm executes
        self.make_way = bool(make_way)  # an idle arm parked in another arm's way goes home when that frees a goal
        self._make_way = {}             # arm asked to go home -> the goal it makes way for
        self._homing = set()            # arms going home to make way
        self.monitor = ExecutionMonitor(lag_tolerance)
        self.reworks = 0
        # SelectGroup's kinematics run while the workers plan in `cell` (a Cell is not thread safe): its own copy.
        # Kinematics do not depend on the environment, so it never needs the environment's edits.
        self._kinematics = cell.copy()

    # --- events -------------------------------------------------------------------------------------------
    def emit(self, event, goal, text="", level="info", stamp=None, **fields):
        """One GoalEvent to `on_event`, and `text` (when given) to the log."""
        if text:
            self.log(level, text)
        if goal is not None:
            fields.setdefault("attempt", goal.attempts)
            fields.setdefault("priority", goal.priority)
            fields.setdefault("arm", goal.arm)
        self.on_event(ev.GoalEvent(event, goal.id if goal is not None else 0,
                                   self.clock() if stamp is None else stamp, goal, **fields))

    # --- goals in -----------------------------------------------------------------------------------------
    def submit(self, pose, assign_to="", priority=0, message=None, rejection=None):
        """Receives a goal (a 4x4 tool pose in the cell frame, or None when `rejection` = (code, reason) says why it
        was turned down on arrival; `message`: the GoalPose as received) and queues it; returns the Goal."""
        goal = self.queue.new_goal(pose, assign_to, priority, self.clock())
        goal.msg = message
        self.emit(ev.RECEIVED, goal, arm="")
        if rejection is None and assign_to and assign_to not in self.groups:
            rejection = ("unknown_arm", f"unknown arm {assign_to!r} (known: {', '.join(self.groups)})")
        if rejection is None and not self.queue.put(goal):
            rejection = ("queue_full", f"queue full ({self.queue.capacity} goals waiting)")
        if rejection is not None:
            return self.finish(goal, ev.REJECTED, rejection[1], code=rejection[0], log=False)
        self.emit(ev.QUEUED, goal, f"queued {goal.describe()}", arm="")
        self._notify()
        return goal

    def clear(self):
        goals = self.queue.clear()
        for goal in goals:
            self.finish(goal, ev.CLEARED, "queue cleared", code="clear_queue", log=False)
        if goals:  # one line, not one per goal: a queue of a thousand is cleared at once
            self.log("warn", f"queue cleared: {len(goals)} goal(s), ids {', '.join(str(g.id) for g in goals[:20])}"
                             + (" ..." if len(goals) > 20 else ""))

    def expire(self, timeout):
        for goal in self.queue.expire(self.clock(), timeout):
            self.finish(goal, ev.EXPIRED, goal.reason, code="timeout")

    def environment_changed(self, cell):
        """The environment changed: plan in `cell` from now on; commits of plans made before re-check, and goals
        refused because of the old environment are tried again."""
        with self._commit_lock:
            self.cell = cell
            self.planner.cell = cell
            self._version += 1
            self._environment_version += 1
        self._notify()

    # --- workers ------------------------------------------------------------------------------------------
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
        return [n for n, g in self.groups.items()
                if not g.busy() and self.current[n] is None and n not in self._homing]

    def _work(self, arm):
        group = self.groups[arm]
        while not self._stop:
            goal = None
            # An arm whose position along its path nobody can tell is nothing to plan against: wait for it.
            others_known = all(g.position_known() for n, g in self.groups.items() if n != arm)
            if not group.busy() and others_known:
                goal = self.select(arm)
                for_goal = self._take_make_way(arm) if goal is None else None
                if for_goal is not None:
                    try:
                        self._go_home(arm, for_goal)
                    finally:
                        self._homing.discard(arm)
                        self._notify()
                    continue
            if goal is None:
                with self._wake:
                    self._wake.wait(timeout=0.05)
                continue
            try:
                self.dispatch(goal, arm)
            except Exception as e:  # a bug must not kill the arm's worker: the goal fails with the reason
                self.log("error", f"{arm}: dispatch of goal {goal.id} raised {e!r}")
                self._retry(goal, "internal_error", f"internal error: {e}")
            finally:
                self.current[arm] = None
                group.set_planning(False)
                self._notify()

    # --- SelectGroup --------------------------------------------------------------------------------------
    def select(self, arm):
        """SelectGroup, decided centrally: the goal `arm` is to work on now, taken from the queue, or None. The
        ready goals are walked in priority order; each goes to the free arm, among those that may take it, that
        can reach it soonest (`reach_cost`); a goal whose arms are all busy keeps them for itself, so that the first
        of them to finish takes it, not a lower goal. Goals refused until something changes are skipped, and
        those nothing will change any more are discarded."""
        with self._select_lock:
            free = set(self.free_arms())
            if arm not in free:
                return None
            waiting = self.queue.snapshot()
            ready = [g for g in waiting if self._ready(g)]
            if not ready and self._quiescent():
                for goal in waiting:  # refused, and nothing in the cell will move to change that
                    if goal.waiting_for["until"] == float("inf") and self.queue.remove(goal):
                        self.finish(goal, ev.DISCARDED, f"{goal.reason}; nothing in the cell will change that",
                                    code=goal.reason_code)
            spoken = set()  # arms given (or kept for) a goal higher in the queue
            for goal in ready:
                candidates = [goal.assign_to] if goal.assign_to else [a for a in self.groups if a not in goal.unfit]
                open_arms = [a for a in candidates if a in free and a not in spoken]
                if not open_arms:
                    spoken.update(candidates)  # they are busy: this goal waits for the first to finish
                else:
                    best = min(open_arms, key=lambda a: (self.reach_cost(a, goal), list(self.groups).index(a)))
                    if best == arm:
                        if not self.queue.remove(goal):
                            return None
                        self.current[arm] = goal
                        self._make_way.pop(arm, None)
                        return goal
                    spoken.add(best)
                if free <= spoken:
                    return None
            return None

    def _take_make_way(self, arm):
        """The goal `arm` was asked to make way for (it is then homing), or None."""
        with self._select_lock:
            for_goal = self._make_way.pop(arm, None)
            if for_goal is not None:
                self._homing.add(arm)
            return for_goal

    def reach_cost(self, arm, goal):
        """Seconds `arm` needs to reach the goal from where it is: the fastest straight joint move to the nearest of
        its IK solutions (inf when it has none)."""
        q = self.groups[arm].joints()
        solutions = self._kinematics.ik(arm, goal.pose, seed=q)
        if not solutions:
            return float("inf")
        return min(self._kinematics.time_parameterize(arm, np.array([q, s])).duration for s in solutions[:4])

    def _ready(self, goal):
        """A refused goal waits until what blocked it changes: an arm's committed motion (a commit, a motion that
        ended or stopped), the environment, or the time when a motion that was under way at the refusal ends."""
        w = goal.waiting_for
        if w is None:
            return True
        if self._environment_version != w["environment"] or self.clock() >= w["until"]:
            return True
        return any(self._arm_version[a] != v for a, v in w["arms"].items())

    def _quiescent(self):
        """Nothing in the cell will move by itself: every arm idle and available, none asked to make way (the
        caller knows that no waiting goal is ready)."""
        return not self._make_way and not self._homing and \
            all(not g.busy() and self.current[n] is None for n, g in self.groups.items())

    # --- Dispatch (Fig. 2) --------------------------------------------------------------------------------
    def dispatch(self, goal, arm):
        goal.arm, goal.attempts = arm, goal.attempts + 1
        goal.planning_started = self.clock()
        self.groups[arm].set_planning(True)
        trajectory, result, failure, error = self._plan_and_commit(arm, goal.pose, goal.planning_started,
                                                                   goal.min_estimate, goal)
        self.groups[arm].set_planning(False)
        if trajectory is None and error in PERMANENT_ERRORS:
            return self._unfit(goal, arm, error, failure, result)
        if trajectory is None:
            pause = error in BLOCKED_ERRORS
            if error == "rework_failed" and goal.min_estimate < self.planner.budget:
                # Its deadline was the estimate: the next attempt gets twice the time, at once.
                goal.min_estimate = min(2.0 * max(result.estimate, goal.min_estimate), self.planner.budget)
                pause = False
            if error in BLOCKED_ERRORS:
                self._ask_to_make_way(arm, goal, result)
            # An overrun or a lost commit race is a matter of timing, not of the cell: try again at once.
            return self._retry(goal, error, failure, pause=pause, result=result)

        def sent():
            self._executing[arm] = goal
            self.emit(ev.COMMITTED, goal, f"{arm}: goal {goal.id} planned in {result.planning_time * 1e3:.1f} ms, "
                                          f"{result.reworks} rework(s), starts in "
                                          f"{trajectory.start_time - self.clock():.3f} s", **_plan_fields(result),
                      start_time=trajectory.start_time, end_time=trajectory.end_time, trajectory=trajectory,
                      reworked=result.reworked)
        ok, reason = self.groups[arm].execute(trajectory, on_sent=sent)
        self._motion_ended(arm)
        if ok:
            return self.finish(goal, ev.REACHED, "")
        self.emit(ev.FAILED, goal, f"goal {goal.id}: execution failed: {reason}", "warn",
                  reason_code="stopped" if reason.startswith("stopped") else "execution_failed",
                  reason=f"execution failed: {reason}")
        # Not the cell's doing (a stop, a controller fault): tried again as soon as an arm is free.
        return self._retry(goal, "", f"execution failed: {reason}", pause=False, refused=False)

    def _plan_and_commit(self, arm, target, now, min_estimate=0.0, goal=None):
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
        if goal is not None:
            self.emit(ev.PLANNED, goal, **_plan_fields(result))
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
            self._arm_version[arm] += 1
            self.reworks += result.reworks
        return trajectory, result, "", ""

    def _motion_ended(self, arm):
        """The arm's motion is over (reached, failed or stopped): goals waiting on it may go."""
        with self._commit_lock:
            self._arm_version[arm] += 1
            self._executing[arm] = None
        self._notify()

    # --- real arms are late -------------------------------------------------------------------------------
    def _watch(self):
        while not self._stop:
            time.sleep(WATCH_PERIOD)
            try:
                for arm, group in self.groups.items():
                    if group.start_due():
                        self._started(arm, group)
                    self._check_progress(arm)
            except Exception as e:  # keep watching: a bug here must not silently end the protection
                self.log("error", f"progress check raised {e!r}")

    def _started(self, arm, group):
        trajectory = group.executing_trajectory()
        if trajectory is not None:
            self.emit(ev.STARTED, self._executing[arm], stamp=trajectory.start_time, arm=arm,
                      start_time=trajectory.start_time, end_time=trajectory.end_time)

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
            stops = [(other, f"{why} and could reach it") for other in hit]
            if hit:
                stopped = {o: (self.groups[o].measured()[0] if o in hit else m) for o, m in motions.items()}
                checker = self.planner.collision_checker(arm, stopped)
                rest = trajectory.progressed(progress.at, now)
                if not checker.is_trajectory_valid(arm, rest):
                    stops.append((arm, f"{why} and its path runs into {', '.join(hit)}, stopped"))
            for other, reason in stops:
                self.groups[other].stop(reason)
                self._arm_version[other] += 1
            group.retime(self.monitor.retimed(trajectory, progress, now))
            self._version += 1
            self._arm_version[arm] += 1
        self.log("warn", f"{why} (at {progress.at:.2f} s of {trajectory.duration:.2f} s, rate {progress.rate:.2f}): "
                         f"re-timed; {'stopped ' + ', '.join(hit) if hit else 'no other arm endangered'}")
        for other, reason in stops:
            self.emit(ev.STOPPED, self._executing[other], arm=other, reason_code="late_arm", reason=reason)

    # --- making way ---------------------------------------------------------------------------------------
    def _ask_to_make_way(self, arm, goal, result):
        """`arm` was refused `goal` because another arm is in the way: an idle other arm, not at home, goes home
        (its worker does, when it finds no goal) — but only when the goal's naive trajectory is free with that
        arm at home, so no arm moves for nothing. An arm at home stays (home is where arms wait)."""
        if not self.make_way or result.naive is None:
            return
        with self._commit_lock:
            committed = {n: g.motion() for n, g in self.groups.items() if n != arm}
        for name, group in self.groups.items():
            if name == arm or name in self._make_way or group.busy() or self.current[name] is not None:
                continue
            if float(np.abs(group.joints() - self._home(name)).max()) <= HOME_TOLERANCE:
                continue
            world = dict(committed, **{name: self._home(name)})
            checker = self.planner.collision_checker(arm, world)
            if not (checker.is_trajectory_valid(arm, result.naive)
                    and checker.is_valid(arm, result.naive.positions[-1], result.naive.end_time + 1.0)):
                continue
            self._make_way[name] = goal
            self.emit(ev.MAKE_WAY, goal, f"goal {goal.id} for {arm}: asking the idle {name} to make way (go home)",
                      arm=name, reason_code=result.error, reason=result.reason)
        self._notify()

    def _home(self, arm):
        return self.cell.home[self.cell.arm_slice(arm)]

    def _go_home(self, arm, for_goal):
        """The make-way move: home, planned and committed like any goal, but no goal of the user's (its events
        have goal_id 0)."""
        trajectory, result, failure, _ = self._plan_and_commit(arm, self._home(arm), self.clock())
        if trajectory is None:
            self.log("warn", f"{arm}: cannot make way for goal {for_goal.id}: {failure}")
            return

        def sent():
            self.emit(ev.COMMITTED, None, f"{arm}: making way for goal {for_goal.id}, home in "
                                          f"{trajectory.end_time - self.clock():.2f} s", arm=arm,
                      **_plan_fields(result), start_time=trajectory.start_time, end_time=trajectory.end_time,
                      trajectory=trajectory, reworked=result.reworked)
        ok, reason = self.groups[arm].execute(trajectory, on_sent=sent)
        self._motion_ended(arm)
        if ok:
            self.emit(ev.REACHED, None, arm=arm)
        else:
            self.emit(ev.FAILED, None, f"{arm}: making way failed: {reason}", "warn", arm=arm,
                      reason_code="execution_failed", reason=reason)

    # --- outcomes -----------------------------------------------------------------------------------------
    def _unfit(self, goal, arm, code, reason, result):
        """`arm` can never reach the goal: another arm may still take it (no retry spent); when none can, it is
        rejected with every arm's reason."""
        goal.unfit[arm] = reason
        self.emit(ev.REFUSED, goal, reason_code=code, reason=reason, **_plan_fields(result))
        candidates = [goal.assign_to] if goal.assign_to else list(self.groups)
        if all(a in goal.unfit for a in candidates):
            why = "; ".join(f"{a}: {goal.unfit[a]}" for a in candidates)
            return self.finish(goal, ev.REJECTED, f"no arm can reach the pose ({why})", code="unreachable")
        self.log("info", f"goal {goal.id}: {arm} cannot reach it ({reason}); left to the other arms")
        self._requeue(goal)

    def _retry(self, goal, code, reason, pause=True, result=None, refused=True):
        """A failed attempt: the goal goes back to the queue with a retry less, and (`pause`) waits there until
        something it was blocked by changes: any arm's motion, the environment, or the end of a motion that was
        under way."""
        if refused:
            self.emit(ev.REFUSED, goal, f"goal {goal.id}: {reason}", "warn", reason_code=code, reason=reason,
                      **(_plan_fields(result) if result is not None else {}))
        goal.reason_code = code
        goal.waiting_for = None
        if pause:
            with self._commit_lock:
                now = self.clock()
                ends = [m.end_time for m in (g.motion() for g in self.groups.values())
                        if isinstance(m, Trajectory) and m.end_time > now]
                goal.waiting_for = {"arms": dict(self._arm_version), "environment": self._environment_version,
                                    "until": min(ends) if ends else float("inf")}
        if self.queue.retry(goal, reason):
            self._requeue(goal, put=False)
        else:
            self.finish(goal, goal.outcome or ev.DISCARDED, goal.reason,
                        code="queue_full" if goal.outcome == ev.REJECTED else "retries_exhausted")

    def _requeue(self, goal, put=True):
        if put and not self.queue.put(goal):
            return self.finish(goal, ev.REJECTED, "queue full on retry", code="queue_full")
        self.emit(ev.QUEUED, goal, arm="")
        self._notify()

    def finish(self, goal, outcome, reason, code="", log=True):
        """Gives a goal its one outcome (reached, rejected, discarded, cleared, expired), logs and reports it."""
        goal.outcome, goal.reason, goal.reason_code = outcome, reason, code
        text = f"{goal.describe()}: {outcome}" + (f" ({reason})" if reason else "") if log else ""
        self.emit(outcome, goal, text, "info" if outcome == ev.REACHED else "warn", reason_code=code, reason=reason)
        return goal


def _plan_fields(result):
    """The GoalEvent fields of a PlanResult."""
    return {"planning_time": result.planning_time, "estimate": result.estimate, "reworks": result.reworks}
