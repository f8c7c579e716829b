"""The paper's Planner (Fig. 1, Plan): a naive trajectory for one arm, checked in time against the other arms'
committed trajectories, its colliding stretches reworked, with the planning time estimated beforehand.

ROS-free: the clock, the cell and the committed trajectories are passed in. The parts carry the paper's names:
CollisionChecker, NaivePlan, EstimateReworkTime, Executable, SetStartTime, FindCollisions, FirstValidPoint,
Rework, ApplyPhysicalConstraints, UpdateEstimate."""

import collections
import time

import numpy as np

from .cell import NaivePlan
from .latency import Latency
from .state_checker import StateChecker
from .trajectory import Trajectory, concatenate

PlanResult = collections.namedtuple("PlanResult",
                                    "trajectory to_wait reason reworks estimate planning_time reworked error naive "
                                    "blockers", defaults=((), "", None, ()))
PlanResult.__doc__ = ("Plan's answer: the trajectory (None on failure) with its absolute start time, the seconds "
                      "left to wait before it starts (negative: planning overran its estimate), why it failed, how "
                      "many stretches were reworked, the estimate, the time planning took, and the reworked "
                      "stretches as (start, end) seconds after the trajectory's start; error says which part "
                      "failed: the naive plan's error code (see Cell.naive_plan) or one of start_blocked, "
                      "goal_blocked, rework_failed, rest_blocked; '' on success. naive: the naive trajectory the plan "
                      "started from (None when there was none), e.g. to judge whether another arm is in its way. "
                      "blockers: for goal_blocked, the arms whose rests the goal configuration touches.")


MoreTime = collections.namedtuple("MoreTime", "seconds")
MoreTime.__doc__ = ("A colliding run wants a Rework given this many seconds: the plan's start moves later, so that "
                    "planning ends that long (plus REWORK_MARGIN) after now.")

REWORK_MARGIN = 0.02  # s of the estimate kept for what follows a rework: splicing, the rest check, the commit
WAIT_RESOLUTION = 0.05  # s: how close the search for the shortest certified wait comes to it
WAIT_STEPS = 16  # the steps in which that search first scans the waits (each a check of the motion)
WAIT_SEARCH_SHARE = 0.25  # of the time left before a colliding run's deadline, what that search may take
# s a Rework may go on after its first solution for a quicker one (at most half the time left to its deadline): a
# reworked path's duration varies by a third from run to run, and the start does not wait for the search.
REWORK_REFINE = 0.05


class MovingAverage:
    """The paper's history: an exponential moving average with alpha = 2 / (N + 1), N the items seen so far."""

    def __init__(self, initial):
        self.value = float(initial)
        self.count = 0

    def update(self, x):
        self.count += 1
        alpha = 2.0 / (self.count + 1)
        self.value = alpha * float(x) + (1.0 - alpha) * self.value
        return self.value


class ReworkTimeEstimator:
    """EstimateReworkTime and UpdateEstimate: t_hat = lambda * (t_path * (|T| - 1) + t_rework * N_avgCollisions).

    Never less than the planner's own measured planning time (`plans`: a high quantile of the recent plans that
    needed no rework), so no fixed guess adds dead time before a motion."""

    def __init__(self, scale=2.0, t_path=0.002, t_rework=0.05, collisions=0.5):
        if scale <= 0 or t_path < 0 or t_rework < 0 or collisions < 0:
            raise ValueError("estimator parameters must be positive")
        self.scale = float(scale)
        self.t_path = MovingAverage(t_path)
        self.t_rework = MovingAverage(t_rework)
        self.collisions = MovingAverage(collisions)
        self.plans = Latency(initial=0.05, margin=0.002)

    def estimate(self, points, elapsed=0.0):
        """Seconds from the start of planning until it is done, for a naive trajectory of `points` rest points found
        after `elapsed` seconds of it: the formula covers what follows the naive plan (its checks and reworks)."""
        t = self.scale * (self.t_path.value * max(points - 1, 0) + self.t_rework.value * self.collisions.value)
        return max(elapsed + t, self.plans.bound())

    def rework_time(self):
        """The time to give one Rework: lambda * t_rework."""
        return self.scale * self.t_rework.value

    def update(self, path_checks, path_check_time, reworks, rework_time, planning_time):
        if path_checks:
            self.t_path.update(path_check_time / path_checks)
        self.collisions.update(reworks)
        if reworks:
            self.t_rework.update(rework_time / reworks)
        else:
            self.plans.add(planning_time)


def _piece(trajectory, i, j):
    """Points i..j of a trajectory, as a trajectory starting at point i's absolute time."""
    t0 = trajectory.times[i]
    sl = slice(i, j + 1)
    return Trajectory(trajectory.joint_names, trajectory.times[sl] - t0, trajectory.positions[sl],
                      trajectory.start_time + t0, trajectory.velocities[sl], trajectory.accelerations[sl])


def _settle_time(trajectory, committed):
    """When every motion has ended: the end of `trajectory` or of the latest committed trajectory of the others."""
    return max([trajectory.end_time] + [m.end_time for m in committed.values() if isinstance(m, Trajectory)])


class Planner:
    """Plan (Fig. 1). `committed` maps every other arm to its committed Trajectory or its parked joints."""

    def __init__(self, cell, planner="birrt", budget=1.0, estimator=None, clock=time.monotonic, naive_budget=1.0,
                 reworker=None, start_lead=0.05, sampler="uniform"):
        """`reworker(checker, arm, start, start_time, goal, planner, budget, committed, sampler, refine)` returns a
        ReworkResult;
        the default runs the C++ Rework in-process (rework_client.ServiceReworker goes through the service).
        `start_lead`: seconds (or a callable answering them: the measured delivery latency) between the end of
        planning (the estimate) and the trajectory's start, for sending it to the controller."""
        if planner not in ("rrt", "rrt_star", "birrt", "birrt_star"):
            raise ValueError(f"unknown planner {planner!r} (expected rrt, rrt_star, birrt or birrt_star)")
        if sampler not in ("uniform", "influential"):
            raise ValueError(f"unknown sampler {sampler!r} (expected uniform or influential)")
        self.cell = cell
        self.sampler = sampler
        self.planner = planner
        self.budget = float(budget)
        self.start_lead = start_lead if callable(start_lead) else (lambda lead=float(start_lead): lead)
        self.naive_budget = float(naive_budget)
        self.estimator = estimator or ReworkTimeEstimator()
        self.clock = clock
        self.reworker = reworker or (lambda cc, arm, start, t, goal, planner, budget, committed, sampler, refine:
                                     cc.rework(arm, start, t, goal, planner, budget, sampler, refine=refine))

    def collision_checker(self, arm, committed):
        """CollisionChecker: the cell as the other arms will move, for `arm`."""
        return StateChecker.of_world(self.cell, committed, planned_arm=arm)

    def plan(self, arm, start, target, committed, now=None, min_estimate=0.0, earliest_start=None):
        """A collision-free trajectory for `arm` from joints `start` to `target` — a 4x4 tool pose, or the arm's
        joints (the straight move when it is certified, else the naive plan to their tool pose) — or the reason
        not. `min_estimate`: the planning estimate is at least this (a retry after a rework ran out of time);
        `earliest_start`: the trajectory starts no sooner (the arm is busy until then: its next motion starts
        where and when the current one ends)."""
        timer = self.clock()
        now = timer if now is None else float(now)
        cc = self.collision_checker(arm, committed)                                  # CollisionChecker
        target = np.asarray(target, dtype=float)
        naive = self.straight_naive(arm, start, target, committed) if target.ndim == 1 else None
        if naive is None:
            pose = self.cell.fk(arm, target) if target.ndim == 1 else target
            naive = self.cell.naive_plan(arm, start, pose, 0.0, self.naive_budget)  # NaivePlan
        if not naive.success:
            return PlanResult(None, 0.0, f"naive plan: {naive.reason}", 0, 0.0, self.clock() - timer,
                              error=naive.error)
        # The naive plan's own time counts: a slow one (a detour, 0.3 s seen) left the Rework 34 ms of a 0.39 s
        # estimate that did not count it.
        est_time = max(self.estimator.estimate(len(naive.trajectory.rest_points()), self.clock() - timer),
                       float(min_estimate))
        for stage in ("estimate", "rework"):                                         # EstimateReworkTime
            lead = self.start_lead()
            start_at = now + est_time + lead                                         # SetStartTime
            if earliest_start is not None:
                start_at = max(start_at, float(earliest_start))
            naive.trajectory.start_time = start_at
            error, reason, blockers = self.executable(cc, arm, naive.trajectory, committed)    # Executable
            if error == "goal_blocked" and target.ndim == 2:
                alternative = self.other_goal(cc, arm, start, target, naive, committed)
                if alternative is not None:
                    naive, error, reason = alternative, "", ""
            if reason:
                return PlanResult(None, 0.0, reason, 0, est_time, self.clock() - timer, error=error,
                                  naive=naive.trajectory, blockers=tuple(blockers))
            checked = self.clock()
            free = cc.is_trajectory_valid(arm, naive.trajectory)
            check_time = self.clock() - checked
            if free:  # certified whole: nothing to find or rework (the time per waypoint segment is learned)
                done = (naive.trajectory, [], 0, 0, max(len(naive.trajectory.rest_points()) - 1, 1), check_time,
                        0.0, "")
                break
            # The trajectory starts at its promised time: a rework that ends later is useless, so the time until
            # the goal must be sent is Rework's deadline (and the planning budget its cap).
            deadline = timer + min(self.budget, start_at - lead - now) - REWORK_MARGIN
            done = self._rework_collisions(cc, arm, naive.trajectory, committed, deadline,
                                           need=self.estimator.rework_time() if stage == "estimate" else 0.0,
                                           settle=_settle_time(naive.trajectory, committed))
            if not isinstance(done, MoreTime):
                break
            # A stretch must be reworked and the estimate leaves too little time for it: start later, as late as
            # the Rework wants, and check that timing (the collisions move with it).
            est_time = max(est_time, self.clock() - timer + done.seconds + REWORK_MARGIN)
        result, reworked, reworks, resolved, checks, check_time, rework_time, failure = done
        if failure and reworks and target.ndim == 2 and deadline - timer >= 0.5 * self.budget:
            # A Rework given most of the budget failed: retried soon it fails as surely, and the goal would wait
            # for the cell to change. Another IK solution's free straight move, if any, reaches the pose now. (Only
            # then: it may swing the arm round to another branch, which a shorter Rework's retry avoids.)
            detour = self.free_goal(cc, arm, start, target, naive, committed)
            if detour is not None:
                naive, result, reworked, reworks, failure = detour, detour.trajectory, [], 0, ""
        elapsed = self.clock() - timer
        if failure:
            return PlanResult(None, 0.0, failure, reworks, est_time, elapsed, error="rework_failed",
                              naive=naive.trajectory)
        if not self.rest_is_free(cc, arm, result, committed):
            return PlanResult(None, 0.0, "the goal lies in the path of another arm's motion after arrival", reworks,
                              est_time, elapsed, error="rest_blocked", naive=naive.trajectory)
        result = self._without_stops(cc, arm, result, committed)
        elapsed = self.clock() - timer
        self.estimator.update(checks, check_time, resolved, rework_time, elapsed)       # UpdateEstimate
        return PlanResult(result, start_at - lead - now - elapsed, "", reworks, est_time, elapsed, tuple(reworked),
                          naive=naive.trajectory)

    def _rework_collisions(self, cc, arm, naive, committed, deadline, need=0.0, settle=-np.inf):
        """FindCollisions, FirstValidPoint and Rework over the naive trajectory's waypoint segments, each
        colliding run reworked by `deadline` (clock time) — or, when that arrives sooner, the simple alternative:
        the arm waits where the run starts (as briefly as certified, at most until the others' motions have ended:
        `settle`) and then goes on as the naive trajectory does. (trajectory, reworked stretches, reworks, colliding
        runs resolved (by a rework or a wait), checks, check time, time spent resolving them, failure reason or '');
        MoreTime when `need` is given and a run must be resolved with less than `need` seconds left for it, or
        its Rework — the first, with no wait found — ran out of less than half the budget: a later start can give it
        that time."""
        rest = naive.rest_points()
        pieces, reworked, reworks, resolved, checks, check_time, rework_time = [], [], 0, 0, 0, 0.0, 0.0
        segments = [_piece(naive, a, b) for a, b in zip(rest, rest[1:])]
        k, clock_at = 0, naive.start_time
        while k < len(segments):
            seg = segments[k]
            seg.start_time = clock_at
            t = self.clock()
            collides = cc.find_collisions(arm, seg)["collides"]                      # FindCollisions
            checks += 1
            check_time += self.clock() - t
            if not collides:
                pieces.append(seg)
                clock_at = seg.end_time
                k += 1
                continue
            # FirstValidPoint, on the naive trajectory from segment k on as it is now timed.
            shifted = Trajectory(naive.joint_names, naive.times, naive.positions,
                                 clock_at - naive.times[rest[k]], naive.velocities, naive.accelerations)
            last = rest.index(cc.first_valid_point(arm, shifted, rest[k + 1])) - 1
            goal = segments[last].positions[-1]
            t = self.clock()
            # The search for a wait gets a share of the time left: the rest is the Rework's.
            waited = self._wait_then_go(cc, arm, segments[k:], clock_at, settle,
                                        t + WAIT_SEARCH_SHARE * (deadline - t))
            resolved += 1
            left = deadline - self.clock()
            if (need and left < need) or left <= 0.002:
                rework_time += self.clock() - t
                if need:  # a later start gives the wait's search and a rework their time (a wait absorbs it)
                    return MoreTime(need)
                if waited is not None:
                    pieces.append(waited)  # no time for a rework, but waiting for the others works
                    break
                return (None, reworked, reworks, resolved, checks, check_time, rework_time,
                        "no time left for a rework before the start")
            r = self.reworker(cc, arm, seg.positions[0], clock_at, goal, self.planner, left, committed,  # Rework
                              self.sampler, min(REWORK_REFINE, 0.5 * left))
            # What the estimate learns is the time until a solution: refining only takes time that was left.
            rework_time += self.clock() - t - (r.planning_time - r.solution_time)
            after = sum(p.duration for p in segments[last + 1:])  # the naive rest after the run
            if waited is not None and (not r.success or waited.end_time <= r.trajectory.end_time + after):
                pieces.append(waited)  # waiting, then the naive rest, arrives no later than the rework
                break
            reworks += 1
            if not r.success:
                if need and not reworked and left < 0.5 * self.budget and r.planning_time >= 0.9 * left:
                    # It ran out of time: a later start gives the Rework twice that (the wait's search takes its
                    # share first; the deadline caps it at the budget). Given only the estimate's once more, it
                    # failed again as surely (seen in e2e runs).
                    return MoreTime(2.0 * left / (1.0 - WAIT_SEARCH_SHARE))
                return (None, reworked, reworks, resolved, checks, check_time, rework_time,
                        f"rework failed: {r.reason}")
            # ApplyPhysicalConstraints: every reworked edge already is a rest-to-rest move within the limits
            # (checked whole by the rework); nothing to adapt.
            pieces.append(r.trajectory)                                               # Extend
            reworked.append((r.trajectory.start_time - naive.start_time, r.trajectory.end_time - naive.start_time))
            clock_at = r.trajectory.end_time
            k = last + 1
        return (concatenate(pieces) if pieces else naive, reworked, reworks, resolved, checks, check_time, rework_time,
                "")

    def _without_stops(self, cc, arm, trajectory, committed):
        """The same path without stopping at its intermediate waypoints (its moves overlapping at the corners,
        Cell.timings_without_stops, in their order; waits dropped) when that arrives sooner and is certified:
        free of the others in time, of the environment and of itself, and at rest after arrival. Else `trajectory`."""
        rest = trajectory.rest_points()
        if len(rest) < 3:
            return trajectory
        for smooth in self.cell.timings_without_stops(arm, trajectory.positions[rest], trajectory.start_time):
            if smooth.end_time < trajectory.end_time - 1e-6 and cc.is_trajectory_valid(arm, smooth) and \
                    self.rest_is_free(cc, arm, smooth, committed):
                return smooth
        return trajectory

    def _wait_then_go(self, cc, arm, segments, clock_at, settle, deadline):
        """The naive rest of the path (`segments`, from clock time `clock_at` on) after waiting where it starts, as
        briefly as found certified (StateChecker.wait_then_go: waits up to `settle`, when every other motion has
        ended and waiting longer changes nothing, in WAIT_STEPS steps until `deadline`, the first free one bisected
        down to WAIT_RESOLUTION): one trajectory (the wait included), or None. The arm goes once the arm in its way
        has passed, not once every motion has ended (5 s later in the test, behind the other arm's motions far
        away)."""
        if not settle > clock_at:
            return None
        pieces = []
        for seg in segments:
            pieces.append(Trajectory(seg.joint_names, seg.times, seg.positions,
                                     pieces[-1].end_time if pieces else clock_at, seg.velocities, seg.accelerations))
        return cc.wait_then_go(arm, concatenate(pieces), settle - clock_at, max(0.0, deadline - self.clock()),
                               WAIT_STEPS, WAIT_RESOLUTION)

    def rest_is_free(self, cc, arm, trajectory, committed):
        """After arriving the arm rests at its goal while the others may still move: that rest must be free too,
        until every committed motion has ended."""
        settle = _settle_time(trajectory, {o: m for o, m in committed.items() if o != arm})
        if settle <= trajectory.end_time:
            return True
        goal = trajectory.positions[-1]
        hold = Trajectory(trajectory.joint_names, [0.0, settle - trajectory.end_time], [goal, goal],
                          trajectory.end_time)
        return cc.is_trajectory_valid(arm, hold)

    def executable(self, cc, arm, naive, committed):
        """Executable: the start is free when the trajectory starts, and the goal stays free once every arm has
        finished (the arm will rest there). ('', '', ()) or (error code, why not, the arms in the way of its rest)."""
        start, goal = naive.positions[0], naive.positions[-1]
        if not cc.is_valid(arm, start, naive.start_time):
            why = "the start configuration collides with another arm when the trajectory would start"
            return "start_blocked", why, ()
        if not cc.is_valid(arm, goal, _settle_time(naive, committed) + 1.0):
            blockers = self._resting_in(arm, goal, committed)
            return "goal_blocked", f"the goal configuration collides with where {', '.join(blockers)} will rest", \
                blockers
        return "", "", ()

    def _resting_in(self, arm, goal, committed):
        """The other arms whose rest (the end of their committed motion, or where they are parked) the goal
        configuration touches; all of them when none does at the rests themselves (then the time margin, or an arm
        passing, refused it)."""
        full = self.cell.home.copy()
        full[self.cell.arm_slice(arm)] = goal
        for other, motion in committed.items():
            if other != arm:
                full[self.cell.arm_slice(other)] = motion.positions[-1] if isinstance(motion, Trajectory) else motion
        touching = set()
        for c in self.cell.check_contacts(full, 256)["contacts"]:
            a, b = self.cell.arm_of_body(c["body_a"]), self.cell.arm_of_body(c["body_b"])
            if arm in (a, b) and a != b:
                touching.add(b if a == arm else a)
        others = [o for o in committed if o != arm]
        return [o for o in others if o in touching] or others

    def straight_naive(self, arm, start, goal, committed, start_time=0.0):
        """The straight joint move start -> goal as a NaivePlan, when it is certified free of the arm itself, the
        environment and the other arms where they will rest (the timing is FindCollisions' business); else None."""
        full = self.cell.home.copy()
        for other, motion in committed.items():
            full[self.cell.arm_slice(other)] = motion.positions[-1] if isinstance(motion, Trajectory) else motion
        sl = self.cell.arm_slice(arm)
        a, b = full.copy(), full.copy()
        a[sl], b[sl] = start, goal
        if not self.cell.check_segment(a, b):
            return None
        trajectory = self.cell.time_parameterize(arm, np.array([start, goal]), start_time)
        return NaivePlan(True, "", "", np.array(goal), True, trajectory, 0.0)

    def _other_solutions(self, cc, arm, start, pose, naive, committed):
        """The pose's IK solutions other than the naive plan's (nearest to `start` first) that are free where the
        other arms will rest."""
        settle = _settle_time(naive.trajectory, committed)
        return [q for q in self.cell.ik(arm, pose, seed=start)
                if np.abs(q - naive.goal).max() >= 1e-6 and cc.is_valid(arm, q, settle + 1.0)]

    def free_goal(self, cc, arm, start, pose, naive, committed):
        """The naive trajectory collides with the others in time (the naive plan's IK choice ignores them):
        another solution of the same pose reached by a straight move that is certified free of them as they move,
        at the same start time, and at rest after arrival — the soonest arriving — as a NaivePlan; None when there
        is none. A few checks against a Rework's tenths of a second: in an e2e run, 3 of the 9 failed Reworks had
        such a way to their pose (and 4 no way at all). Plan takes it when a Rework given most of the budget
        failed."""
        best = None
        for q in self._other_solutions(cc, arm, start, pose, naive, committed):
            alternative = self.straight_naive(arm, start, q, committed, naive.trajectory.start_time)
            if alternative is None or (best is not None and
                                       alternative.trajectory.end_time >= best.trajectory.end_time):
                continue
            if cc.is_trajectory_valid(arm, alternative.trajectory) and \
                    self.rest_is_free(cc, arm, alternative.trajectory, committed):
                best = alternative
        return best

    def other_goal(self, cc, arm, start, pose, naive, committed):
        """The naive plan's IK solution collides with where another arm will rest: another solution of the same
        pose that does not (the naive plan's own choice ignores the other arms), reached by a certified straight
        move, or else by a naive plan to that solution (all of them within a quarter of the naive budget: a
        refusal must not cost the arm seconds), as a NaivePlan with the same start time; None when there is none."""
        start_time = naive.trajectory.start_time
        others = self._other_solutions(cc, arm, start, pose, naive, committed)
        for q in others:
            alternative = self.straight_naive(arm, start, q, committed, start_time)
            if alternative is not None and self.executable(cc, arm, alternative.trajectory, committed)[0] == "":
                return alternative
        deadline = self.clock() + self.naive_budget / 4
        for q in others:
            left = deadline - self.clock()
            if left <= 0.0:
                break
            alternative = self.cell.naive_plan(arm, start, q, start_time, left)
            if alternative.success and self.executable(cc, arm, alternative.trajectory, committed)[0] == "":
                return alternative
        return None
