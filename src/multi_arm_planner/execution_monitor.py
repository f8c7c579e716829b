"""Real arms are late: each arm's actual progress along its committed trajectory, and what a late arm means for the
plans that relied on its timing.

A plan is checked against the other arms' committed trajectories *in time*. Real controllers start late and run
slower than planned (UR speed scaling, network latency), so the Commander watches every executing arm: where along
its trajectory the measured joints are (`progress`) and how far behind the plan that is (`lag`). When an arm falls
behind (or runs ahead) by more than a tolerance, every other arm's remaining motion is checked against the late
arm going on from where it really is at any of several rates (stopped, slowed, full speed: RATES); an arm whose
motion could then meet it is endangered and is stopped. The late arm's trajectory is re-timed to its real
progress, so new plans use its real timing. ROS-free."""

import collections

import numpy as np

from .trajectory import Trajectory

LAG_TOLERANCE = 0.05     # s behind the plan before the plans that relied on its timing are re-checked
RATES = (0.0, 0.25, 0.5, 1.0)  # how a late arm may go on from where it is: stopped, slowed, full speed
SAMPLE_STEP = 0.005      # s between the samples progress is located on
AT_POINT = 2e-4          # rad: a measured state this close to a sample is there (encoder noise is less)
RATE_WINDOW = 0.3        # s of progress history the observed rate is measured over
STILL = 1e-3             # rad: an arm that moved less than this between two observations stood still
LEAD_WINDOW = 0.5        # s beyond the plan that an arm running ahead of it is looked for

Progress = collections.namedtuple("Progress", "at lag rate")
Progress.__doc__ = ("Where an arm is along its trajectory: `at` seconds of trajectory time, `lag` seconds behind "
                    "the plan (negative: ahead of it; 0 before its start), `rate` its observed speed relative to the "
                    "plan (measured once it moves).")


class _Track:
    """One arm's progress along one trajectory: dense samples, and the history of where it was seen."""

    def __init__(self, trajectory):
        self.trajectory = trajectory
        n = max(int(np.ceil(trajectory.duration / SAMPLE_STEP)), 1)
        self.times = np.linspace(0.0, trajectory.duration, n + 1)
        self.samples = np.array([trajectory.sample(trajectory.start_time + t) for t in self.times])
        self.at = 0.0
        self.history = collections.deque()  # (clock time, trajectory time, the trajectory's joints then)


class ExecutionMonitor:
    def __init__(self, lag_tolerance=LAG_TOLERANCE):
        if not lag_tolerance > 0:
            raise ValueError("lag_tolerance must be positive")
        self.lag_tolerance = float(lag_tolerance)
        self._tracks = {}
        self._carried = {}  # arm -> (re-timed trajectory, the progress history in its time)

    def forget(self, arm):
        self._tracks.pop(arm, None)
        self._carried.pop(arm, None)

    def observe(self, arm, trajectory, q, t):
        """Locates the measured joints `q` (seen at clock time t) on `trajectory`, the arm's committed trajectory
        (re-timed ones included: lag is measured against what the others plan against now): a Progress. Progress
        only moves forward and is looked for up to LEAD_WINDOW beyond the plan (an arm may run ahead of a re-timed
        prediction, or arrive early); among the samples nearest to q the one nearest to the plan's time is taken
        (an arm resting where the trajectory waits is on time). The rate is measured over the history since the
        arm left its start: the time it stood there first (a late start) says nothing about its speed."""
        track = self._tracks.get(arm)
        if track is None or track.trajectory is not trajectory:
            track = self._tracks[arm] = _Track(trajectory)
            carried = self._carried.pop(arm, None)
            if carried is not None and carried[0] is trajectory:
                track.history = carried[1]
        due = t - trajectory.start_time  # trajectory time expected by now
        if due <= 0.0:
            return Progress(0.0, 0.0, 1.0)
        first = int(np.searchsorted(track.times, track.at - 1e-9))
        last = max(int(np.searchsorted(track.times, due + LEAD_WINDOW, side="right")), first + 1)
        window = track.samples[first:last]
        dist = np.abs(window - np.asarray(q, dtype=float)[None, :]).max(axis=1)
        near = first + np.nonzero(dist <= dist.min() + AT_POINT)[0]
        k = near[np.argmin(np.abs(track.times[near] - min(due, trajectory.duration)))]
        track.at = float(track.times[k])
        track.history.append((t, track.at, track.samples[k]))
        h = track.history
        while len(h) > 2 and (h[0][0] < t - RATE_WINDOW or np.abs(h[1][2] - h[0][2]).max() <= STILL):
            h.popleft()  # too old, or standing before it moved (a late start says nothing about its speed)
        (t0, a0, _), (t1, a1, _) = h[0], h[-1]
        rate = (a1 - a0) / (t1 - t0) if t1 - t0 > 0.5 * RATE_WINDOW else 1.0
        if track.at >= trajectory.duration - 1e-9:  # at its end: early if the plan is not there yet, never late
            lag = min(due - trajectory.duration, 0.0)
        else:
            lag = due - track.at
        return Progress(track.at, lag, float(min(max(rate, 0.0), 1.5)))

    def retimed(self, arm, trajectory, progress, now, rate=None):
        """The late arm's trajectory from where it is, at `rate` (default its observed rate; full speed if it has
        not started moving yet), from `now`: what the others plan against from then on. The arm's progress history
        carries over into the new trajectory's time, so its rate is measured over the whole window: measured afresh
        after every re-timing, a slowed arm would be re-timed at full speed again and again."""
        if rate is None:
            rate = progress.rate if progress.rate > 0.05 else 1.0
        retimed = trajectory.progressed(progress.at, now, rate)
        track = self._tracks.get(arm)
        if track is not None and track.trajectory is trajectory:
            self._carried[arm] = (retimed, collections.deque((t, (a - progress.at) / rate, q)
                                                             for t, a, q in track.history))
        return retimed

    @staticmethod
    def futures(arm, trajectory, progress, now):
        """How the late (or early) arm may go on from where it is: parked there, or its remaining trajectory at
        each of RATES and at its observed rate when that is faster, from `now`. [(rate, Trajectory or joints)]."""
        out = []
        for rate in RATES + ((progress.rate,) if progress.rate > RATES[-1] else ()):  # an arm ahead: its own rate
            if rate == 0.0:
                out.append((rate, trajectory.sample(trajectory.start_time + progress.at)))
            elif progress.at < trajectory.duration:
                out.append((rate, trajectory.progressed(progress.at, now, rate)))
        return out


def endangered(planner, late_arm, futures, motions):
    """The arms whose remaining committed motion (`motions`: arm -> Trajectory from now, or joints when parked)
    could meet the late arm going on as any of `futures`, judged as the Planner judges a plan: its
    CollisionChecker over the other arms, and its check of the rest after the motion ends."""
    hit = []
    for arm, motion in motions.items():
        if arm == late_arm or not isinstance(motion, Trajectory):
            continue
        others = {o: m for o, m in motions.items() if o not in (arm, late_arm)}
        for _, future in futures:
            committed = dict(others, **{late_arm: future})
            checker = planner.collision_checker(arm, committed)
            if not (checker.is_trajectory_valid(arm, motion) and planner.rest_is_free(checker, arm, motion, committed)):
                hit.append(arm)
                break
    return hit
