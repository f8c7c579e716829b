"""Tests of the simulated controller's logic (multi_arm_planner.sim_controller.SimController), without a ROS master:
goals are real FollowJointTrajectory messages, the control cycle is stepped with explicit times.

The oracle for "where the arm must be" is quintic_oracle: the quintic Hermite spline through the message's points,
solved with numpy, not the system's Trajectory routine the controller samples."""

import math

import numpy as np
import pytest
import rospy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from multi_arm_planner.msg import FollowJointTrajectoryGoal
from multi_arm_planner.sim_controller import (INVALID_GOAL, INVALID_JOINTS, OLD_HEADER_TIMESTAMP, GoalRejected,
                                              JointStateChannel, SimController)
from quintic_oracle import msg_spline_state as spline_state

ARM = "left_arm"
OFFSET = np.array([0.8, 0.3, -0.5, 0.4, -0.3, 0.6])
DT = 0.008  # the node's control period at 125 Hz


def goal_of(msg):
    return FollowJointTrajectoryGoal(trajectory=msg)


def raw_msg(names, times, positions, stamp):
    msg = JointTrajectory(joint_names=list(names))
    msg.header.stamp = rospy.Time.from_sec(stamp)
    for t, q in zip(times, positions):
        msg.points.append(JointTrajectoryPoint(positions=list(q), time_from_start=rospy.Duration.from_sec(t)))
    return msg


@pytest.fixture
def sim(cell):
    return SimController(cell, ARM)


@pytest.fixture
def home(cell):
    return np.asarray(cell.home)[cell.arm_slice(ARM)]


def run(sim, t0, t1):
    """Steps the controller every DT from t0 (exclusive) to t1; returns [(t, position, velocity)] and the outcomes."""
    states, outcomes = [], []
    k = 1
    while t0 + k * DT <= t1:
        t = t0 + k * DT
        k += 1
        _, outcome = sim.step(t)
        states.append((t, sim.position.copy(), sim.velocity.copy()))
        if outcome is not None:
            outcomes.append(outcome)
    return states, outcomes


def first_motion(cell, sim, home, start=0.5):
    """Goal "A" from home to home + OFFSET, starting at `start`, accepted at 0 and run to 0.8 s."""
    msg = cell.time_parameterize(ARM, [home, home + OFFSET], start_time=start).to_msg()
    assert sim.accept("A", goal_of(msg), 0.0) is None
    states, outcomes = run(sim, 0.0, 0.8)
    assert outcomes == []
    return msg, states


def assert_follows(states, msg, t0, t1, atol=1e-9):
    during = [(t, q, v) for t, q, v in states if t0 <= t <= t1]
    assert during, (t0, t1)
    for t, q, v in during:
        expected_q, expected_v, _ = spline_state(msg, t)
        np.testing.assert_allclose(q, expected_q, atol=atol, err_msg=f"t = {t}")
        np.testing.assert_allclose(v, expected_v, atol=atol * 100, err_msg=f"t = {t}")


def test_a_goal_for_the_end_of_the_running_one_continues_it_without_a_stop(cell, sim, home):
    a, before = first_motion(cell, sim, home)
    a_end = a.header.stamp.to_sec() + a.points[-1].time_from_start.to_sec()
    b = cell.time_parameterize(ARM, [home + OFFSET, home], start_time=a_end).to_msg()
    assert sim.accept("B", goal_of(b), 0.8) == "A"  # A is preempted at once ...
    b_end = b.header.stamp.to_sec() + b.points[-1].time_from_start.to_sec()
    after, outcomes = run(sim, 0.8, b_end + 0.1)
    states = before + after
    assert_follows(states, a, 0.0, a_end)  # ... but the arm follows it to its end,
    assert_follows(states, b, a_end, b_end + 0.1)  # then B,
    assert [(o.handle, o.status) for o in outcomes] == [("B", "succeeded")]
    assert sim.active_handle is None
    # continuously, without holding anywhere between A's start and B's end (each rest is one instant).
    moving = [t for t, _, v in states if np.abs(v).max() > 1e-6]
    gaps = np.diff(moving)
    assert moving[0] < 0.5 + 2 * DT and moving[-1] > b_end - 2 * DT
    assert gaps.max() < 2.5 * DT, f"the arm held for {gaps.max():.3f} s"


def test_a_start_already_past_is_bridged_from_the_moving_state_now(cell, sim, home):
    a, before = first_motion(cell, sim, home)
    moving_q, moving_v, moving_a = spline_state(a, 0.8)
    assert np.abs(moving_v).max() > 0.3  # A really moves at the replacement
    c = raw_msg(cell.arm_joint_names(ARM), [0.2, 1.3], [home, home], stamp=0.5)  # its first point is past
    sim.accept("C", goal_of(c), 0.8)
    executed = sim.trajectory
    q, qd, qdd = executed.state(0.8)
    np.testing.assert_allclose(q, moving_q, atol=1e-9)
    np.testing.assert_allclose(qd, moving_v, atol=1e-9)
    np.testing.assert_allclose(qdd, moving_a, atol=1e-7)
    after, outcomes = run(sim, 0.8, 1.9)
    at_end = [q for t, q, _ in after if abs(t - 1.8) < DT / 2]
    np.testing.assert_allclose(at_end[0], home, atol=1e-9)
    assert [(o.handle, o.status) for o in outcomes] == [("C", "succeeded")]


def test_a_start_ahead_keeps_the_old_trajectory_until_then_and_bridges_from_its_state(cell, sim, home):
    a, before = first_motion(cell, sim, home)
    c = raw_msg(cell.arm_joint_names(ARM), [1.0], [home], stamp=1.2)
    sim.accept("C", goal_of(c), 0.8)
    executed = sim.trajectory
    after, outcomes = run(sim, 0.8, 2.3)
    assert_follows(after, a, 0.8, 1.2)
    switch_q, switch_v, _ = spline_state(a, 1.2)
    np.testing.assert_allclose(executed.state(1.2)[1], switch_v, atol=1e-9)
    assert np.abs(switch_v).max() > 0.1  # the bridge starts from a moving arm, not from rest
    np.testing.assert_allclose([q for t, q, _ in after if abs(t - 2.2) < DT / 2][0], home, atol=1e-9)
    assert [o.handle for o in outcomes] == ["C"]


def test_a_first_point_at_0_must_match_where_the_old_trajectory_puts_the_arm(cell, sim, home):
    a, _ = first_motion(cell, sim, home)
    names = cell.arm_joint_names(ARM)
    there, _, _ = spline_state(a, 1.0)
    running = sim.trajectory
    with pytest.raises(GoalRejected, match="time_from_start 0") as e:
        sim.accept("C", goal_of(raw_msg(names, [0.0, 1.0], [there + 0.01, there + 0.01], stamp=1.0)), 0.8)
    assert e.value.code == INVALID_GOAL
    assert sim.active_handle == "A" and sim.trajectory is running  # the running goal goes on
    sim.accept("C", goal_of(raw_msg(names, [0.0, 1.0], [there + 0.0005, there], stamp=1.0)), 0.8)  # within 1e-3
    assert sim.active_handle == "C"


def test_the_limit_check_covers_the_bridge_from_a_moving_arm(cell, sim, home):
    a, _ = first_motion(cell, sim, home)
    # Reversing to home in 0.1 s from A's speed at 0.8 s: far beyond the velocity limit.
    with pytest.raises(GoalRejected, match="velocity limit") as e:
        sim.accept("C", goal_of(raw_msg(cell.arm_joint_names(ARM), [0.1], [home], stamp=0.8)), 0.8)
    assert e.value.code == INVALID_GOAL and sim.active_handle == "A"


def test_a_motion_at_its_limits_stamped_at_ros_time_keeps_its_own_spacing(cell, home):
    # At ROS time (~1.8e9 s) an absolute time has ~2e-7 s of precision: the joined trajectory's points must be
    # spaced as the message's (time_from_start differences, exact to a nanosecond), or a move at its minimum
    # duration bends past the velocity limit and is rejected. Seeded: these moves include one that was.
    rng = np.random.default_rng(0)
    lower, upper = np.asarray(cell.joint_limits(ARM), dtype=float)[:, :2].T
    for k in range(300):
        waypoints = np.clip(rng.uniform(lower * 0.9, upper * 0.9, size=(int(rng.integers(2, 5)), len(home))), -3, 3)
        stamp = 1.77e9 + 10.0 * k + 0.123456
        msg = cell.time_parameterize(ARM, waypoints, stamp, stop_at_waypoints=bool(k % 2)).to_msg()
        sim = SimController(cell, ARM, initial_positions=waypoints[0])
        sim.accept("A", goal_of(msg), stamp - 0.05)  # raises GoalRejected when a limit is broken
        sent = np.array([p.time_from_start.to_sec() for p in msg.points])
        executed = np.asarray(sim.trajectory.times, dtype=float)
        np.testing.assert_allclose(np.diff(executed[1:]), np.diff(sent), rtol=0, atol=2e-9)


def stepped(sim, t0, t1, dt):
    """Positions every dt from t0 (exclusive) to t1, as an array, with their times."""
    times = t0 + dt * np.arange(1, int(round((t1 - t0) / dt)) + 1)
    positions = []
    for t in times:
        sim.step(t)
        positions.append(sim.position.copy())
    return times, np.array(positions)


def test_cancel_stops_the_arm_decelerating_within_its_limits(cell, sim, home):
    # Oracle: finite differences of the positions the arm reports every millisecond.
    first_motion(cell, sim, home)
    q0, v0 = sim.position.copy(), sim.velocity.copy()
    assert np.abs(v0).max() > 0.1
    assert sim.cancel("A") and sim.active_handle is None
    dt = 1e-3
    times, q = stepped(sim, 0.8, 3.0, dt)
    v = np.gradient(q, dt, axis=0)
    a = np.diff(q, 2, axis=0) / dt ** 2
    limit = sim.max_acceleration
    assert np.all(np.abs(a) <= limit * 1.001 + 0.05), np.abs(a).max(axis=0)  # the limit, within the differencing
    # Straight on, slowing down: it goes on in the direction it moved, and comes to rest.
    assert np.dot(q[20] - q0, v0) > 0
    moving = np.flatnonzero(np.abs(v).max(axis=1) > 1e-6)
    at_rest = times[moving[-1]] if moving.size else 0.8
    # (The quintic from speed v to rest takes 1.5 v / a_max from zero acceleration; it was still accelerating.)
    assert 0.8 + 1.5 * np.max(np.abs(v0) / limit) - 0.01 < at_rest < 0.8 + 3.0 * np.max(np.abs(v0) / limit)
    assert np.all(q[-1] == q[-2]) and np.all(sim.velocity == 0)
    # Where Trajectory.stopping (the model the commander certifies stops with) says: q0 + v0 T / 2.
    travelled = q[-1] - q0
    assert np.allclose(travelled, v0 * (travelled @ v0) / (v0 @ v0), atol=1e-6)  # along v0


def test_cancel_stops_an_arm_bridged_beyond_its_limits_to_a_goal_that_came_late(cell, sim, home):
    # A goal reaching the controller 0.09 s after its start (a loaded machine) is bridged from rest, as JTC does,
    # to its first point after the switch, within milliseconds: accelerations far beyond the limit. A cancel then
    # (the commander stopping the late arm) must still stop the arm; it once raised and left the arm running.
    msg = cell.time_parameterize(ARM, [home, home + OFFSET], start_time=1.0).to_msg()
    sim.accept("A", goal_of(msg), 1.09)
    sim.step(1.09 + DT)  # within the bridge, 10 ms long
    assert np.any(np.abs(sim.acceleration) > 1.5 * sim.max_acceleration), sim.acceleration
    assert sim.cancel("A") and sim.active_handle is None
    times, q = stepped(sim, 1.09 + DT, 3.0, 1e-3)
    v = np.gradient(q, 1e-3, axis=0)
    np.testing.assert_array_equal(q[-1], q[-2])
    np.testing.assert_array_equal(sim.velocity, np.zeros(6))
    assert times[np.flatnonzero(np.abs(v).max(axis=1) > 1e-6)[-1]] < 1.6  # at rest soon, not at the goal's end
    assert np.abs(q[-1] - (home + OFFSET)).max() > 0.3  # stopped on its way, far from where the goal goes


def test_cancel_with_stop_deceleration_0_stops_the_arm_where_it_is(cell, home):
    sim = SimController(cell, ARM, stop_deceleration=0.0)
    first_motion(cell, sim, home)
    held = sim.position.copy()
    assert np.abs(sim.velocity).max() > 0.1
    assert sim.cancel("A") and sim.active_handle is None
    states, outcomes = run(sim, 0.8, 1.2)
    assert outcomes == []
    for _, q, v in states:
        np.testing.assert_array_equal(q, held)
        np.testing.assert_array_equal(v, np.zeros(6))
    with pytest.raises(ValueError, match="stop_deceleration"):
        SimController(cell, ARM, stop_deceleration=-1.0)


def test_a_goal_during_a_stop_continues_from_the_stopping_motion(cell, sim, home):
    first_motion(cell, sim, home)
    assert sim.cancel("A")
    sim.step(0.85)
    q_stop, v_stop = sim.position.copy(), sim.velocity.copy()
    assert np.abs(v_stop).max() > 0.05  # still stopping
    stops_at = np.asarray(sim.trajectory.positions[-1])  # the stop under way ends there
    msg = cell.time_parameterize(ARM, [stops_at, home], start_time=2.5).to_msg()
    sim.accept("B", goal_of(msg), 0.85)
    times, q = stepped(sim, 0.85, 5.0, 1e-3)
    v = np.gradient(q, 1e-3, axis=0)
    assert np.abs(q[0] - q_stop).max() < np.abs(v_stop).max() * 2e-3 + 1e-9  # no jump where it took over
    assert np.abs(v).max() <= sim.max_velocity.max() * 1.01
    np.testing.assert_allclose(q[-1], home, atol=1e-9)


def test_a_goal_that_takes_over_before_the_running_one_moves_starts_from_rest(cell, sim, home):
    late = cell.time_parameterize(ARM, [home, home + OFFSET], start_time=3.0).to_msg()
    sim.accept("A", goal_of(late), 0.0)
    soon = cell.time_parameterize(ARM, [home, home - 0.5 * OFFSET], start_time=1.0).to_msg()
    assert sim.accept("B", goal_of(soon), 0.5) == "A"
    states, outcomes = run(sim, 0.5, 4.0)
    assert_follows(states, soon, 0.5, 4.0)
    assert [o.handle for o in outcomes] == ["B"]


def test_malformed_messages_are_rejected_by_the_one_validator_with_the_goal_code(cell, sim, home):
    names = cell.arm_joint_names(ARM)
    cases = [(raw_msg(names, [0.5, 0.3], [home, home], 0.0), INVALID_GOAL, "malformed"),
             (raw_msg(names, [], [], 0.0), INVALID_GOAL, "malformed"),
             (raw_msg(names, [1.0], [home[:5]], 0.0), INVALID_GOAL, "malformed"),
             (raw_msg(names, [1.0], [[math.nan] + list(home[1:])], 0.0), INVALID_GOAL, "malformed"),
             (raw_msg(names, [-0.5, 1.0], [home, home], 0.0), INVALID_GOAL, "negative"),
             (raw_msg(names + names[:1], [1.0], [list(home) + [home[0]]], 0.0), INVALID_JOINTS, "repeated"),
             (raw_msg(names[:5], [1.0], [home[:5]], 0.0), INVALID_JOINTS, "lacks"),
             (raw_msg([], [1.0], [[]], 0.0), INVALID_JOINTS, "lacks"),
             (raw_msg(names[:5] + ["typo"], [1.0], [home], 0.0), INVALID_JOINTS, "typo"),
             (raw_msg(names, [0.0, 1.0], [home, home], 10.0), OLD_HEADER_TIMESTAMP, "ago")]
    for msg, code, words in cases:
        with pytest.raises(GoalRejected, match=words) as e:
            sim.accept("X", goal_of(msg), 30.0)
        assert e.value.code == code, e.value.message
    assert sim.active_handle is None


def test_cycles_run_late_after_a_replacement_still_follow_the_old_trajectory(cell, sim, home):
    """The node runs control cycles the OS delayed late, stamped at their own earlier times: a goal accepted at
    0.8 s after the cycle of 0.776 s is followed by cycles stamped 0.784 s, 0.792 s, ..., which must still be on
    the old trajectory (not at its state of 0.8 s, nor at rest)."""
    msg = cell.time_parameterize(ARM, [home, home + OFFSET], start_time=0.5).to_msg()
    sim.accept("A", goal_of(msg), 0.0)
    run(sim, 0.0, 0.776)
    c = raw_msg(cell.arm_joint_names(ARM), [1.0], [home], stamp=0.0)  # stamp 0: from its arrival
    sim.accept("C", goal_of(c), 0.8)
    late, _ = run(sim, 0.776, 0.8)
    assert len(late) == 3
    assert_follows(late, msg, 0.776, 0.8)
    assert min(np.abs(v).max() for _, _, v in late) > 0.3


@pytest.mark.parametrize("stamp", [0.0, 2.0])
def test_a_single_point_at_its_start_holds_the_arm_there(cell, sim, home, stamp):
    """What the commander sends for a goal the arm is at already: one point at time_from_start 0, now or later."""
    run(sim, 0.0, 1.0)
    msg = raw_msg(cell.arm_joint_names(ARM), [0.0], [home + 0.0005], stamp=stamp)  # within the start tolerance
    sim.accept("H", goal_of(msg), 1.0)
    states, outcomes = run(sim, 1.0, 2.5)
    assert [(o.handle, o.status) for o in outcomes] == [("H", "succeeded")]
    assert max(np.abs(q - home).max() for _, q, _ in states) <= 0.0005 + 1e-12


def test_start_latency_jitter_delays_each_goal_at_random_within_it(cell, home):
    def delays(seed):
        sim = SimController(cell, ARM, start_latency=0.05, start_latency_jitter=0.1, seed=seed)
        out = []
        for k in range(30):
            msg = cell.time_parameterize(ARM, [home, home + OFFSET], start_time=10.0 * k + 1.0).to_msg()
            sim.accept(f"G{k}", goal_of(msg), 10.0 * k)
            out.append(sim._goal.hold_until - (10.0 * k + 1.0))
            sim.stop()
        return np.array(out)
    d = delays(3)
    assert np.all(d >= 0.05) and np.all(d <= 0.15) and d.std() > 0.02
    np.testing.assert_array_equal(d, delays(3))  # seeded
    assert not np.array_equal(d, delays(4))
    with pytest.raises(ValueError, match="start_latency_jitter"):
        SimController(cell, ARM, start_latency_jitter=-0.1)


def channel_run(channel, cycles=5000):
    """Pushes `cycles` states (position k * 1e-3 on every joint, stamped every DT); returns what was published,
    [(release time, stamp, positions)]."""
    out = []
    for k in range(cycles):
        t = k * DT
        out += [(t, s, q) for s, q, _ in channel.push(t, np.full(6, k * 1e-3), np.zeros(6))]
    return out


def test_the_joint_state_channel_passes_states_through_when_off():
    out = channel_run(JointStateChannel(), 100)
    assert [(r, s) for r, s, _ in out] == [(k * DT, k * DT) for k in range(100)]
    assert all(np.array_equal(q, np.full(6, round(s / DT) * 1e-3)) for _, s, q in out)


def test_the_joint_state_channel_drops_delays_and_adds_noise_as_asked():
    sigma, drop, jitter = 2e-4, 0.1, 0.03
    out = channel_run(JointStateChannel(sigma, drop, jitter, seed=5))
    stamps = np.array([s for _, s, _ in out])
    released = np.array([r for r, _, _ in out])
    # Dropped: binomial(5000, 0.1) has sd 21; 10 sd either side.
    assert 5000 * (1 - drop) - 210 < len(out) < 5000 * (1 - drop) + 210
    # In order, each released no earlier than it was measured and at most the jitter (plus a cycle) later.
    assert np.all(np.diff(stamps) > 0) and np.all(np.diff(released) >= 0)
    delay = released - stamps
    assert delay.min() >= 0 and delay.max() <= jitter + DT + 1e-12 and delay.mean() > jitter / 4
    # Noise: the error against the true position, per joint, has the asked spread and is clipped at 3 sigma.
    error = np.array([q - round(s / DT) * 1e-3 for _, s, q in out])
    assert np.abs(error).max() <= 3 * sigma + 1e-12
    np.testing.assert_allclose(error.std(axis=0), sigma, rtol=0.1)
    assert np.abs(error.mean(axis=0)).max() < 0.1 * sigma
    # Seeded: the same seed gives the same messages.
    again = channel_run(JointStateChannel(sigma, drop, jitter, seed=5))
    assert [(r, s) for r, s, _ in again] == [(r, s) for r, s, _ in out]


@pytest.mark.parametrize("kwargs", [{"tracking_noise": -1e-3}, {"drop": 1.5}, {"jitter": math.nan}])
def test_the_joint_state_channel_refuses_impossible_settings(kwargs):
    with pytest.raises(ValueError):
        JointStateChannel(**kwargs)
    channel = JointStateChannel()  # as set at run time (rosparam set): refused, the setting unchanged
    name, value = next(iter(kwargs.items()))
    with pytest.raises(ValueError):
        getattr(channel, f"set_{name}")(value)
    assert getattr(channel, name) == 0.0
