"""Tests of motion in time through the public Python API: Trajectory, Cell.time_parameterize / check_limits /
naive_plan / rework, and StateChecker.

Expected values come from /work/shared/CONTRACT.md (cell geometry, limits, "Python API") and from independent
re-checks (finite differences of sample(), dense state-by-state cell.check), not from the code under test."""

import math
import time

import numpy as np
import pytest

from multi_arm_planner import Cell, NaivePlan, ReworkResult, StateChecker, Trajectory
from ompl_seed import seed_ompl

# Seeded at import, before any test plans: the whole test process (every module collected with this one) draws the
# same random numbers on every run, so a rework is called once and must succeed. Rework still restarts its planner
# in wall-clock time slices, so a loaded machine can move a solution to a later run: REWORK_BUDGET allows for that
# (the three tries these tests used to make had as long; an unloaded solve takes 0.02-0.5 s).
seed_ompl(20240607)
REWORK_BUDGET = 6.0

PI = math.pi
H = np.array([0.0, -PI / 2, 0.0, 0.0, 0.0, 0.0])  # home, every arm
# Left arm's tool in front of it at half its home height (the paper's Table I trial).
L = np.array([1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998,
              1.2200879940265308, -1.5707963267948961])
# Right-arm goal close to L: its straight path from H runs into the left arm parked at L.
G = np.array([-0.654, -1.828, -1.761, 0.448, 0.654, 1.571])
# A left "blocker": collides with the right arm at G, not at H.
B = np.array([0.809, -1.543, 1.529, 0.014, 0.809, -1.57])
FOLDED = np.array([0.0, -PI / 2, PI, 0.0, 0.0, 0.0])  # elbow folded back onto the arm: self-collision

# Contract: velocity limits 3.15 rad/s (pan, lift, elbow) and 3.2 rad/s (wrists).
CONTRACT_VMAX = np.array([3.15, 3.15, 3.15, 3.2, 3.2, 3.2])
PLANNERS = ["rrt", "rrt_star", "birrt", "birrt_star"]
NAMES2 = ["a", "b"]


def full(left, right):
    return np.concatenate([np.asarray(left, dtype=float), np.asarray(right, dtype=float)])


def translation(xyz):
    pose = np.eye(4)
    pose[:3, 3] = xyz
    return pose


def concat(joint_names, parts, start_time=0.0):
    """One Trajectory from timed pieces [(Trajectory, ...)] laid end to end: each piece's first point must coincide
    (time and position) with the previous piece's last point and is dropped."""
    times, pos, vel, acc = [], [], [], []
    for k, part in enumerate(parts):
        t_abs = part.start_time + part.times - start_time
        first = 0 if k == 0 else 1
        if k:
            assert abs(t_abs[0] - times[-1]) < 1e-9
            np.testing.assert_allclose(part.positions[0], pos[-1], atol=1e-12)
        times.extend(t_abs[first:])
        pos.extend(part.positions[first:])
        vel.extend(part.velocities[first:])
        acc.extend(part.accelerations[first:])
    return Trajectory(joint_names, times, pos, start_time, vel, acc)


def hold(joint_names, q, t0, t1):
    """Rest at q from absolute t0 to t1."""
    return Trajectory(joint_names, [0.0, t1 - t0], [q, q], start_time=t0)


def dense_recheck(cell, traj, left_at, dt=2e-3):
    """Every dt from traj's start to its end (end included), the full state (left_at(t), traj.sample(t)) passes
    cell.check. Returns the list of failing times (empty when all pass)."""
    ts = np.arange(traj.start_time, traj.end_time, dt)
    ts = np.append(ts, traj.end_time)
    states = np.array([full(left_at(t), traj.sample(t)) for t in ts])
    ok = cell.check_many(states)
    return list(ts[~ok])


# --- Trajectory ---------------------------------------------------------------------------------
def within_limits_by_differences(cell, arm, trajectory, dt=1e-3):
    """Independent of check_limits: velocity, acceleration and jerk by finite differences of samples every `dt`
    within the arm's limits (1% for the differences' error)."""
    lim = np.asarray(cell.joint_limits(arm))
    Q = np.array([trajectory.sample(t) for t in np.arange(trajectory.start_time, trajectory.end_time, dt)])
    for order, k in ((1, 2), (2, 3), (3, 4)):
        d = np.abs(np.diff(Q, n=order, axis=0)).max(axis=0) / dt ** order
        assert np.all(d <= lim[:, k] * 1.01 + 1e-6), (order, d, lim[:, k])


def test_trajectory_construction_per_contract():
    q = [[0.0, 1.0], [1.0, 2.0], [3.0, -1.0]]
    t = Trajectory(NAMES2, [0.0, 1.0, 2.5], q, start_time=10.0)
    assert t.joint_names == NAMES2
    assert len(t) == 3
    np.testing.assert_allclose(t.times, [0.0, 1.0, 2.5])
    np.testing.assert_allclose(t.positions, q)
    assert t.positions.shape == (3, 2)
    # velocities and accelerations default to zero: the arm stops at every point
    np.testing.assert_array_equal(t.velocities, np.zeros((3, 2)))
    np.testing.assert_array_equal(t.accelerations, np.zeros((3, 2)))
    assert t.start_time == 10.0
    assert t.duration == pytest.approx(2.5)
    assert t.end_time == pytest.approx(12.5)
    assert t.rest_points() == [0, 1, 2]
    # default start_time is 0
    t0 = Trajectory(NAMES2, [0.0, 1.0], q[:2])
    assert t0.start_time == 0.0 and t0.end_time == pytest.approx(1.0)


def test_trajectory_explicit_velocities_and_accelerations_are_kept():
    qd = [[0.0, 0.0], [0.5, -0.5], [0.0, 0.0]]
    qdd = [[0.0, 0.0], [0.1, 0.2], [0.0, 0.0]]
    t = Trajectory(NAMES2, [0.0, 1.0, 2.0], [[0, 0], [1, 1], [2, 0]], 0.0, qd, qdd)
    np.testing.assert_allclose(t.velocities, qd)
    np.testing.assert_allclose(t.accelerations, qdd)
    assert t.rest_points() == [0, 2]  # the middle point moves
    q, v, a = t.state(1.0)
    np.testing.assert_allclose(q, [1, 1], atol=1e-12)
    np.testing.assert_allclose(v, [0.5, -0.5], atol=1e-12)
    np.testing.assert_allclose(a, [0.1, 0.2], atol=1e-12)


def test_trajectory_start_time_is_settable_and_moves_the_whole_motion():
    t = Trajectory(NAMES2, [0.0, 1.0], [[0, 0], [1, 2]], start_time=1.0)
    mid = t.sample(1.5)
    t.start_time = 4.0
    assert t.start_time == 4.0
    assert t.end_time == pytest.approx(5.0)
    assert t.duration == pytest.approx(1.0)
    np.testing.assert_allclose(t.times, [0.0, 1.0])  # points keep their time_from_start
    np.testing.assert_allclose(t.sample(4.5), mid, atol=1e-12)
    np.testing.assert_allclose(t.sample(1.5), [0, 0], atol=1e-12)  # now before the start


def test_trajectory_sample_at_points_before_and_after():
    rng = np.random.default_rng(7)
    pos = rng.uniform(-1, 1, (5, 3))
    vel = rng.uniform(-0.5, 0.5, (5, 3))
    times = [0.0, 0.4, 1.1, 1.5, 2.7]
    t = Trajectory(["x", "y", "z"], times, pos, start_time=3.0, velocities=vel)
    for ti, qi in zip(times, pos):
        np.testing.assert_allclose(t.sample(3.0 + ti), qi, atol=1e-12)
    np.testing.assert_allclose(t.sample(3.0 - 0.1), pos[0], atol=1e-12)
    np.testing.assert_allclose(t.sample(-100.0), pos[0], atol=1e-12)
    np.testing.assert_allclose(t.sample(3.0 + 2.7 + 0.1), pos[-1], atol=1e-12)
    np.testing.assert_allclose(t.sample(1e6), pos[-1], atol=1e-12)
    # state() at a point gives that point's velocities
    q, qd, qdd = t.state(3.0 + 1.1)
    np.testing.assert_allclose(q, pos[2], atol=1e-12)
    np.testing.assert_allclose(qd, vel[2], atol=1e-12)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)


def test_trajectory_state_returns_positions_velocities_accelerations():
    # Rest-to-rest between two points: the quintic (minimum-jerk) move; at mid-time q is halfway, the speed
    # is 15/8 of the mean speed and the acceleration is zero.
    t = Trajectory(NAMES2, [0.0, 2.0], [[0.0, 1.0], [1.0, -1.0]], start_time=1.0)
    s = t.state(2.0)
    assert isinstance(s, tuple) and len(s) == 3
    q, qd, qdd = s
    np.testing.assert_allclose(q, [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(qd, [1.875 * 0.5, 1.875 * -1.0], atol=1e-12)
    np.testing.assert_allclose(qdd, [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(t.sample(2.0), q)
    # qd and qdd are the derivatives of q (central differences)
    h = 1e-5
    for tt in (1.3, 2.4, 2.9):
        q0, qd0, qdd0 = t.state(tt)
        np.testing.assert_allclose((t.sample(tt + h) - t.sample(tt - h)) / (2 * h), qd0, atol=1e-6)
        np.testing.assert_allclose((t.state(tt + h)[1] - t.state(tt - h)[1]) / (2 * h), qdd0, atol=1e-5)
    # at rest outside the trajectory
    for tt in (0.0, 5.0):
        _, qd0, qdd0 = t.state(tt)
        np.testing.assert_array_equal(qd0, 0.0)
        np.testing.assert_array_equal(qdd0, 0.0)


def test_trajectory_single_point():
    t = Trajectory(NAMES2, [0.0], [[0.3, 0.4]], start_time=2.0)
    assert len(t) == 1 and t.duration == 0.0 and t.end_time == 2.0
    for tt in (0.0, 2.0, 9.0):
        np.testing.assert_allclose(t.sample(tt), [0.3, 0.4])


@pytest.mark.parametrize("kwargs, match", [
    (dict(times=[0.0, 1.0, 1.0]), "increase"),
    (dict(times=[0.0, 2.0, 1.0]), "increase"),
    (dict(times=[0.0, float("nan"), 2.0]), "finite"),
    (dict(positions=[[0, 0], [1, float("nan")], [2, 2]]), "finite"),
    (dict(positions=[[0, 0], [1, float("inf")], [2, 2]]), "finite"),
    (dict(positions=[[0, 0, 0], [1, 1, 1], [2, 2, 2]]), r"positions.*\(3, 2\)"),
    (dict(positions=[[0, 0], [1, 1]]), r"positions.*\(3, 2\)"),
    (dict(positions=[0, 1, 2]), r"positions.*\(3, 2\)"),
    (dict(velocities=[[0, 0], [0, 0]]), "velocities"),
    (dict(velocities=[[0, 0, 0]] * 3), "velocities"),
    (dict(accelerations=[[0, 0]]), "accelerations"),
    (dict(velocities=[[0, 0], [0, float("nan")], [0, 0]]), "finite"),
    (dict(start_time=float("nan")), "start_time"),
    (dict(joint_names=["a", "a"]), "joint 'a' appears twice"),
    (dict(joint_names=[]), "no joint names"),
    (dict(times=[], positions=np.zeros((0, 2))), "no points"),
], ids=["equal_times", "decreasing_times", "nan_time", "nan_position", "inf_position", "too_many_columns",
        "too_few_rows", "flat_positions", "velocities_rows", "velocities_columns", "accelerations_shape",
        "nan_velocity", "nan_start_time", "duplicate_joint_names", "no_joint_names", "no_points"])
def test_trajectory_bad_input_raises_value_error_with_message(kwargs, match):
    args = dict(joint_names=NAMES2, times=[0.0, 1.0, 2.0], positions=[[0, 0], [1, 1], [2, 2]])
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Trajectory(**args)


def test_trajectory_to_msg_from_msg_round_trip():
    pytest.importorskip("rospy")
    from trajectory_msgs.msg import JointTrajectory

    rng = np.random.default_rng(3)
    pos = rng.uniform(-1, 1, (4, 3))
    vel = rng.uniform(-1, 1, (4, 3))
    acc = rng.uniform(-1, 1, (4, 3))
    times = [0.0, 0.25, 0.75, 1.5]
    t = Trajectory(["j1", "j2", "j3"], times, pos, 12.5, vel, acc)
    msg = t.to_msg()
    assert isinstance(msg, JointTrajectory)
    assert msg.header.stamp.to_sec() == pytest.approx(12.5, abs=1e-9)
    assert list(msg.joint_names) == ["j1", "j2", "j3"]
    assert len(msg.points) == 4
    for p, ti, q, qd, qdd in zip(msg.points, times, pos, vel, acc):
        assert p.time_from_start.to_sec() == pytest.approx(ti, abs=1e-9)
        np.testing.assert_allclose(p.positions, q)
        np.testing.assert_allclose(p.velocities, qd)
        np.testing.assert_allclose(p.accelerations, qdd)
    back = Trajectory.from_msg(msg)
    assert back.joint_names == t.joint_names
    assert back.start_time == pytest.approx(12.5, abs=1e-9)
    np.testing.assert_allclose(back.times, times, atol=1e-9)
    np.testing.assert_allclose(back.positions, pos)
    np.testing.assert_allclose(back.velocities, vel)
    np.testing.assert_allclose(back.accelerations, acc)
    for tt in np.linspace(12.0, 14.5, 11):
        np.testing.assert_allclose(back.sample(tt), t.sample(tt), atol=1e-8)


def test_trajectory_from_msg_without_velocities_gives_zeros():
    pytest.importorskip("rospy")
    import rospy
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.stamp = rospy.Time.from_sec(3.0)
    msg.joint_names = NAMES2
    for ti, q in ((0.0, [0.0, 1.0]), (1.0, [1.0, 2.0]), (2.0, [0.5, 0.0])):
        msg.points.append(JointTrajectoryPoint(positions=q, time_from_start=rospy.Duration.from_sec(ti)))
    t = Trajectory.from_msg(msg)
    assert t.start_time == pytest.approx(3.0)
    assert t.end_time == pytest.approx(5.0)
    np.testing.assert_array_equal(t.velocities, np.zeros((3, 2)))
    np.testing.assert_array_equal(t.accelerations, np.zeros((3, 2)))
    np.testing.assert_allclose(t.sample(4.0), [1.0, 2.0])
    # malformed messages
    msg.points[1].positions = [1.0]
    with pytest.raises(ValueError, match="positions"):
        Trajectory.from_msg(msg)
    msg.points[1].positions = [1.0, 2.0]
    msg.points[1].velocities = [0.5]
    with pytest.raises(ValueError, match="point 1: 1 velocities for 2 joints"):
        Trajectory.from_msg(msg)
    msg.points[1].velocities = [0.5, 0.0]  # point by point: the others' velocities stay zeros
    np.testing.assert_array_equal(Trajectory.from_msg(msg).velocities, [[0.0, 0.0], [0.5, 0.0], [0.0, 0.0]])


# --- time_parameterize / check_limits -------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_time_parameterize_random_paths_within_limits_and_through_waypoints(cell, seed):
    rng = np.random.default_rng(seed)
    n = 4 + seed
    waypoints = rng.uniform(-PI, PI, (n, 6))
    start = 1.5 * seed
    t = cell.time_parameterize("right_arm", waypoints, start_time=start)
    assert t.joint_names == cell.arm_joint_names("right_arm")
    assert t.start_time == start
    assert cell.check_limits("right_arm", t) == ""
    # rests at both ends and at every waypoint, which it passes exactly
    rest = t.rest_points()
    assert len(rest) == n
    assert rest[0] == 0 and rest[-1] == len(t) - 1
    for k, i in enumerate(rest):
        np.testing.assert_allclose(t.positions[i], waypoints[k], atol=1e-12)
        np.testing.assert_array_equal(t.velocities[i], 0.0)
        np.testing.assert_array_equal(t.accelerations[i], 0.0)
        q, qd, qdd = t.state(t.start_time + t.times[i])
        np.testing.assert_allclose(q, waypoints[k], atol=1e-12)
        np.testing.assert_allclose(qd, 0.0, atol=1e-12)
        np.testing.assert_allclose(qdd, 0.0, atol=1e-9)
    np.testing.assert_allclose(t.sample(start - 1.0), waypoints[0])
    np.testing.assert_allclose(t.sample(t.end_time + 1.0), waypoints[-1])
    # independent check: finite differences at 1 ms never beat the contract's velocity limits by more than 1 %,
    # nor the configured acceleration limits
    dt = 1e-3
    ts = np.arange(t.start_time, t.end_time + dt, dt)
    Q = np.array([t.sample(x) for x in ts])
    assert np.all(Q >= -PI - 1e-9) and np.all(Q <= PI + 1e-9)
    v = np.abs(np.diff(Q, axis=0)) / dt
    assert np.all(v.max(axis=0) <= CONTRACT_VMAX * 1.01), v.max(axis=0)
    amax = np.array([lim[3] for lim in cell.joint_limits("right_arm")])
    a = np.abs(np.diff(Q, n=2, axis=0)) / dt ** 2
    assert np.all(a.max(axis=0) <= amax * 1.01), a.max(axis=0)
    # and the move is not needlessly slow: some joint gets within 15 % of a limit on each segment
    for i0, i1 in zip(rest[:-1], rest[1:]):
        seg = (ts >= t.start_time + t.times[i0]) & (ts <= t.start_time + t.times[i1])
        vs = v[seg[:-1]]
        assert np.max(vs / CONTRACT_VMAX) > 0.85 or np.max(np.abs(np.diff(Q[seg], n=2, axis=0)) / dt ** 2 / amax) > 0.85


def lp_shortest_straight_move(dq, limits, pieces=300):
    """Independent oracle of the fastest straight rest-to-rest move by `dq`: the shortest T for which some jerk
    profile, constant over each of `pieces` equal steps, moves the path parameter s from 0 to 1 (q = q0 + s dq) with
    every joint within its velocity and acceleration limits at the step ends and its jerk limit throughout — by
    bisection over linear-programme feasibility (scipy's HiGHS). The steps restrict the profiles (T a little too
    long, by about a step per switch of the jerk) more than the step-end checks relax them."""
    from scipy.optimize import linprog
    dq = np.abs(np.asarray(dq, dtype=float))
    lim = np.asarray(limits, dtype=float)
    moving = dq > 0
    v, a, j = (lim[moving, k] / dq[moving] for k in (2, 3, 4))
    V, A, J = v.min(), a.min(), j.min()  # s' = qd_j / dq_j for every joint: each joint's limit bounds s'

    def feasible(T):
        h = T / pieces
        n = pieces
        # State after k steps as linear functions of the jerks u (rows: step ends 1..n).
        S, Vs, As = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        s_row, v_row, a_row = np.zeros(n), np.zeros(n), np.zeros(n)
        for k in range(n):
            e = np.zeros(n)
            e[k] = 1.0
            s_row = s_row + h * v_row + h * h / 2 * a_row + h ** 3 / 6 * e
            v_row = v_row + h * a_row + h * h / 2 * e
            a_row = a_row + h * e
            S[k], Vs[k], As[k] = s_row, v_row, a_row
        A_ub = np.vstack([Vs, -Vs, As, -As])
        b_ub = np.concatenate([np.full(2 * n, V), np.full(2 * n, A)])
        A_eq = np.vstack([S[-1], Vs[-1], As[-1]])
        res = linprog(np.zeros(n), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0, 0.0, 0.0], bounds=[(-J, J)] * n,
                      method="highs")
        return res.status == 0

    lo, hi = 0.0, 1.0
    while not feasible(hi):
        lo, hi = hi, 2 * hi
    for _ in range(30):
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


@pytest.mark.parametrize("dq", [
    [3.0, 0, 0, 0, 0, 0],        # cruises at the velocity limit
    [0, 0.8, 0, 0, 0, 0],        # reaches the acceleration limit, never the velocity limit
    [0, 0, 0.004, 0, 0, 0],      # jerk-limited throughout
    [1.3, -0.4, 2.2, 0.1, -1.7, 0.9],
])
def test_a_straight_move_takes_the_time_optimal_jerk_limited_duration(cell, dq):
    """The issue's bound: a straight move takes at most 1.05x the time-optimal jerk-limited duration — here within
    1 % of the linear-programme oracle, and never shorter than it allows (which would break a limit)."""
    limits = cell.joint_limits("right_arm")
    t = cell.time_parameterize("right_arm", [H, H + np.array(dq)])
    assert cell.check_limits("right_arm", t) == ""
    oracle = lp_shortest_straight_move(dq, limits)
    assert oracle * 0.998 <= t.duration <= oracle * 1.01, (t.duration, oracle)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_path_without_stops_rests_only_at_its_ends_and_keeps_every_limit(cell, seed):
    rng = np.random.default_rng(seed)
    waypoints = rng.uniform(-2.5, 2.5, (5, 6))
    if seed % 2:
        waypoints = waypoints[:1] + 0.1 * (waypoints - waypoints[:1])  # short moves: acceleration and jerk bind
    stops = cell.time_parameterize("right_arm", waypoints, 1.0)
    smooth = cell.time_parameterize("right_arm", waypoints, 1.0, stop_at_waypoints=False)
    assert cell.check_limits("right_arm", smooth) == ""
    assert smooth.start_time == 1.0 and smooth.duration < stops.duration
    np.testing.assert_array_equal(smooth.positions[[0, -1]], waypoints[[0, -1]])
    np.testing.assert_array_equal(smooth.velocities[[0, -1]], 0.0)
    assert smooth.rest_points() == [0, len(smooth.times) - 1], smooth.rest_points()
    within_limits_by_differences(cell, "right_arm", smooth)


def test_each_joint_cuts_its_corner_by_its_own_overlap_where_none_fits_them_all(cell):
    """A corner where joint 0 turns back and joint 1 goes on, each setting the pace of both segments: no one
    overlap keeps both within the limits (cut together, the arm stops there); each joint by its own overlap, it
    stops nowhere and arrives sooner, within every limit (by finite differences too). Joint 1 never turns back and
    joint 0 turns once."""
    waypoints = np.array([H, H + [0.3, 0.3, 0, 0, 0, 0], H + [0.0, 0.6, 0, 0, 0, 0]])
    apart = cell.time_parameterize("right_arm", waypoints, stop_at_waypoints=False)
    together = cell.time_parameterize("right_arm", waypoints, stop_at_waypoints=False, per_joint=False)
    assert len(together.rest_points()) == 3
    assert apart.rest_points() == [0, len(apart.times) - 1] and apart.duration < together.duration - 0.05
    assert cell.check_limits("right_arm", apart) == ""
    within_limits_by_differences(cell, "right_arm", apart)
    np.testing.assert_array_equal(apart.positions[[0, -1]], waypoints[[0, -1]])
    speeds = np.array([apart.state(t)[1] for t in np.linspace(apart.start_time, apart.end_time, 2000)])
    assert (speeds[:, 1] >= -1e-9).all()
    assert np.count_nonzero(np.diff(np.sign(speeds[1:-1, 0])) != 0) == 1


def test_joints_still_in_a_segment_neither_hide_its_breakpoints_nor_hold_the_arm_after_the_others_end(cell):
    """Joints that do not move in a segment add nothing to it: the first path (joint 0 never moves) once lost the
    segments' breakpoints and stopped at its corner; the second (one joint at a time) once stood still at its end,
    its still joints' shares counted as moving. Each rests only at its ends, arrives sooner than stopping at the
    corners, and the last motion ends with the trajectory."""
    one_at_a_time = [H.copy()]
    for j, q in ((0, 0.3306), (2, -0.187), (2, 0.170), (3, -0.317)):
        one_at_a_time.append(one_at_a_time[-1].copy())
        one_at_a_time[-1][j] = q
    for waypoints in (np.array([H, H + [0, 0.3, 0.3, 0.2, 0, 0], H + [0, 0.6, -0.15, 0.2, 0, 0]]),
                      np.array(one_at_a_time)):
        smooth = cell.time_parameterize("right_arm", waypoints, stop_at_waypoints=False)
        assert smooth.rest_points() == [0, len(smooth.times) - 1], smooth.rest_points()
        assert smooth.duration < cell.time_parameterize("right_arm", waypoints).duration
        assert cell.check_limits("right_arm", smooth) == ""
        _, speed, _ = smooth.state(smooth.end_time - 0.01)
        assert np.abs(speed).max() > 0.0  # still moving 10 ms before the end


def test_collinear_waypoints_blend_into_one_move_along_the_line(cell):
    """Three waypoints on one line: the overlapping moves stay on the line (every sample), do not stop at the
    middle one and take less time than stopping there."""
    a, b = H, H + np.array([1.0, 0.4, -0.6, 0.2, 0.3, -0.5])
    waypoints = np.array([a, a + 0.4 * (b - a), b])
    smooth = cell.time_parameterize("left_arm", waypoints, stop_at_waypoints=False)
    stops = cell.time_parameterize("left_arm", waypoints)
    assert len(smooth.rest_points()) == 2 and smooth.duration < 0.95 * stops.duration
    direction = (b - a) / np.linalg.norm(b - a)
    for t in np.linspace(smooth.start_time, smooth.end_time, 400):
        d = smooth.sample(t) - a
        np.testing.assert_allclose(d - direction * (d @ direction), 0.0, atol=1e-9)
    # and never quicker than the single straight move from a to b, the fastest way along the line
    assert smooth.duration >= cell.time_parameterize("left_arm", [a, b]).duration - 1e-9


def test_a_corner_that_needs_slower_segments_gets_them_alone(cell):
    """A path of 4 waypoints (random, seed 7 of a search) with a corner that fits no overlap at the speed that suits
    the other (it stopped there when all three segments were slowed by one factor): its two segments alone are
    slowed, so it stops at neither corner and arrives sooner; within every limit (by finite differences too)."""
    waypoints = np.array([
        [-0.45423101591323034, 0.05999966487048636, 0.8332992306917228, 1.2854747268336237, -1.0962201837542345,
         1.36162717879637],
        [-0.2445653448699551, 0.25400633142773427, 0.5136738499709337, 1.1013248362662322, -0.7805490314155652,
         0.9088434535079907],
        [0.6193909317945262, 0.1826333359502027, 0.8887102522303998, -0.06691288066865386, -1.241877429973746,
         0.1761342317528226],
        [0.3184052019131596, 0.682123872002306, 0.8075273789535587, -0.2448484435477025, -1.2786182981141196,
         0.6815246210783029]])
    smooth = cell.time_parameterize("right_arm", waypoints, stop_at_waypoints=False)
    stops = cell.time_parameterize("right_arm", waypoints)
    assert len(smooth.rest_points()) == 2 and smooth.duration < stops.duration
    assert cell.check_limits("right_arm", smooth) == ""
    within_limits_by_differences(cell, "right_arm", smooth)


def test_states_at_many_times_are_the_states_one_by_one(cell):
    t = cell.time_parameterize("right_arm", [H, G, H + 0.3], start_time=4.0)
    times = np.concatenate([[3.0, 4.0], np.random.default_rng(5).uniform(3.5, t.end_time + 0.5, 200), [t.end_time]])
    Q, QD, QDD = t.states(times)
    assert Q.shape == QD.shape == QDD.shape == (len(times), 6)
    for k, x in enumerate(times):
        q, qd, qdd = t.state(x)
        np.testing.assert_array_equal(Q[k], q)
        np.testing.assert_array_equal(QD[k], qd)
        np.testing.assert_array_equal(QDD[k], qdd)
    with pytest.raises(ValueError, match="1-D"):
        t.states(np.zeros((2, 2)))


def test_time_parameterize_single_waypoint_and_bad_input(cell):
    t = cell.time_parameterize("left_arm", [H], start_time=2.0)
    assert len(t) == 1 and t.start_time == 2.0 and t.duration == 0.0
    np.testing.assert_allclose(t.sample(5.0), H)
    with pytest.raises(ValueError, match="waypoints"):
        cell.time_parameterize("left_arm", np.zeros((3, 5)))
    with pytest.raises(ValueError, match="waypoints"):
        cell.time_parameterize("left_arm", np.zeros((0, 6)))
    with pytest.raises(ValueError, match="finite"):
        cell.time_parameterize("left_arm", [H, np.full(6, np.nan)])
    with pytest.raises(ValueError, match="arm"):
        cell.time_parameterize("middle_arm", [H, L])


def test_check_limits_reports_a_too_fast_trajectory(cell):
    names = cell.arm_joint_names("right_arm")
    fast = Trajectory(names, [0.0, 0.1], [H, G])  # 0.654 rad in 0.1 s on the pan joint
    msg = cell.check_limits("right_arm", fast)
    assert msg != ""
    slow = Trajectory(names, [0.0, 10.0], [H, G])
    assert cell.check_limits("right_arm", slow) == ""


# --- naive_plan -----------------------------------------------------------------------------------
def random_valid_right_states(cell, rng, n):
    out = []
    while len(out) < n:
        q = rng.uniform(-PI, PI, 6)
        if cell.check(full(H, q)):
            out.append(q)
    return out


def test_naive_plan_reaches_the_fk_pose_of_random_valid_states(cell):
    rng = np.random.default_rng(11)
    for q in random_valid_right_states(cell, rng, 3):
        pose = cell.fk("right_arm", q)
        res = cell.naive_plan("right_arm", H, pose, start_time=1.0, budget=1.0)
        assert isinstance(res, NaivePlan)
        assert res.success, res.reason
        assert res.error == "" and res.reason == ""
        traj = res.trajectory
        assert traj.joint_names == cell.arm_joint_names("right_arm")
        assert traj.start_time == pytest.approx(1.0)
        np.testing.assert_allclose(traj.positions[0], H, atol=1e-12)
        np.testing.assert_allclose(traj.sample(1.0), H, atol=1e-12)
        end = traj.positions[-1]
        np.testing.assert_allclose(cell.fk("right_arm", end), pose, atol=1e-6)
        np.testing.assert_allclose(end, res.goal, atol=1e-12)
        assert np.all(res.goal >= -PI) and np.all(res.goal <= PI)
        assert cell.check_limits("right_arm", traj) == ""
        assert res.planning_time >= 0.0


# A right-arm goal whose straight move from home sweeps the wrist through a post (a sphere put where the wrist is
# half-way): the naive plan must go round it.
AROUND_POST = np.array([-2.354, -1.763, 1.762, -0.336, -1.218, 0.0])
POST_AT = [0.356, -0.212, 0.815]


def test_naive_plan_round_a_post_is_certified_and_nearly_as_quick_as_the_best_single_detour(cell):
    c = cell.copy()
    c.add_object("post", "sphere", [0.06], translation(POST_AT))
    assert not c.check_segment(full(H, H), full(H, AROUND_POST))
    # Oracle: the quickest of 3000 one-waypoint detours (waypoints drawn round the middle of the straight move),
    # each move checked free by check_segment with the left arm at home, timed at rest at the waypoint.
    rng = np.random.default_rng(0)
    middle, oracle = 0.5 * (H + AROUND_POST), math.inf
    for _ in range(3000):
        via = middle + rng.normal(0.0, 0.4, 6)
        if not c.check(full(H, via)):
            continue
        d = c.time_parameterize("right_arm", [H, via, AROUND_POST]).duration
        if d < oracle and c.check_segment(full(H, H), full(H, via)) and c.check_segment(full(H, via),
                                                                                          full(H, AROUND_POST)):
            oracle = d
    durations = []
    for _ in range(5):
        res = c.naive_plan("right_arm", H, AROUND_POST, 0.0, 1.0)
        assert res.success and not res.straight, res.reason
        rests = res.trajectory.positions[res.trajectory.rest_points()]
        np.testing.assert_allclose(rests[-1], AROUND_POST, atol=1e-12)
        for a, b in zip(rests[:-1], rests[1:]):
            assert c.check_segment(full(H, a), full(H, b))
        assert c.check_limits("right_arm", res.trajectory) == ""
        durations.append(res.trajectory.duration)
    # One RRT-Connect path, shortcut, took a median 1.4x the oracle; the quickest of several, pulled taut, 1.05x.
    assert np.median(durations) <= 1.15 * oracle, (durations, oracle)


def test_naive_plan_unreachable_pose(cell):
    res = cell.naive_plan("right_arm", H, translation([0.25 + 2.0, 0.0, 0.5]))
    assert not res.success
    assert res.error == "unreachable"
    assert res.reason
    assert res.trajectory is None


def test_naive_plan_pose_inside_the_ground_is_goal_in_collision(cell):
    """z = -0.5 under the right arm is within reach (0.61 m below the shoulder), so every IK solution exists but
    collides: the actual answer is 'goal_in_collision' (not 'unreachable')."""
    res = cell.naive_plan("right_arm", H, translation([0.55, 0.0, -0.5]))
    assert not res.success
    assert res.error == "goal_in_collision"
    assert res.error in ("unreachable", "goal_in_collision")
    assert res.reason
    assert res.trajectory is None


def test_naive_plan_start_in_self_collision(cell):
    assert not cell.check(full(H, FOLDED))
    res = cell.naive_plan("right_arm", FOLDED, cell.fk("right_arm", H))
    assert not res.success
    assert res.error == "start_invalid"
    assert res.reason
    assert res.trajectory is None


@pytest.mark.parametrize("start, pose, match", [
    (H[:5], np.eye(4), "6 joints"),
    (np.r_[H, 0.0], np.eye(4), "6 joints"),
    (np.r_[np.nan, H[1:]], np.eye(4), "finite"),
    (H, np.eye(3), "4x4"),
    (H, np.eye(4)[:3], "4x4"),
    (H, np.full((4, 4), np.nan), "finite"),
], ids=["short_start", "long_start", "nan_start", "3x3_pose", "3x4_pose", "nan_pose"])
def test_naive_plan_bad_input_raises_value_error(cell, start, pose, match):
    with pytest.raises(ValueError, match=match):
        cell.naive_plan("right_arm", start, pose)


# --- StateChecker ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def left_h_to_l(cell):
    return cell.time_parameterize("left_arm", [H, L], start_time=0.0)


def wait_then_move(cell, wait_until, goal):
    """Right arm: rest at H from t = 0 until `wait_until`, then the fastest move to `goal`."""
    names = cell.arm_joint_names("right_arm")
    return concat(names, [hold(names, H, 0.0, wait_until),
                          cell.time_parameterize("right_arm", [H, goal], start_time=wait_until)])


def test_state_checker_validity_depends_on_time(cell, left_h_to_l):
    sc = cell.state_checker()
    assert isinstance(sc, StateChecker)
    sc.set_trajectory("left_arm", left_h_to_l)
    end = left_h_to_l.end_time
    for t in (0.0, end, end + 1.0, -1.0):
        left = left_h_to_l.sample(t)
        assert sc.is_valid("right_arm", G, t) == cell.check(full(left, G))
        assert sc.is_valid("right_arm", H, t) == cell.check(full(left, H))
    # (G is statically free with the left at H and at L; a non-vacuous case is the blocker B)
    blocker = cell.time_parameterize("left_arm", [H, B], start_time=0.0)
    assert cell.check(full(H, G)) and not cell.check(full(B, G))
    sc.set_trajectory("left_arm", blocker)
    assert sc.is_valid("right_arm", G, 0.0)
    assert not sc.is_valid("right_arm", G, blocker.end_time)
    assert not sc.is_valid("right_arm", G, blocker.end_time + 100.0)  # held at its last point
    sc.set_parked("left_arm", H)
    assert sc.is_valid("right_arm", G, blocker.end_time)


def test_state_checker_find_collisions_of_a_move_into_the_parked_left_arm(cell, left_h_to_l):
    sc = cell.state_checker()
    sc.set_trajectory("left_arm", left_h_to_l)
    wait_until = left_h_to_l.end_time + 0.5
    right = wait_then_move(cell, wait_until, G)
    assert cell.check_limits("right_arm", right) == ""
    # independently: the straight move collides with the left arm at L somewhere
    bad = dense_recheck(cell, right, left_h_to_l.sample, dt=1e-3)
    assert bad, "the straight H -> G path must run into the left arm at L"
    span = sc.find_collisions("right_arm", right)
    assert span["collides"] is True
    assert span["first_point"] <= span["last_point"]
    assert 1 <= span["first_point"] < len(right)
    assert span["first_time"] <= span["last_time"]
    # the collisions happen during the move, after the wait, and match the dense re-check
    assert span["first_time"] > wait_until
    assert span["first_time"] == pytest.approx(bad[0], abs=0.01)
    assert span["last_time"] == pytest.approx(bad[-1], abs=0.01)
    # first/last_point are rest points ending waypoint segments that hold the contacts: here the move, the last one
    t0, rest = right.start_time, right.rest_points()
    assert span["first_point"] == span["last_point"] == rest[-1] == len(right) - 1
    assert t0 + right.times[rest[-2]] <= span["first_time"] + 1e-9
    assert t0 + right.times[span["last_point"]] >= span["last_time"] - 1e-9
    assert sc.is_trajectory_valid("right_arm", right) is False


def test_state_checker_is_trajectory_valid_agrees_with_find_collisions(cell, left_h_to_l):
    sc = cell.state_checker()
    sc.set_trajectory("left_arm", left_h_to_l)
    right = wait_then_move(cell, left_h_to_l.end_time + 0.5, G)
    # free variants: the same motion long before the left arm moves (left at H then), a move to H itself
    early = wait_then_move(cell, left_h_to_l.end_time + 0.5, G)
    early.start_time = -100.0
    assert not dense_recheck(cell, early, left_h_to_l.sample)
    stay = hold(cell.arm_joint_names("right_arm"), H, 0.0, 5.0)
    for traj, expect_free in ((right, False), (early, True), (stay, True)):
        span = sc.find_collisions("right_arm", traj)
        assert sc.is_trajectory_valid("right_arm", traj) == (not span["collides"])
        assert span["collides"] == (not expect_free)


def test_state_checker_reorders_permuted_joints_and_rejects_wrong_names(cell, left_h_to_l):
    sc = cell.state_checker()
    perm = [3, 0, 5, 1, 4, 2]
    lnames = cell.arm_joint_names("left_arm")
    left_perm = Trajectory([lnames[i] for i in perm], left_h_to_l.times, left_h_to_l.positions[:, perm],
                           left_h_to_l.start_time, left_h_to_l.velocities[:, perm],
                           left_h_to_l.accelerations[:, perm])
    sc.set_trajectory("left_arm", left_perm)  # accepted, reordered
    right = wait_then_move(cell, left_h_to_l.end_time + 0.5, G)
    rnames = cell.arm_joint_names("right_arm")
    right_perm = Trajectory([rnames[i] for i in perm], right.times, right.positions[:, perm], right.start_time,
                            right.velocities[:, perm], right.accelerations[:, perm])
    ref = cell.state_checker()
    ref.set_trajectory("left_arm", left_h_to_l)
    assert sc.find_collisions("right_arm", right_perm) == ref.find_collisions("right_arm", right)
    assert sc.find_collisions("right_arm", right) == ref.find_collisions("right_arm", right)
    assert sc.is_trajectory_valid("right_arm", right_perm) is False
    # the permuted left trajectory really is the same motion (B case would differ if columns were mixed up)
    t = left_h_to_l.end_time
    assert sc.is_valid("right_arm", G, t) == ref.is_valid("right_arm", G, t)
    # wrong joint names
    wrong = Trajectory(lnames, right.times, right.positions)  # the left arm's names for the right arm
    with pytest.raises(ValueError, match="joints"):
        sc.find_collisions("right_arm", wrong)
    with pytest.raises(ValueError, match="joints"):
        sc.is_trajectory_valid("right_arm", wrong)
    with pytest.raises(ValueError, match="joints"):
        sc.set_trajectory("left_arm", right)
    with pytest.raises(ValueError):
        sc.set_trajectory("left_arm", Trajectory(lnames[:5], [0.0], [H[:5]]))
    with pytest.raises(ValueError):
        sc.set_trajectory("middle_arm", left_h_to_l)


# --- rework ---------------------------------------------------------------------------------------
def assert_good_rework(cell, res, start_time, goal, budget, left_at):
    assert isinstance(res, ReworkResult)
    assert res.success, res.reason
    assert res.reason == ""
    traj = res.trajectory
    assert traj.joint_names == cell.arm_joint_names("right_arm")
    assert traj.start_time == pytest.approx(start_time, abs=1e-12)
    np.testing.assert_allclose(traj.positions[0], H, atol=1e-12)
    np.testing.assert_allclose(traj.sample(start_time), H, atol=1e-12)
    np.testing.assert_allclose(traj.positions[-1], goal, atol=1e-12)
    np.testing.assert_allclose(traj.sample(traj.end_time), goal, atol=1e-12)
    np.testing.assert_array_equal(traj.velocities[0], 0.0)  # starts and ends at rest
    np.testing.assert_array_equal(traj.velocities[-1], 0.0)
    assert traj.end_time > start_time
    assert cell.check_limits("right_arm", traj) == ""
    bad = dense_recheck(cell, traj, left_at)
    assert not bad, f"collisions at t = {bad[:5]}"
    assert 0.0 <= res.planning_time <= budget + 0.1


@pytest.mark.parametrize("planner", PLANNERS)
def test_rework_around_the_parked_left_arm(cell, planner):
    # precondition: the straight fastest move collides with the left arm at L
    straight = cell.time_parameterize("right_arm", [H, G], start_time=5.0)
    assert dense_recheck(cell, straight, lambda t: L)
    res = cell.rework("right_arm", H, 5.0, G, parked={"left_arm": L}, planner=planner, budget=REWORK_BUDGET)
    assert_good_rework(cell, res, 5.0, G, REWORK_BUDGET, lambda t: L)


@pytest.mark.parametrize("planner", ["birrt", "rrt"])
def test_rework_around_the_moving_left_arm(cell, planner):
    left = cell.time_parameterize("left_arm", [H, L], start_time=5.0)
    res = cell.rework("right_arm", H, 5.0, G, others={"left_arm": left}, planner=planner, budget=REWORK_BUDGET)
    assert_good_rework(cell, res, 5.0, G, REWORK_BUDGET, left.sample)


def test_rework_by_waiting_for_the_blocker_to_leave(cell):
    assert not cell.check(full(B, G)) and cell.check(full(B, H))
    names = cell.arm_joint_names("left_arm")
    left = concat(names, [hold(names, B, 0.0, 3.0), cell.time_parameterize("left_arm", [B, H], start_time=3.0)])
    assert left.start_time == 0.0 and left.times[1] == pytest.approx(3.0)
    np.testing.assert_allclose(left.sample(2.9), B)
    np.testing.assert_allclose(left.sample(left.end_time), H)
    assert cell.check_limits("left_arm", left) == ""
    res = cell.rework("right_arm", H, 0.0, G, others={"left_arm": left}, budget=REWORK_BUDGET)
    assert_good_rework(cell, res, 0.0, G, REWORK_BUDGET, left.sample)
    assert res.trajectory.end_time > 3.0


def test_rework_goal_inside_an_obstacle_fails_within_its_budget(fresh_cell):
    cell = fresh_cell
    cell.add_object("melon", "sphere", [0.08], translation(cell.fk("right_arm", G)[:3, 3]))
    assert not cell.check(full(H, G))
    t0 = time.monotonic()
    res = cell.rework("right_arm", H, 0.0, G, budget=0.3)
    elapsed = time.monotonic() - t0
    assert res.success is False
    assert res.trajectory is None
    assert isinstance(res.reason, str) and res.reason
    assert elapsed < 1.0
    assert res.planning_time <= 0.3 + 0.1


def test_rework_bad_input_raises_value_error(cell):
    left = cell.time_parameterize("left_arm", [H, L])
    with pytest.raises(ValueError, match="planner"):
        cell.rework("right_arm", H, 0.0, G, planner="prm")
    with pytest.raises(ValueError, match="budget"):
        cell.rework("right_arm", H, 0.0, G, budget=-1.0)
    with pytest.raises(ValueError, match="right_arm"):
        cell.rework("right_arm", H, 0.0, G, others={"right_arm": cell.time_parameterize("right_arm", [H, G])})
    with pytest.raises(ValueError):
        cell.rework("right_arm", H, 0.0, G, parked={"right_arm": H})
    with pytest.raises(ValueError):
        cell.rework("right_arm", H, 0.0, G, others={"left_arm": left}, parked={"left_arm": H})
    with pytest.raises(ValueError, match="6 joints"):
        cell.rework("right_arm", H[:5], 0.0, G)
    with pytest.raises(ValueError, match="6 joints"):
        cell.rework("right_arm", H, 0.0, G[:5])
    with pytest.raises(ValueError, match="finite"):
        cell.rework("right_arm", np.r_[np.nan, H[1:]], 0.0, G)
    with pytest.raises(ValueError, match="finite"):
        cell.rework("right_arm", H, float("nan"), G)
    with pytest.raises(ValueError, match="arm"):
        cell.rework("middle_arm", H, 0.0, G)
    with pytest.raises(ValueError, match="joints"):
        # a right-arm trajectory given as the left arm's
        cell.rework("right_arm", H, 0.0, G, others={"left_arm": cell.time_parameterize("right_arm", [H, G])})


def test_rework_goal_outside_limits_fails_cleanly_with_a_reason(cell):
    """Actual behaviour: a goal with a joint at 4.0 (> pi) is not a ValueError but success False with a reason."""
    goal = G.copy()
    goal[1] = 4.0
    res = cell.rework("right_arm", H, 0.0, goal, budget=0.3)
    assert res.success is False
    assert res.trajectory is None
    assert res.reason and "limit" in res.reason


# --- the world in time, waypoint segments -----------------------------------------------------------
def test_of_world_builds_the_world_in_time(cell, left_h_to_l):
    perm = [3, 0, 5, 1, 4, 2]
    lnames = cell.arm_joint_names("left_arm")
    left_perm = Trajectory([lnames[i] for i in perm], left_h_to_l.times, left_h_to_l.positions[:, perm],
                           left_h_to_l.start_time, left_h_to_l.velocities[:, perm],
                           left_h_to_l.accelerations[:, perm])
    stay = hold(cell.arm_joint_names("right_arm"), G, 0.0, 1.0)
    # Any column order; the planned arm's own entry is ignored (a whole `committed` map can be passed).
    sc = StateChecker.of_world(cell, {"left_arm": left_perm, "right_arm": stay}, planned_arm="right_arm")
    for t in np.linspace(-1.0, left_h_to_l.end_time + 1.0, 25):
        for q in (G, H):
            assert sc.is_valid("right_arm", q, t) == cell.check(full(left_h_to_l.sample(t), q))
    # Parked joints; arms not given stay at home.
    assert StateChecker.of_world(cell, {"left_arm": B}).is_valid("right_arm", G, 0.0) is False
    assert StateChecker.of_world(cell, {"left_arm": list(B)}, planned_arm="left_arm").is_valid("right_arm", G, 0.0)
    assert StateChecker.of_world(cell, {}).is_valid("right_arm", G, 0.0)
    for world, match in (({"middle_arm": H}, "middle_arm"), ({"left_arm": H[:5]}, "6 joints"),
                         ({"left_arm": np.r_[4.0, H[1:]]}, "left_arm: parked state outside the limits"),
                         ({"left_arm": np.r_[np.nan, H[1:]]}, "finite"), ({"left_arm": stay}, "joints")):
        with pytest.raises(ValueError, match=match):
            StateChecker.of_world(cell, world)


def test_cell_rework_refuses_others_that_are_not_trajectories(cell):
    with pytest.raises(ValueError, match=r"others\['left_arm'\] must be a Trajectory"):
        cell.rework("right_arm", H, 0.0, G, others={"left_arm": L})


def test_find_collisions_and_first_valid_point_by_waypoint_segments(cell):
    """The right arm moves H -> G, waits at G, returns G -> H; meanwhile the left arm swings H -> B -> H, into the
    waiting right arm: only the middle waypoint segment collides, and the rework of it rejoins at its end."""
    left = cell.time_parameterize("left_arm", [H, B, H], start_time=0.0)
    rnames = cell.arm_joint_names("right_arm")
    there = cell.time_parameterize("right_arm", [H, G])
    there.start_time = left.start_time - there.duration - 0.2  # arrives at G before the left arm leaves H
    back = cell.time_parameterize("right_arm", [G, H], start_time=left.end_time + 0.2)
    right = concat(rnames, [there, hold(rnames, G, there.end_time, back.start_time), back],
                   start_time=there.start_time)
    rest = right.rest_points()
    assert len(rest) == 4
    bad = dense_recheck(cell, right, left.sample, dt=1e-3)  # the independent oracle: state by state
    t_rest = [right.start_time + right.times[i] for i in rest]
    assert bad and t_rest[1] < bad[0] and bad[-1] < t_rest[2]
    exact = cell.copy()
    exact.time_margin = 0.0  # when the arms touch, exactly in time
    sc = StateChecker.of_world(exact, {"left_arm": left})
    span = sc.find_collisions("right_arm", right)
    assert span["collides"] is True
    assert span["first_point"] == span["last_point"] == rest[2]
    assert span["first_time"] == pytest.approx(bad[0], abs=0.01)
    assert span["last_time"] == pytest.approx(bad[-1], abs=0.01)
    # With the cell's time margin m the collision lasts from m before the first contact to m after the last.
    m = cell.time_margin
    assert m > 0
    widened = StateChecker.of_world(cell, {"left_arm": left}).find_collisions("right_arm", right)
    assert bad[0] - 2 * m < widened["first_time"] <= bad[0] - m + 0.002
    assert bad[-1] + m - 0.002 <= widened["last_time"] < bad[-1] + 2 * m
    assert sc.first_valid_point("right_arm", right, rest[2]) == rest[2]
    # Had the left arm stayed at B, the run would last to the goal.
    stays = StateChecker.of_world(cell, {"left_arm": cell.time_parameterize("left_arm", [H, B])})
    assert stays.first_valid_point("right_arm", right, rest[2]) == rest[-1]
    with pytest.raises(ValueError, match="not a rest point"):
        sc.first_valid_point("right_arm", right, rest[1] - 1)  # mid-move


def test_a_stop_goes_straight_on_to_rest_within_the_acceleration_limits(cell):
    # Oracle: finite differences of dense samples, and the closed form of where a stop straight on ends.
    names = cell.arm_joint_names("left_arm")
    limits = np.asarray(cell.joint_limits("left_arm"), dtype=float)
    vmax, amax = limits[:, 2], limits[:, 3]
    rng = np.random.default_rng(11)
    for _ in range(50):
        q = rng.uniform(-1.0, 1.0, 6)
        v, a = rng.uniform(-1, 1, 6) * vmax * 0.9, rng.uniform(-1, 1, 6) * amax * 0.9
        stop = Trajectory.stopping(names, (q, v, a), 10.0, amax)
        assert stop.start_time == 10.0
        np.testing.assert_allclose(stop.state(10.0)[0], q)
        np.testing.assert_allclose(stop.state(10.0)[1], v)
        T = stop.duration
        np.testing.assert_allclose(stop.positions[-1], q + v * T / 2)
        assert np.all(stop.velocities[-1] == 0) and np.all(stop.accelerations[-1] == 0)
        dt = T / 2000
        samples = stop.states(10.0 + dt * np.arange(2001))[0]
        acc = np.diff(samples, 2, axis=0) / dt ** 2
        assert np.all(np.abs(acc) <= amax * 1.001), (np.abs(acc) / amax).max()
    # From zero acceleration the shortest such quintic takes 1.5 v / a_max (its speed falls as 1 - 3s^2 + 2s^3).
    v = 0.8 * vmax * np.array([1, -1, 0.5, 0, 0.2, -0.3])
    T = Trajectory.stopping(names, (q, v, np.zeros(6)), 0.0, amax).duration
    assert 1.5 * np.max(np.abs(v) / amax) * 0.999 <= T <= 1.5 * np.max(np.abs(v) / amax) * 1.03
    resting = Trajectory.stopping(names, (q, np.zeros(6), np.zeros(6)), 3.0, amax)
    assert len(resting) == 1 and resting.duration == 0.0
