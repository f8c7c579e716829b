"""Measured delays instead of fixed guesses (ROS-free): how long a goal takes to reach a controller, how long a
controller's result takes to come back after a trajectory's end, how long Plan takes. The commander times what it
does from these: a trajectory starts no sooner than a goal can reach the controller, and an arm's next motion
starts no sooner after the current one ends than the result and the next goal can travel."""

import collections
import threading

import numpy as np


class Latency:
    """Recent measurements of one delay (s) and a bound on it: the `quantile` of the last `window` measurements plus
    `margin` (and never below `minimum`); `initial` until `warmup` measurements have been seen."""

    def __init__(self, initial, window=200, quantile=0.95, margin=0.005, minimum=0.0, warmup=5):
        if not (initial >= 0 and window >= 1 and 0 < quantile <= 1 and margin >= 0 and minimum >= 0):
            raise ValueError("latency parameters must be positive")
        self.initial, self.quantile, self.margin, self.minimum = float(initial), quantile, margin, minimum
        self.warmup = int(warmup)
        self._seen = collections.deque(maxlen=int(window))
        self._lock = threading.Lock()

    def add(self, seconds):
        if np.isfinite(seconds) and seconds >= 0:
            with self._lock:
                self._seen.append(float(seconds))

    def count(self):
        with self._lock:
            return len(self._seen)

    def bound(self):
        with self._lock:
            if len(self._seen) < self.warmup:
                return self.initial
            return max(float(np.quantile(self._seen, self.quantile)) + self.margin, self.minimum)
