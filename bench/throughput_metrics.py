"""The throughput benchmark's metrics (pure functions on recorded data; tested by test/python/test_throughput.py).

Intervals are lists of (start, end) in seconds, sorted and disjoint.
"""
import math
import re

import numpy as np

MOVING_THRESHOLD = 1e-5  # rad: an arm moves between two joint states when a joint changed by more than this
# s: a stop this short between two moving stretches is the arm passing through a rest point (a waypoint of a
# rest-to-rest trajectory, or the next motion starting as one ends: about two joint-state periods at 125 Hz), not
# an idle gap; the motions on either side are one.
PASS_THROUGH_S = 0.025
WORKING = ("planning", "waiting", "moving")  # GroupCommanderStatus.status values that mean it works on a goal

# f23621c's commander log lines (it has no event topic): a failed planning attempt of goal N ("goal N: <reason>"; its
# execution failures are not refusals), and a make-way move sent ("<arm>: making way, home in X s").
REFUSED_LINE = re.compile(r"\[commander\] goal (\d+): (.*)$")
MAKE_WAY_LINE = re.compile(r"\[commander\] (\w+): making way, home in ")


def moving_intervals(stamps, positions, threshold=MOVING_THRESHOLD):
    """When an arm moved, from its joint states (stamps ascending, positions: one row of joints per stamp): it
    moves between two consecutive states when any joint changed by more than `threshold`; touching stretches merge."""
    q = np.asarray(positions, dtype=float)
    if len(stamps) < 2:
        return []
    moved = np.abs(np.diff(q, axis=0)).max(axis=1) > threshold
    out = []
    for i in np.flatnonzero(moved):
        t0, t1 = float(stamps[i]), float(stamps[i + 1])
        if out and out[-1][1] >= t0:
            out[-1] = (out[-1][0], t1)
        else:
            out.append((t0, t1))
    return out


def bridge(intervals, max_gap):
    """(the intervals with every gap shorter than max_gap closed, how many gaps were closed)."""
    out, closed = [], 0
    for a, b in intervals:
        if out and a - out[-1][1] < max_gap:
            out[-1] = (out[-1][0], b)
            closed += 1
        else:
            out.append((a, b))
    return out, closed


def has_work(arm, status, current_goal, queue_assign_to):
    """Whether `arm` had work it could take at one status sample: it works on a goal (a current goal, or its status
    planning, waiting or moving), or the queue holds a goal for it or for any arm (assign_to == arm or '')."""
    return bool(current_goal) or status in WORKING or any(a in (arm, "") for a in queue_assign_to)


def step_intervals(samples, t_end):
    """The intervals in which a sampled flag held, the flag being constant from one sample (t, flag) to the next
    and the last sample's holding until t_end."""
    out = []
    for i, (t, flag) in enumerate(samples):
        t_next = samples[i + 1][0] if i + 1 < len(samples) else t_end
        if not flag or t_next <= t:
            continue
        if out and out[-1][1] >= t:
            out[-1] = (out[-1][0], t_next)
        else:
            out.append((t, t_next))
    return out


def total(intervals):
    return sum(b - a for a, b in intervals)


def intersect(a, b):
    """The intervals in both a and b."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if lo < hi:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def clip(intervals, t0, t1):
    return intersect(intervals, [(t0, t1)]) if t1 > t0 else []


def idle_gaps_with_work(moving, work):
    """For each gap between two consecutive motions (moving intervals), the time in it during which the arm had work
    it could take (s); gaps in which it had none are left out."""
    gaps = [(moving[i][1], moving[i + 1][0]) for i in range(len(moving) - 1)]
    out = []
    for gap in gaps:
        busy = total(intersect([gap], work))
        if busy > 0:
            out.append(busy)
    return out


def utilisation(moving, t0, t1):
    """Moving time / (t1 - t0), the motions clipped to [t0, t1]."""
    return total(clip(moving, t0, t1)) / (t1 - t0) if t1 > t0 else math.nan


def utilisation_with_work(moving, work):
    """Moving time while the arm had work / the time it had work."""
    had = total(work)
    return total(intersect(moving, work)) / had if had > 0 else math.nan


def percentile(values, q):
    return float(np.percentile(values, q)) if len(values) else math.nan


def log_counts(lines, first_id, last_id):
    """(refused planning attempts of goals first_id..last_id, make-way moves) in f23621c's commander log lines."""
    refused = 0
    for line in lines:
        m = REFUSED_LINE.search(line)
        if m and first_id <= int(m.group(1)) <= last_id and not m.group(2).startswith("execution failed"):
            refused += 1
    return refused, sum(1 for line in lines if MAKE_WAY_LINE.search(line))


def event_counts(events, first_id, last_id):
    """(refused planning attempts of goals first_id..last_id, make-way moves, make-way requests) from GoalEvents
    ({"goal_id", "event", ...}): `refused` events; a make-way move is committed with goal_id 0, its request is the
    `make_way` event."""
    refused = sum(1 for e in events if e["event"] == "refused" and first_id <= e["goal_id"] <= last_id)
    moves = sum(1 for e in events if e["event"] == "committed" and e["goal_id"] == 0)
    requests = sum(1 for e in events if e["event"] == "make_way")
    return refused, moves, requests
