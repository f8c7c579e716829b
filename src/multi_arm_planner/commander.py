"""The paper's Commander (II-C): Dispatch (Fig. 2) and SelectGroup over GroupCommanders, concurrently.

ROS-free: a group is an arm with the `arm_tracker.ArmTracker` interface (status, committed motions, horizon,
position_known, motion, ...) plus `execute(trajectory, on_sent)` (blocking: sends the goal, calls on_sent() once it
is on its way, returns (ok, reason) when the controller is done) and `stop(reason)` — group_commander.GroupCommander
for ROS.

SelectGroup is decided once, centrally, in priority order (`select`): whenever an arm can take work, the waiting
goals are walked from the highest priority down, each given to the arm, among those that may take it, that can
finish it soonest — where and when each arm will be free after what it has committed, plus the fastest move from
there; a goal whose best arm cannot take work yet waits for it, and no lower goal takes its place on it.

Pipelining: an arm that executes a motion already plans its next goal, to start where and when the current motion
ends (as soon as the controller's result and the next goal can travel: measured latencies, not guesses). Per arm,
one worker thread plans and commits (the committed motions queue in the arm's tracker) and one executor thread
sends them to the controller in order, so both arms plan and move at once and an arm with work never waits for its
own planning.

Everything that happens to a goal is one `goal_events.GoalEvent` passed to `on_event` (and a log line for people).

Concurrency rule: `_commit_lock` guards every arm's committed motion and the versions. Planning runs outside it on
a snapshot; the commit re-checks the plan if anything was committed meanwhile, so two plans are never both
committed against a stale view of each other."""

import threading
import time

import numpy as np

from . import goal_events as ev
from .cell import NaivePlan
from .execution_monitor import LAG_TOLERANCE, ExecutionMonitor, endangered
from .latency import Latency
from .planner import Planner
from .trajectory import Trajectory, concatenate

# Naive-plan errors that no waiting can cure: the arm cannot reach the pose at all (the other arms do not matter).
PERMANENT_ERRORS = ("unreachable", "outside_limits", "goal_in_collision")
# Refusals caused by another arm being in the way: retried once something about the other arms changes.
BLOCKED_ERRORS = ("goal_blocked", "rework_failed", "rest_blocked", "start_blocked")
HOME_TOLERANCE = 1e-3  # rad: an arm this close to home is home
KEEP_IN_TIME_TRIES = 3  # checks of a start moved later, each later by twice what the check before took
WATCH_PERIOD = 0.02    # s between checks of the executing arms' progress
PIPELINE = 2           # committed motions an arm may have: the one it executes and the next
MAKE_WAY_TRIES = 3     # planning attempts of a make-way move home that failed for its timing
MAKE_WAY_HOLD = 1.0    # s at most an arm that made way waits at home for the goal it made way for to be taken
BACKLOG_GOALS = 64     # queued goals (in priority order) that count in an arm's backlog
REORDER_GOALS = 16     # any-arm goals of one priority among which an arm picks the one it is best placed for
MIN_KNOWN_SCALING = 0.05  # a speed scaling below this (a pause) is left to the lag watch: no rate to re-time at
SCAN_PAUSE = 0.002     # s at least between two scans of the queue by an arm that found nothing to take


class Commander:
    def __init__(self, cell, groups, planner, queue, clock, log=None, on_event=None, make_way=True,
                 lag_tolerance=None, delivery=None, result_delay=None):
        """`on_event(GoalEvent)` observes the commander (the node publishes it); it must not block. `delivery`: the
        measured latency of a goal to a controller, `result_delay`: of a controller's result after a trajectory's
        end (latency.Latency; the groups feed them). `lag_tolerance` (s behind its plan before an arm counts as
        late) defaults to the cell's time margin, the timing error every plan was certified against, so the
        promise the plans rest on is what the execution monitor keeps (LAG_TOLERANCE when the margin is 0)."""
        self.cell = cell
        self.groups = {g.name: g for g in groups}
        self.planner = planner if isinstance(planner, Planner) else Planner(cell, planner)
        self.queue = queue
        self.clock = clock
        self.log = log or (lambda level, msg: None)
        self.on_event = on_event or (lambda event: None)
        self.delivery = delivery or Latency(initial=0.05)
        self.result_delay = result_delay or Latency(initial=0.05)
        self._commit_lock = threading.Lock()
        self._select_lock = threading.Lock()
        self._version = 0                                    # any commit, re-timing or environment change
        self._arm_version = dict.fromkeys(self.groups, 0)    # each arm's motion changed (commit, end, stop)
        self._environment_version = 0
        self._wake = threading.Condition()
        self._stop = False
        self._threads = []
        self.current = {name: None for name in self.groups}   # goal each arm works on
        self.make_way = bool(make_way)  # an idle arm parked in another arm's way goes home when that frees a goal
        self._make_way = {}             # arm asked to go home -> the goal it makes way for
        self._homing = {}               # arms going home to make way -> the goal they make way for
        self._held = {}                 # arms home after making way -> (that goal, until when they wait for it)
        if lag_tolerance is None:
            lag_tolerance = cell.time_margin if cell.time_margin > 0 else LAG_TOLERANCE
        self.monitor = ExecutionMonitor(lag_tolerance)
        self._scaling_assumed = {}  # arm -> (executing trajectory, the speed scaling its timing assumes)
        self._unsendable = {}       # arm -> its next motion, once that could no longer be sent in time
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
            for target, role in ((self._work, "planning"), (self._execute, "executing")):
                t = threading.Thread(target=target, args=(name,), name=f"commander-{name}-{role}", daemon=True)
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
        """The arms that can take work now: available, not planning, not making way, with room for a next motion,
        a known timing and not still coming to rest from a stop."""
        return [n for n, g in self.groups.items()
                if g.available() and self.current[n] is None and n not in self._homing and g.queued() < PIPELINE
                and g.position_known() and not g.settling() and not self._holding(n)]

    def working_on(self, arm):
        """The goal `arm` plans or executes now (None when idle or making way)."""
        head = self.groups[arm].head()
        return self.current[arm] or (head[1] if head else None)

    def _work(self, arm):
        group = self.groups[arm]
        while not self._stop:
            goal = None
            # An arm whose position along its path nobody can tell is nothing to plan against: wait for it.
            others_known = all(g.position_known() for n, g in self.groups.items() if n != arm)
            if others_known:
                goal = self.select(arm)
                for_goal = self._take_make_way(arm) if goal is None else None
                if for_goal is not None:
                    if not self._go_home(arm, for_goal):
                        self._homing.pop(arm, None)
                    self._notify()
                    continue
            if goal is None:
                # Nothing to take: wait for a change, but scan no more often than every SCAN_PAUSE (a burst of
                # goals notifies once per goal, and each scan walks the queue).
                time.sleep(SCAN_PAUSE)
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
        ready goals are walked in priority order; each goes to the arm, among those that may take it, that can
        finish it soonest (`finish_time`) counting the work only that arm can do after it (`backlogs`); a goal whose
        best arm cannot take work now waits for it, so that no lower goal takes its place. An arm to take an any-arm
        goal takes, of the goals of that priority, the one it is best placed for (`_best_placed`). Goals refused
        until something changes are skipped, and those nothing will change any more are discarded."""
        with self._select_lock:
            if arm not in self.free_arms():
                return None
            available = {a: g.available() for a, g in self.groups.items()}
            spoken = set()  # arms given (or kept for) a goal higher in the queue
            any_ready = False
            queued = self.queue.snapshot()
            backlog = None
            given = set()  # goals given to other arms in this walk (ids)
            for index, goal in enumerate(queued):
                # Cheap first: the queue may hold a thousand goals, and this runs whenever something changes.
                if goal.assign_to and goal.assign_to != arm:
                    spoken.add(goal.assign_to)  # that arm is kept for it, whether or not it can go now
                    continue
                ready = [a for a in self._may_take(goal) if self._ready(goal, a)]
                if not ready:
                    continue
                any_ready = True
                candidates = [a for a in ready if a not in spoken and available[a]]
                if not candidates:
                    continue
                if len(candidates) == 1:
                    best = candidates[0]
                else:
                    backlog = backlog or self.backlogs(queued)
                    best = min(candidates, key=lambda a: (self.finish_time(a, goal) + backlog[a],
                                                          list(self.groups).index(a)))
                if best == arm:
                    if not goal.assign_to:
                        backlog = backlog or self.backlogs(queued)
                        goal = self._best_placed(arm, queued[index:], given, available, backlog)
                    if not self.queue.remove(goal):
                        return None
                    self.current[arm] = goal
                    self._make_way.pop(arm, None)
                    return goal
                spoken.add(best)  # given to it, or kept for it until it can take work
                given.add(goal.id)
                if arm in spoken:
                    return None
            if not any_ready and self._quiescent():
                waiting = self.queue.snapshot()
                if not any(self._ready(g, a) for g in waiting for a in self._may_take(g)):
                    for goal in waiting:  # refused by every arm, and nothing in the cell will move to change that
                        if all(goal.waiting_for[a]["until"] == float("inf") for a in self._may_take(goal)) and \
                                self.queue.remove(goal):
                            self.finish(goal, ev.DISCARDED, f"{goal.reason}; nothing in the cell will change that",
                                        code=goal.reason_code)
            return None

    def _take_make_way(self, arm):
        """The goal `arm` was asked to make way for (it is then homing), or None."""
        with self._select_lock:
            if self.groups[arm].settling():
                return None  # still coming to rest from a stop: the request waits
            for_goal = self._make_way.pop(arm, None)
            if for_goal is not None and self.groups[arm].queued() == 0:
                self._homing[arm] = for_goal
                return for_goal
            return None

    def finish_time(self, arm, goal):
        """When `arm` could have reached the goal: where and when it is free after what it has committed, plus the
        fastest straight joint move from there to the nearest of the pose's IK solutions (inf when it has none)."""
        q, free_at = self.groups[arm].horizon()
        return max(free_at or 0.0, self.clock()) + self._fastest_move(arm, q, goal.pose)

    def _fastest_move(self, arm, q, pose):
        """Seconds of `arm`'s fastest straight move from joints `q` to the nearest of the pose's IK solutions (inf
        when it has none)."""
        solutions = self._kinematics.ik(arm, pose, seed=q)
        if not solutions:
            return float("inf")
        return min(self._kinematics.time_parameterize(arm, np.array([q, s])).duration for s in solutions[:4])

    def reach_time(self, arm, goal):
        """Seconds of `arm`'s fastest move from home to the goal's nearest IK solution (inf when it has none): what
        the goal costs that arm, wherever it comes from. Cached on the goal (its pose does not change)."""
        if arm not in goal.reach:
            home = self._kinematics.home[self._kinematics.arm_slice(arm)]
            goal.reach[arm] = self._fastest_move(arm, home, goal.pose)
        return goal.reach[arm]

    def backlogs(self, queued):
        """Per arm, the seconds of motion (`reach_time`) of the queued goals only it can take — assigned to it, or
        out of every other arm's reach — among the first BACKLOG_GOALS: a shared goal goes to the arm that will be
        free soonest once the work nobody else can do is counted, so one arm does not end long after the other."""
        out = dict.fromkeys(self.groups, 0.0)
        for goal in queued[:BACKLOG_GOALS]:
            arms = [goal.assign_to] if goal.assign_to else \
                [a for a in self.groups if a not in goal.unfit and self.reach_time(a, goal) < float("inf")]
            if len(arms) == 1 and arms[0] in out:
                t = self.reach_time(arms[0], goal)
                out[arms[0]] += t if t < float("inf") else 0.0
        return out

    def _best_placed(self, arm, level, given, available, backlog):
        """Among equal priorities the order may change to save time: of the any-arm goals at the head of `level`
        (the rest of the queue from a goal `arm` is to take; up to REORDER_GOALS of that goal's priority, none past
        a goal assigned to `arm`, which keeps its order), the one `arm` is best placed for against the other arms:
        those where another arm will rest last, then first those no other arm can take, then the least of its finish
        time minus the soonest other arm's (so each arm works where the others are not, and the arms meet only over
        shared goals), ties by its own finish time."""
        first = level[0]
        best, best_key = first, None
        for goal in level[:REORDER_GOALS]:
            if goal.priority != first.priority or goal.assign_to == arm:
                break
            if goal.assign_to or goal.id in given or arm not in self._may_take(goal) or not self._ready(goal, arm):
                continue
            own = self.finish_time(arm, goal) + backlog[arm]
            if own == float("inf"):
                continue
            others = [self.finish_time(b, goal) + backlog[b] for b in self._may_take(goal) if b != arm and available[b]]
            # A goal where another arm will rest comes last: it would be refused now, and taken by that arm later.
            key = (self._rests_in_the_way(arm, goal), own - min(others) if others else -float("inf"), own)
            if best_key is None or key < best_key:
                best, best_key = goal, key
        return best

    def _rests_in_the_way(self, arm, goal):
        """True when every IK solution of the goal (the nearest few to where `arm` will be) collides with where the
        other arms will rest (their horizons): a cheap look-ahead of the Planner's goal_blocked."""
        full = self._kinematics.home.copy()
        for other, group in self.groups.items():
            if other != arm:
                full[self._kinematics.arm_slice(other)] = group.horizon()[0]
        for q in self._kinematics.ik(arm, goal.pose, seed=self.groups[arm].horizon()[0])[:4]:
            full[self._kinematics.arm_slice(arm)] = q
            if self._kinematics.check(full):
                return False
        return True

    def _may_take(self, goal):
        """The arms that may take the goal: the one it is assigned to, or every arm that can reach it — of those not
        found unfit, the ones with an IK solution within their limits (`reach_time`), so that in a long row an arm
        does not spend a planning attempt on every fruit at the other end; when none has one, every arm not found
        unfit, so that each tries and the goal ends rejected with every arm's reason."""
        if goal.assign_to:
            return [] if goal.assign_to in goal.unfit else [goal.assign_to]
        arms = [a for a in self.groups if a not in goal.unfit]
        return [a for a in arms if self.reach_time(a, goal) < float("inf")] or arms

    def _ready(self, goal, arm):
        """A goal refused to `arm` waits, for that arm, until what blocked it changes: the environment, and for a
        goal configuration in the way of where the other arms will rest, where they will rest (or an arm busy then
        being idle now: it may make way); otherwise any arm's committed motion (a commit, a motion that ended or
        stopped) or the time when a motion that was under way at the refusal ends. Another arm may take it
        meanwhile."""
        w = goal.waiting_for.get(arm)
        if w is None or self._environment_version != w["environment"]:
            return True
        if "rests" in w:  # where they will rest moved, or an arm then busy is idle now (it may make way)
            return any(float(np.abs(self.groups[o].horizon()[0] - q).max()) > HOME_TOLERANCE
                       for o, q in w["rests"].items()) or any(self._idle(o) for o in w["busy"])
        return self.clock() >= w["until"] or any(self._arm_version[a] != v for a, v in w["arms"].items())

    def _idle(self, arm):
        """Neither moving (or about to) nor planning."""
        return not self.groups[arm].busy() and self.current[arm] is None

    def _quiescent(self):
        """Nothing in the cell will move by itself: every arm idle and available, none asked to make way (the
        caller knows that no waiting goal is ready)."""
        return not self._make_way and not self._homing and not any(self._holding(a) for a in list(self._held)) \
            and all(self._idle(n) for n in self.groups)

    # --- Dispatch (Fig. 2) --------------------------------------------------------------------------------
    def dispatch(self, goal, arm):
        """Plans the goal for `arm` from where and when the arm will be free, and commits it (its executor sends
        it); a failed attempt goes back to the queue."""
        goal.arm, goal.attempts = arm, goal.attempts + 1
        goal.planning_started = self.clock()
        self.groups[arm].set_planning(True)
        trajectory, result, failure, error = self._plan_and_commit(arm, goal.pose, goal.min_estimate, goal)
        self.groups[arm].set_planning(False)
        if trajectory is not None:
            return
        if error in PERMANENT_ERRORS:
            return self._unfit(goal, arm, error, failure, result)
        pause = error in BLOCKED_ERRORS
        if error == "overrun":  # the next attempt is promised at least the time this one took
            goal.min_estimate = min(max(goal.min_estimate, 1.5 * result.planning_time), self.planner.budget)
        if error == "rework_failed" and max(result.estimate, goal.min_estimate) < self.planner.budget:
            # Its deadline was the estimate: the next attempt gets twice the time, at once. (A Rework given the
            # whole budget waits for a change instead: seen retried at once until discarded, against a parked arm.)
            goal.min_estimate = min(2.0 * max(result.estimate, goal.min_estimate), self.planner.budget)
            pause = False
        # One look at which arms are idle for both: an arm going idle between two looks would be neither asked to
        # make way nor waited for (the goal then waited for nothing, and was discarded once the cell was quiet).
        idle = {n for n in self.groups if n != arm and self._idle(n)}
        if error in BLOCKED_ERRORS:
            self._ask_to_make_way(arm, goal, result, idle)
        # An overrun or a lost commit race is a matter of timing, not of the cell: try again at once.
        return self._retry(goal, error, failure, pause=pause, result=result, idle=idle)

    def pipeline_gap(self):
        """Seconds between the end of an arm's motion and the start of its next: its controller's result must come
        back and the next goal reach the controller (measured)."""
        return self.result_delay.bound() + self.delivery.bound()

    def _plan_and_commit(self, arm, target, min_estimate=0.0, goal=None):
        """Plan from the arm's horizon (where and when it is free) against a snapshot of the others' committed
        motions, then commit under the lock (re-checked if anything was committed meanwhile). (trajectory,
        PlanResult, '', '') or (None, PlanResult, why, error code: the Planner's, or overrun, or commit_conflict)."""
        group = self.groups[arm]
        now = self.clock()
        with self._commit_lock:
            snapshot = {n: g.motion() for n, g in self.groups.items() if n != arm}
            version = self._version
            start, free_at = group.horizon()
            if goal is not None:  # what a refusal of this attempt waits to see change (_retry)
                goal.planned_against = self._motions_record(now)
        earliest = None if free_at is None else free_at + self.pipeline_gap()
        result = self.planner.plan(arm, start, target, snapshot, now=now, min_estimate=min_estimate,
                                   earliest_start=earliest)
        if result.trajectory is None:
            return None, result, result.reason, result.error
        if goal is not None:
            self.emit(ev.PLANNED, goal, **_plan_fields(result))
        # Planning overran its estimate: the start moves later (checked again at commit) rather than the plan being
        # thrown away and made again, which costs another planning time.
        overran = f"planning took {-result.to_wait:.3f} s longer than estimated" if result.to_wait < 0 else ""
        with self._commit_lock:
            uncertain = [n for n, g in self.groups.items() if n != arm and not g.position_known()]
            if uncertain:  # the plan was checked against a timing that is not to be trusted now
                return None, result, f"{', '.join(uncertain)} fell behind its plan while this one was made", \
                    "commit_conflict"
            q_now, free_now = group.horizon()
            if free_now != free_at or not np.allclose(q_now, start, atol=HOME_TOLERANCE):
                return None, result, f"{arm}'s own motion changed while this plan was made", "commit_conflict"
            trajectory = self._keep_in_time(arm, result.trajectory, self._version != version or bool(overran))
            if trajectory is None:
                if overran:
                    return None, result, f"{overran}, and the later start conflicts with the others", "overrun"
                return None, result, "the plan conflicts with what was committed while it was made", \
                    "commit_conflict"
            # Announced before the motion is in the arm's queue, so no `started` can come before its `committed`.
            self.emit(ev.COMMITTED, goal, f"{arm}: {'goal %d' % goal.id if goal else 'home'} planned in "
                                          f"{result.planning_time * 1e3:.1f} ms, {result.reworks} rework(s), starts "
                                          f"in {trajectory.start_time - self.clock():.3f} s", arm=arm,
                      **_plan_fields(result), start_time=trajectory.start_time, end_time=trajectory.end_time,
                      trajectory=trajectory, reworked=result.reworked,
                      **({"reason_code": "overrun", "reason": f"{overran}: it starts later, checked again"}
                         if overran else {}))
            group.commit(trajectory, goal)
            self._version += 1
            self._arm_version[arm] += 1
            self.reworks += result.reworks
        self._notify()
        return trajectory, result, "", ""

    def _keep_in_time(self, arm, trajectory, recheck):
        """Under the commit lock: the goal must reach the controller before the trajectory starts (a late goal is
        spliced from where the arm is, which is not what was checked), so a start too soon moves later — as a new
        Trajectory: the one announced stays as it was; a moved start — or `recheck` (something was committed since
        the plan was checked) — is checked again against the others' committed motions. The check takes time too
        (a mesh cell's, with both arms planning on two cores: 0.2 s, and a start so set was 0.04 s past at commit):
        a start it leaves too soon moves later by twice what it took, checked again. The trajectory to execute, or
        None when it no longer holds."""
        now = self.clock()
        soonest = now + self.delivery.bound()
        for _ in range(KEEP_IN_TIME_TRIES):
            checked = trajectory
            if trajectory.start_time < soonest:
                trajectory = trajectory.progressed(0.0, soonest)
                # The arm waits at the start meanwhile, longer than planned: that wait is checked too.
                held = Trajectory(trajectory.joint_names, [0.0], [trajectory.positions[0]], now)
                checked = concatenate([held, trajectory])
                recheck = True
            if not recheck:
                return trajectory
            committed = {n: g.motion() for n, g in self.groups.items() if n != arm}
            checker = self.planner.collision_checker(arm, committed)
            free = checker.is_trajectory_valid(arm, checked) and \
                self.planner.rest_is_free(checker, arm, trajectory, committed)
            if not free:
                return None
            checked_at = self.clock()
            took, now = checked_at - now, checked_at
            if trajectory.start_time >= now + self.delivery.bound():
                return trajectory
            soonest = now + self.delivery.bound() + 2.0 * took
        return None

    # --- execution ----------------------------------------------------------------------------------------
    def _execute(self, arm):
        """The arm's executor: sends its committed motions to the controller in order, each once the one before
        has ended (the controller holds the last point meanwhile), and gives every motion its outcome."""
        group = self.groups[arm]
        while not self._stop:
            head = group.head()
            if head is None or group.head_sent():
                with self._wake:
                    self._wake.wait(timeout=0.05)
                continue
            trajectory, goal = head
            dropped, postponed, on_time = [], None, True
            with self._commit_lock:
                if trajectory.start_time < self.clock() + self.delivery.bound():
                    # The result of the motion before came late: it starts later, checked again, and what was to
                    # follow it (timed after its old end) goes back to the queue.
                    postponed = self._keep_in_time(arm, trajectory, False)
                    on_time = postponed is not None
                    dropped = group.postpone(postponed) if on_time else group.finish(False)
                    self._arm_version[arm] += 1
                    self._version += 1
                halted = {} if on_time else self._protect_from_halted(arm, f"{arm}'s motion was not sent")
            if not on_time:
                self._report_stops(halted, f"{arm}'s motion was not sent and could reach it", "halted_arm")
                self._motion_failed(arm, goal, "commit_conflict", "its start came before its goal could be sent, "
                                    "and starting later conflicts with the other arms")
            elif postponed is not None:
                self.emit(ev.LATE, goal, arm=arm, reason_code="start_postponed",
                          reason=f"its start moved {postponed.start_time - trajectory.start_time:.3f} s later: the "
                                 f"motion before ended late", start_time=postponed.start_time,
                          end_time=postponed.end_time)
                trajectory = postponed
            self._requeue_dropped(dropped)
            if not on_time:
                continue
            group.mark_sent()
            try:
                ok, reason = group.execute(trajectory)
            except Exception as e:  # a bug must not kill the arm's executor: the motion fails with the reason
                self.log("error", f"{arm}: execution raised {e!r}")
                ok, reason = False, f"internal error: {e}"
            with self._commit_lock:
                dropped = group.finish(ok)
                self._arm_version[arm] += 1
                # An arm we stopped stops as certified when it was stopped; one that ended short for a reason of
                # its own stays where it is, which the others' motions were not certified against.
                why = f"{arm}'s motion failed ({reason})"
                halted = {} if ok or reason.startswith("stopped") else self._protect_from_halted(arm, why)
            self._report_stops(halted, f"{why} and could reach it", "halted_arm")
            if ok:
                self._motion_reached(arm, goal)
            else:
                self._motion_failed(arm, goal, "stopped" if reason.startswith("stopped") else "execution_failed",
                                    f"execution failed: {reason}")
            self._requeue_dropped(dropped)
            self._notify()

    def _holding(self, arm):
        """An arm home after making way takes no work until the goal it made way for has been taken (or has its
        outcome), for at most MAKE_WAY_HOLD: a goal it took at once could bring it back into the way first (seen:
        a goal blocked for 22 s while the arm that made way four times kept taking goals back into its way)."""
        held = self._held.get(arm)
        if held is None:
            return False
        goal, until = held
        if self.clock() < until and not goal.outcome and any(g is goal for g in self.queue.snapshot()):
            return True
        self._held.pop(arm, None)
        return False

    def _motion_reached(self, arm, goal):
        if arm in self._homing and goal is None:
            self._held[arm] = (self._homing.pop(arm), self.clock() + MAKE_WAY_HOLD)
        if goal is None:
            self.emit(ev.REACHED, None, arm=arm)
        else:
            self.finish(goal, ev.REACHED, "")

    def _motion_failed(self, arm, goal, code, reason):
        if goal is None:
            self._homing.pop(arm, None)
            self.emit(ev.FAILED, None, f"{arm}: making way failed: {reason}", "warn", arm=arm, reason_code=code,
                      reason=reason)
            return
        self.emit(ev.FAILED, goal, f"goal {goal.id}: {reason}", "warn", arm=arm, reason_code=code, reason=reason)
        # Not the cell's doing (a stop, a controller fault): tried again as soon as an arm is free.
        self._retry(goal, code, reason, pause=False, refused=False)

    def _requeue_dropped(self, dropped):
        """Motions that were to follow one that failed or was re-timed start where it would have ended: their
        goals go back to the queue, no retry spent (they were never tried)."""
        for _, goal in dropped:
            if goal is None:
                continue
            self.emit(ev.FAILED, goal, f"goal {goal.id}: dropped: the motion before it did not end as planned",
                      "warn", reason_code="dropped", reason="the motion before it did not end as planned")
            goal.waiting_for.clear()
            self._requeue(goal)
        for arm in self.groups:
            if self._homing.get(arm) is not None and self.groups[arm].queued() == 0 and \
                    any(goal is None for _, goal in dropped):
                self._homing.pop(arm, None)

    # --- real arms are late -------------------------------------------------------------------------------
    def _watch(self):
        while not self._stop:
            time.sleep(WATCH_PERIOD)
            try:
                for arm, group in self.groups.items():
                    if group.start_due():
                        self._started(arm, group)
                    self._check_progress(arm)
                    self._check_next_in_time(arm)
            except Exception as e:  # keep watching: a bug here must not silently end the protection
                self.log("error", f"progress check raised {e!r}")

    def _started(self, arm, group):
        head = group.head()
        if head is not None:
            trajectory, goal = head
            self.emit(ev.STARTED, goal, stamp=trajectory.start_time, arm=arm, start_time=trajectory.start_time,
                      end_time=trajectory.end_time)

    def _check_next_in_time(self, arm):
        """An arm's next motion is sent once its controller reports the end of the current one. When that report is
        so late that the next goal can no longer reach the controller by its start and the lag tolerance (what the
        plans' time margin covers, as for a motion that falls behind), the arm stands where the current motion ended
        beyond its plan: the others that could meet it there are stopped now, not when the report comes (seen in a
        test: 0.5 s too late). Its executor then re-times or fails that motion, as for any late result."""
        group = self.groups[arm]
        following = group.next_motion()
        if following is None or following is self._unsendable.get(arm) or \
                following.start_time + self.monitor.lag_tolerance >= self.clock() + self.delivery.bound():
            return
        with self._commit_lock:
            if group.next_motion() is not following:
                return
            self._unsendable[arm] = following
            why = f"{arm}'s controller has not reported the end of its motion, its next one cannot start in time"
            halted = self._protect_from_halted(arm, why)
        self._report_stops(halted, f"{why} and could reach it", "halted_arm")

    def _check_progress(self, arm):
        """When `arm` falls behind its committed trajectory, or its controller reports a speed scaling that moves the
        motion's end by more than the lag tolerance (UR's slider: the trajectory then runs at that rate, known at
        once instead of seen as lag), every other arm whose remaining motion could meet it (going on from where it
        really is, stopped, slowed or at full speed) is stopped — and the late arm too if its path runs into where
        they stop — and its trajectory is re-timed to its real progress or to the new scaling (the motions it had
        queued after it are dropped: they relied on its timing)."""
        group = self.groups[arm]
        trajectory = group.executing_trajectory()
        q, seen = group.measured()
        if trajectory is None or q is None or not group.head_sent():
            self.monitor.forget(arm)
            return
        progress = self.monitor.observe(arm, trajectory, q, seen)
        scaling = group.speed_scaling()
        assumed = self._scaling_assumed.get(arm)
        if assumed is None or assumed[0] is not trajectory:
            assumed = self._scaling_assumed[arm] = (trajectory, 1.0)  # a plan runs at full speed
        # A new scaling moves the motion's end by `shift`; within the lag tolerance the time margin covers it (the
        # lag watch takes over should it grow), beyond it the arm is re-timed now rather than once the lag shows.
        shift = (trajectory.duration - progress.at) * (assumed[1] / scaling - 1.0) if scaling > MIN_KNOWN_SCALING \
            else 0.0
        if abs(shift) > self.monitor.lag_tolerance:
            why, code, rate = f"{arm} runs at speed scaling {scaling:.2f}", "speed_scaling", scaling / assumed[1]
        elif progress.lag > self.monitor.lag_tolerance:
            why, code, rate = f"{arm} is {progress.lag:.2f} s behind its plan", "late", None
        elif -progress.lag > self.monitor.lag_tolerance:
            why, code, rate = f"{arm} is {-progress.lag:.2f} s ahead of its plan", "ahead", None
        else:
            return
        now = self.clock()
        with self._commit_lock:
            if group.executing_trajectory() is not trajectory:
                return
            futures = self.monitor.futures(arm, trajectory, progress, now)
            hit, stopped = self._stop_endangered(arm, futures, now, why)
            self_stop, self_goal = None, {}
            if hit:
                rest = trajectory.progressed(progress.at, now)
                if not self.planner.collision_checker(arm, stopped).is_trajectory_valid(arm, rest):
                    self_stop = f"{why} and its path runs into {', '.join(hit)}, stopped"
                    self_goal = {arm: self._stop_arm(arm, self_stop, self._stopping(arm, rest, now))}
            # (A motion re-timed for its speed scaling before it has started still starts when it was to start.)
            retimed = self.monitor.retimed(arm, trajectory, progress, max(now, trajectory.start_time), rate)
            self._scaling_assumed[arm] = (retimed, scaling)
            dropped = group.retime(retimed)
            self._version += 1
            self._arm_version[arm] += 1
        head = group.head()
        times = {"start_time": head[0].start_time, "end_time": head[0].end_time} if head else {}
        self.emit(ev.LATE, head[1] if head else None,
                  f"{why} (at {progress.at:.2f} s of {trajectory.duration:.2f} s, rate {progress.rate:.2f}): re-timed; "
                  f"{'stopped ' + ', '.join(hit) if hit else 'no other arm endangered'}", "warn", arm=arm,
                  reason_code=code, reason=f"{why}, at {progress.at:.2f} s of {trajectory.duration:.2f} s", **times)
        self._report_stops(hit, f"{why} and could reach it", "late_arm")
        if self_stop:
            self._report_stops(self_goal, self_stop, "late_arm")
        self._requeue_dropped(dropped)

    def _stop_endangered(self, arm, futures, now, why):
        """Under the commit lock: stops every other arm whose remaining motion could meet `arm` going on as any of
        `futures` (the execution monitor's judgement, `endangered`). Returns the stopped arms ({arm: its goal})
        and every other arm's motion from now on, the stopped ones as they decelerate (Trajectory.stopping: what
        their controllers do, and what `arm` must then be free of)."""
        motions = {}
        for other, g in self.groups.items():
            if other != arm:
                m = g.motion()
                if isinstance(m, Trajectory) and m.start_time < now:
                    m = m.progressed(now - m.start_time, now)  # from now on (the rest is past)
                motions[other] = m
        hit = endangered(self.planner, arm, futures, motions)
        stopped = {o: (self._stopping(o, m, now) if o in hit else m) for o, m in motions.items()}
        for other in endangered(self.planner, arm, futures, {o: stopped[o] for o in hit}):
            self.log("warn", f"{other}: even its stop may meet {arm}; stopped all the same (going on may meet it "
                             "too, and a stopped arm moves the least)")
        goals = {}
        for other in hit:
            goals[other] = self._stop_arm(other, f"{why} and could reach it", stopped[other])
        return goals, stopped

    def _stop_arm(self, arm, reason, stopping):
        """Under the commit lock: stops `arm`'s motion, which it leaves along `stopping` (Trajectory.stopping);
        returns its goal (None for a make-way move)."""
        head = self.groups[arm].head()
        self.groups[arm].stop(reason, stopping if isinstance(stopping, Trajectory) else None)
        self._arm_version[arm] += 1
        return head[1] if head else None

    def _report_stops(self, goals, reason, code):
        """The `stopped` events of the arms stopped: {arm: its goal}."""
        for arm, goal in goals.items():
            self.emit(ev.STOPPED, goal, arm=arm, reason_code=code, reason=reason)

    def _protect_from_halted(self, arm, why):
        """Under the commit lock, once `arm`'s motion has ended short of its plan for a reason of its own (its
        controller rejected or aborted the goal, or it was never sent): the other arms' motions were certified
        against `arm` moving as committed, but it stays where it is. Those that could meet it there are stopped.
        Returns them ({arm: its goal})."""
        goals, _ = self._stop_endangered(arm, [("halted", self.groups[arm].joints())], self.clock(), why)
        return goals

    def _stopping(self, arm, motion, now):
        """How `arm`, executing `motion` (its committed trajectory from `now`), stops when its goal is cancelled
        now: Trajectory.stopping within its acceleration limits."""
        if not isinstance(motion, Trajectory):
            return motion
        limits = np.asarray(self.cell.joint_limits(arm), dtype=float)[:, 3]
        return Trajectory.stopping(motion.joint_names, motion.state(now), now, limits)

    # --- making way ---------------------------------------------------------------------------------------
    def _ask_to_make_way(self, arm, goal, result, idle):
        """`arm` was refused `goal` because other arms are in the way: `idle` other arms, not at home, go home (each
        arm's worker does, when it finds no goal) — but only when the goal's naive trajectory, or another IK solution
        of its pose (Planner.other_goal, as the next attempt would find it), is free with them at home, so no arm
        moves for nothing: every arm that alone frees it, else the fewest of them that together
        do (several arms in the way, none enough by itself). An arm at home stays (home is where arms wait)."""
        if not self.make_way or result.naive is None:
            return
        with self._commit_lock:
            committed = {n: g.motion() for n, g in self.groups.items() if n != arm}
        idle = [name for name, group in self.groups.items()
                if name in idle and name not in self._make_way
                and float(np.abs(group.joints() - self._home(name)).max()) > HOME_TOLERANCE]

        naive = result.naive

        def frees(homing):
            world = dict(committed, **{name: self._home(name) for name in homing})
            checker = self.planner.collision_checker(arm, world)
            if checker.is_trajectory_valid(arm, naive) and checker.is_valid(arm, naive.positions[-1],
                                                                            naive.end_time + 1.0):
                return True
            # The naive plan's IK choice ignores the other arms, and may collide with them at home too: another
            # solution of the pose may be the one they free (seen: a goal discarded, the arm in its way idle).
            chosen = NaivePlan(True, "", "", naive.positions[-1], True, naive, 0.0)
            alternative = self.planner.other_goal(checker, arm, naive.positions[0], goal.pose, chosen, world)
            return alternative is not None and checker.is_trajectory_valid(arm, alternative.trajectory)

        chosen, together = [name for name in idle if frees([name])], False
        if not chosen and len(idle) > 1 and frees(idle):
            chosen, together = list(idle), True
            for name in list(chosen):  # drop each arm the others free the goal without
                if frees([n for n in chosen if n != name]):
                    chosen.remove(name)
        for name in chosen:
            self._make_way[name] = goal
            with_others = f", with {', '.join(n for n in chosen if n != name)}" if together else ""
            self.emit(ev.MAKE_WAY, goal, f"goal {goal.id} for {arm}: asking the idle {name} to make way (go home)"
                      + with_others, arm=name, reason_code=result.error, reason=result.reason)
        self._notify()

    def _home(self, arm):
        return self.cell.home[self.cell.arm_slice(arm)]

    def _go_home(self, arm, for_goal):
        """The make-way move: home, planned and committed like any goal (its executor sends it), but no goal of
        the user's (its events have goal_id 0). False when it cannot be planned."""
        self.log("info", f"{arm}: making way for goal {for_goal.id}")
        trajectory, _, failure, error = self._plan_and_commit(arm, self._home(arm))
        if trajectory is None:
            self.emit(ev.FAILED, None, f"{arm}: cannot make way for goal {for_goal.id}: {failure}", "warn", arm=arm,
                      reason_code=error, reason=failure)
            # A matter of timing: the arm tries again (a few times), and the goal it makes way for keeps waiting.
            for_goal.make_way_tries += 1
            if error in ("overrun", "commit_conflict", "rework_failed") and for_goal.make_way_tries < MAKE_WAY_TRIES:
                with self._select_lock:
                    self._make_way[arm] = for_goal
            return False
        return True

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

    def _retry(self, goal, code, reason, pause=True, result=None, refused=True, idle=None):
        """A failed attempt: the goal goes back to the queue with a retry less (none for an any-arm goal refused
        because another arm was in its way while an arm that may take it is still at work), and (`pause`) waits
        there, for the arm that tried it, until something it was blocked by changes (`_ready`). `idle`: the arms
        found idle after the attempt (default: looked at now)."""
        if idle is None:
            idle = {n for n in self.groups if self._idle(n)}
        if refused:
            self.emit(ev.REFUSED, goal, f"goal {goal.id}: {reason}", "warn", reason_code=code, reason=reason,
                      **(_plan_fields(result) if result is not None else {}))
        goal.reason_code = code
        goal.waiting_for.pop(goal.arm, None)
        if pause:
            with self._commit_lock:
                now = self.clock()
                if code == "goal_blocked":  # only where the others will rest matters (Planner.executable)
                    others = [o for o in self.groups if o != goal.arm]
                    record = {"rests": {o: self.groups[o].horizon()[0] for o in others},
                              "busy": [o for o in others if o not in idle], "until": float("inf")}
                else:
                    # As the attempt found the cell: a motion that ended, or one committed, while it planned makes
                    # the goal ready at once (a slow plan may outlast the motion it was refused for).
                    record = goal.planned_against or self._motions_record(now)
                goal.planned_against = None
                goal.waiting_for[goal.arm] = dict(record, environment=self._environment_version)
        if code in BLOCKED_ERRORS and not goal.assign_to and \
                any(o != goal.arm and o not in idle and self.groups[o].available() for o in self._may_take(goal)):
            # Any-arm goal in the way of arms still at work, which may take it themselves: no attempt of its own
            # failed. In a dense row a neighbour's rests, motions and reworks block a shared fruit many times over
            # (five times in 3 s, then discarded though reachable, seen in row30); it waits for a change, and its
            # attempts count once the others are idle. An unavailable arm is not at work (it may never come back),
            # and an assigned goal spends a retry, as the paper's do.
            self._requeue(goal)
        elif self.queue.retry(goal, reason):
            self._requeue(goal, put=False)
        else:
            self.finish(goal, goal.outcome or ev.DISCARDED, goal.reason,
                        code="queue_full" if goal.outcome == ev.REJECTED else "retries_exhausted")

    def _motions_record(self, now):
        """Every arm's motion version and when the first motion under way at `now` ends: what a refused goal waits
        to see change (_ready)."""
        ends = [m.end_time for m in (g.motion() for g in self.groups.values())
                if isinstance(m, Trajectory) and m.end_time > now]
        return {"arms": dict(self._arm_version), "until": min(ends) if ends else float("inf")}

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
