"""Tests of multi_arm_planner.joint_state_aligner: full-cell states at common instants from arms that publish their
joint states separately (the recorded-data function `aligned_states`; the live `JointStateAligner` is exercised
through the safety monitor's tests). The oracle: joints that move linearly in time, where linear interpolation is
exact, so every aligned state is known in closed form."""

import numpy as np
import pytest

from multi_arm_planner.joint_state_aligner import aligned_states

NAMES = ["l1", "l2", "r1", "r2"]
RATE = np.array([0.3, -0.2, 0.5, 0.1])  # rad/s of each joint
OFFSET = np.array([0.0, 1.0, -1.0, 2.0])


def exact(t):
    return OFFSET + RATE * np.asarray(t)[..., None]


def recording(names, times):
    columns = [NAMES.index(n) for n in names]
    return names, times, exact(times)[:, columns]


@pytest.fixture
def series():
    rng = np.random.default_rng(7)
    left_times = 0.003 + np.arange(0, 2.0, 0.008)  # 125 Hz
    right_times = np.sort(0.1 + np.arange(0, 2.0, 0.01) + rng.uniform(0, 0.004, 200))  # 100 Hz, jittered, later
    return [recording(["r2", "r1"], right_times), recording(["l1", "l2"], left_times)]  # any order of series, joints


def test_every_joint_is_interpolated_to_the_same_instants(series):
    instants, states = aligned_states(NAMES, series)
    right_times, left_times = series[0][1], series[1][1]
    begin, end = max(left_times[0], right_times[0]), min(left_times[-1], right_times[-1])
    every = np.unique(np.concatenate([left_times, right_times]))
    np.testing.assert_array_equal(instants, every[(every >= begin) & (every <= end)])
    assert states.shape == (len(instants), 4)
    np.testing.assert_allclose(states, exact(instants), atol=1e-12)


def test_given_instants(series):
    at = np.linspace(0.2, 1.9, 50)
    instants, states = aligned_states(NAMES, series, at)
    np.testing.assert_array_equal(instants, at)
    np.testing.assert_allclose(states, exact(at), atol=1e-12)
    with pytest.raises(ValueError, match="instants must lie"):
        aligned_states(NAMES, series, [0.05])  # before the right arm's first sample


@pytest.mark.parametrize("change, message", [
    (lambda s: s[:1], "no series gives the joints"),
    (lambda s: s + [recording(["l1"], np.array([0.5, 0.6]))], "is given by series"),
    (lambda s: [(["l1", "x"], [0.5, 0.6], [[0, 0], [1, 1]])] + s[:1], "not one of the joints"),
    (lambda s: [(["l1", "l2"], [0.5, 0.5], [[0, 0], [1, 1]])] + s[:1], "increase strictly"),
    (lambda s: [(["l1", "l2"], [0.5, 0.6], [[0, 0, 0], [1, 1, 1]])] + s[:1], "shape"),
])
def test_bad_series_raise(series, change, message):
    with pytest.raises(ValueError, match=message):
        aligned_states(NAMES, change(series))
