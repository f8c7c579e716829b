"""How close in time the arms came to each other: the safety monitor's measure of how much of the planner's time
margin was used. ROS-free.

Two bodies of different arms "came within o in time" when one of them is, now, where the other was o seconds ago
(they would have touched had either run o late). For every recorded full-cell state the witness composes, for each
arm, the state with that arm as it was up to HORIZON s ago and every other arm as now, and checks those with the
cell's collision model (`Cell.check_many`): the least o at which such a state collides is the time margin at that
instant. Both orders are covered, since either arm may be the one from the past."""

import collections
import math

import numpy as np

HORIZON = 0.3  # s back in time a place is remembered; a larger margin is reported as "more than this" (inf)
STEP = 0.02    # s between the remembered states (the margin's resolution)


class TimeMarginWitness:
    def __init__(self, cell, horizon=HORIZON, step=STEP):
        if not (step > 0 and horizon >= step):
            raise ValueError(f"need 0 < step <= horizon, got step {step!r}, horizon {horizon!r}")
        self.cell = cell
        self.horizon = float(horizon)
        self.step = float(step)
        self._slices = [cell.arm_slice(arm) for arm in cell.arms]
        self._past = collections.deque()  # (t, q), STEP apart, the newest last
        self.min_time_margin = math.inf   # over every state seen
        self.latest = math.inf            # at the latest remembered state

    def add(self, t, q):
        """A full-cell state at time t that the monitor found collision free. Every STEP s it is compared with the
        remembered ones and remembered; returns the time margin at t (inf: more than the horizon), or None when it
        was too soon after the last one remembered."""
        if self._past and t - self._past[-1][0] < self.step:
            return None
        while self._past and t - self._past[0][0] > self.horizon + 1e-9:
            self._past.popleft()
        q = np.asarray(q, dtype=float)
        margin = math.inf
        if self._past and len(self._slices) > 1:
            past = np.array([p for _, p in self._past])
            ages = t - np.array([s for s, _ in self._past])
            composed = []
            for arm in self._slices:  # that arm from the past, the others now
                states = np.repeat(q[None, :], len(past), axis=0)
                states[:, arm] = past[:, arm]
                composed.append(states)
            valid = np.asarray(self.cell.check_many(np.vstack(composed)), dtype=bool).reshape(len(self._slices), -1)
            touched = ~valid.all(axis=0)
            if touched.any():
                margin = float(ages[touched].min())
        self._past.append((float(t), q.copy()))
        self.latest = margin
        self.min_time_margin = min(self.min_time_margin, margin)
        return margin
