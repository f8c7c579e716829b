"""Full-cell joint states at one instant, from arms that publish their joint states separately.

Each arm's controller publishes its own `joint_states`, and a loaded machine delays some messages more than
others, so pairing each arm's *latest* message pairs states of different instants (an arm that has already left
looks as if it were still there). Both tools here interpolate every joint, from its own messages, to common
instants instead. ROS-free.

* `aligned_states(joint_names, series, instants=None)`: for recorded data (the demo's arm-arm distances): per-arm
  (joint names, times, positions) series -> full-cell states at common instants.
* `JointStateAligner`: the same live, message by message (the safety monitor): the latest full-cell state at the
  newest instant every arm has reported.
"""

import collections

import numpy as np

STALE = 0.1  # s: a joint not heard of for this long holds its last value rather than hold back the live alignment
HISTORY = 128  # messages kept per joint for the live interpolation (~1 s at 125 Hz)


def aligned_states(joint_names, series, instants=None):
    """(instants, states): the full-cell state (columns in the order of `joint_names`) at each instant, every joint
    interpolated linearly between its own samples. `series` is a list of (names, times, positions) -- one per arm
    or recording, times strictly increasing, positions (len(times), len(names)) -- that together cover every joint
    of `joint_names` once. Default instants: every sample time of every series at which all of them are known
    (between the latest first and the earliest last sample time), sorted; given instants must lie there too.
    ValueError on a joint missing or given twice, on mismatched shapes or on instants outside the common span."""
    names = [str(n) for n in joint_names]
    column = {n: i for i, n in enumerate(names)}
    owner = [None] * len(names)
    parsed = []
    for k, (series_names, times, positions) in enumerate(series):
        times = np.asarray(times, dtype=float).ravel()
        positions = np.asarray(positions, dtype=float).reshape(len(times), -1)
        series_names = [str(n) for n in series_names]
        if positions.shape[1] != len(series_names) or not len(times):
            raise ValueError(f"series {k}: {len(times)} times and positions of shape {positions.shape} for "
                             f"{len(series_names)} joints")
        if np.any(np.diff(times) <= 0):
            raise ValueError(f"series {k}: times must increase strictly")
        for n in series_names:
            if n not in column:
                raise ValueError(f"series {k}: {n!r} is not one of the joints {names}")
            if owner[column[n]] is not None:
                raise ValueError(f"joint {n!r} is given by series {owner[column[n]]} and {k}")
            owner[column[n]] = k
        parsed.append((series_names, times, positions))
    missing = [n for n, o in zip(names, owner) if o is None]
    if missing:
        raise ValueError(f"no series gives the joints {missing}")
    begin = max(times[0] for _, times, _ in parsed)
    end = min(times[-1] for _, times, _ in parsed)
    if instants is None:
        every = np.unique(np.concatenate([times for _, times, _ in parsed]))
        instants = every[(every >= begin) & (every <= end)]
    else:
        instants = np.asarray(instants, dtype=float).ravel()
        if instants.size and (instants.min() < begin or instants.max() > end):
            raise ValueError(f"instants must lie in [{begin}, {end}], where every joint is known")
    states = np.empty((len(instants), len(names)))
    for series_names, times, positions in parsed:
        for j, n in enumerate(series_names):
            states[:, column[n]] = np.interp(instants, times, positions[:, j])
    return instants, states


class JointStateAligner:
    """The latest joint states of a cell's joints, message by message (each message any subset of the joints), and
    the full-cell state at the newest instant that every recently heard joint has reported. Not thread safe."""

    def __init__(self, joint_names):
        self.joint_names = [str(n) for n in joint_names]
        self.index = {name: i for i, name in enumerate(self.joint_names)}
        n = len(self.joint_names)
        self._q = np.full(n, np.nan)
        self._seen = np.zeros(n, dtype=bool)
        self._stamp = np.full(n, -np.inf)  # when each joint's latest value was true
        self._history = [collections.deque(maxlen=HISTORY) for _ in range(n)]  # (t, value) per joint
        self._aligned_until = -np.inf  # aligned states were handed out up to here

    @property
    def ready(self):
        """True once every joint has been seen."""
        return bool(self._seen.all())

    def missing_joints(self):
        return [n for n, seen in zip(self.joint_names, self._seen) if not seen]

    def latest(self):
        """The full-cell state of the latest positions (NaN where a joint was never seen)."""
        return self._q.copy()

    def add(self, names, values, t):
        """Stores one message's positions (finite, one per name; names outside the cell are skipped) at time t."""
        for name, value in zip(names, values):
            i = self.index.get(name)
            if i is not None:
                self._q[i] = value
                self._seen[i] = True
                self._stamp[i] = t
                self._history[i].append((t, value))

    def next_aligned(self, t):
        """(time, full-cell state) of the newest instant at which every joint heard of within STALE of t is known
        from its own messages: the oldest latest stamp among them (a joint that went quiet, e.g. a dead
        controller, holds its last value), each joint interpolated there. (None, None) when that instant was
        handed out already; otherwise it is marked handed out."""
        fresh = self._stamp >= t - STALE
        at = float(self._stamp[fresh].min()) if fresh.any() else t
        if at <= self._aligned_until:
            return None, None
        q = self._q.copy()
        for i in np.nonzero(fresh)[0]:
            times, values = zip(*self._history[i])
            q[i] = np.interp(at, times, values)
        self._aligned_until = at
        return at, q
