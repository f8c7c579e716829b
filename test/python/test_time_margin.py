"""The StateChecker's time margin m: a planned state at t is certified free of the other arms at every instant of
[t - m, t + m]. The oracle is the plain scene (no time, no margin) on dense samples of the other arm's trajectory
around t, independent of the certification's motion bounds."""
import numpy as np
import pytest

from multi_arm_planner.state_checker import StateChecker
from multi_arm_planner.trajectory import Trajectory

from cell_poses import L_FRONT, R_INTO_L_FRONT, arm_home as home


def free_around(cell, right_q, left, t, margin, step=0.001):
    """The oracle: the right arm at right_q against the left arm wherever its trajectory has it within
    [t - margin, t + margin], sampled every `step` s, with the plain scene."""
    full = cell.home.copy()
    full[cell.arm_slice("right_arm")] = right_q
    for tau in np.arange(t - margin, t + margin + step / 2, step):
        full[cell.arm_slice("left_arm")] = left.sample(tau)
        if not cell.check(full):
            return False
    return True


def test_the_configuration_default_is_the_execution_monitors_tolerance(cell):
    from multi_arm_planner.execution_monitor import LAG_TOLERANCE
    assert cell.time_margin == pytest.approx(LAG_TOLERANCE)
    copy = cell.copy()
    copy.time_margin = 0.2
    assert copy.copy().time_margin == 0.2 and cell.time_margin == pytest.approx(LAG_TOLERANCE)
    with pytest.raises(ValueError):
        copy.time_margin = -0.1


def test_a_state_is_valid_only_once_the_other_arm_has_left_by_the_margin(cell):
    # Left leaves L_FRONT at t = 0; right waits where left was. Without a margin right may be there the moment
    # left is out of the way; with a margin m only once left has been out of the way for m (and stays so for m).
    left = cell.time_parameterize("left_arm", [L_FRONT, home(cell, "left_arm")], start_time=0.0)
    times = np.arange(0.0, left.duration, 0.005)

    def first_valid(margin):
        c = cell.copy()
        c.time_margin = margin
        checker = StateChecker.of_world(c, {"left_arm": left}, planned_arm="right_arm")
        valid = [t for t in times if checker.is_valid("right_arm", R_INTO_L_FRONT, t)]
        assert valid
        return valid[0]

    exact = first_valid(0.0)
    assert free_around(cell, R_INTO_L_FRONT, left, exact, 0.0) and not free_around(cell, R_INTO_L_FRONT, left,
                                                                                   exact - 0.005, 0.0)
    for margin in (0.05, 0.1):
        t = first_valid(margin)
        assert t >= exact + margin - 0.005  # nothing earlier can be certified: left was there within the margin
        assert free_around(cell, R_INTO_L_FRONT, left, t, margin)
        assert t <= exact + margin + 0.25  # conservative, not absurdly so (the arm's reach at its peak speed)


def test_trajectories_certified_with_a_margin_are_free_of_the_other_arm_shifted_in_time(cell):
    # Random right-arm moves against a left-arm motion through the shared middle: every one the checker accepts
    # with m = 0.05 is free of the left arm run up to 0.05 s early or late (dense samples, plain scene); some that
    # are accepted without a margin are refused with it (the margin is not vacuous).
    rng = np.random.default_rng(7)
    left = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT, home(cell, "left_arm")],
                                  start_time=0.0)
    strict, exact = cell.copy(), cell.copy()
    strict.time_margin, exact.time_margin = 0.05, 0.0
    strict_checker = StateChecker.of_world(strict, {"left_arm": left}, planned_arm="right_arm")
    exact_checker = StateChecker.of_world(exact, {"left_arm": left}, planned_arm="right_arm")
    limits = np.asarray(cell.joint_limits("right_arm"), dtype=float)
    lower, upper = limits[:, 0], limits[:, 1]
    accepted = refused_only_with_margin = 0
    for _ in range(60):
        goal = home(cell, "right_arm") + rng.uniform(-1.2, 1.2, 6)
        goal = np.clip(goal, lower, upper)
        start = rng.uniform(0.0, left.duration)
        right = cell.time_parameterize("right_arm", [home(cell, "right_arm"), goal], start_time=start)
        with_margin = strict_checker.is_trajectory_valid("right_arm", right)
        without = exact_checker.is_trajectory_valid("right_arm", right)
        assert without or not with_margin  # the margin only ever adds to what is checked
        refused_only_with_margin += without and not with_margin
        if not with_margin:
            continue
        accepted += 1
        for t in np.arange(right.start_time, right.end_time, 0.01):
            assert free_around(cell, right.sample(t), left, t, 0.05, step=0.005), (goal, start, t)
    assert accepted >= 10 and refused_only_with_margin >= 1, (accepted, refused_only_with_margin)


# Seen in the e2e benchmark: the right arm's stretch starts where the left arm's next motion passes 7 mm from it.
PASSING = np.array([[-1.483475, -1.970506, 0.632726, -2.037498, 0.406534, 0.813166],
                    [0.917958, -1.001674, -2.659314, -0.460952, 1.356856, 2.299056],
                    [1.000115, -0.309623, -0.885732, 1.132268, 1.764259, 2.69903]])
PASSED_BY = np.array([1.173759, -0.540985, -2.257901, -0.530546, -0.004856, -0.845805])


def test_a_hold_is_certified_over_its_window_widened_by_the_margin(cell):
    # Holding still, a shift of the other arm within the margin only slides its window: the hold is free exactly
    # when the held state is free of the other arm over [start - m, end + m]. A hold the left arm passes 7 mm from
    # at 3 rad/s is certified (inflating the left arm by how far it moves within the margin refused it), and one
    # it passes through is not, with the first contact about where the oracle puts it.
    left = cell.time_parameterize("left_arm", PASSING, start_time=0.0)
    checker = StateChecker.of_world(cell, {"left_arm": left}, planned_arm="right_arm")
    m = cell.time_margin
    names = cell.arm_joint_names("right_arm")
    for q, free in ((PASSED_BY, True), (PASSED_BY + [0.0, -0.1, 0.0, 0.0, 0.0, 0.0], False)):
        hold = Trajectory(names, [0.0, left.duration + 0.5], [q, q], -0.25)
        middle = 0.5 * (hold.start_time + hold.end_time)
        assert free_around(cell, q, left, middle, 0.5 * hold.duration + m) == free
        assert checker.is_trajectory_valid("right_arm", hold) == free
        if not free:
            span = checker.find_collisions("right_arm", hold)
            times = np.arange(hold.start_time, hold.end_time, 0.001)
            first = next(t for t in times if not free_around(cell, q, left, t, m))
            # Certified motions keep the 1 mm clearance: the contact is reported a little early, never late.
            assert first - 0.02 < span["first_time"] <= first
