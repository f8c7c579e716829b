"""ExecutionMonitor: an arm's real progress along its trajectory, and the arms a late arm endangers (ROS-free)."""
import numpy as np
import pytest

from multi_arm_planner.execution_monitor import ExecutionMonitor, endangered
from multi_arm_planner.planner import Planner

from cell_poses import L_FRONT, R_INTO_L_FRONT, arm_home as home


def test_progress_of_an_arm_on_time_late_and_slowed(cell):
    traj = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=100.0)
    monitor = ExecutionMonitor(0.1)
    # On time: wherever the plan says, no lag.
    for t in np.arange(100.0, 100.0 + traj.duration, 0.05):
        p = monitor.observe("left_arm", traj, traj.sample(t), t)
        assert p.lag < 0.01
    # Started 0.3 s late (a new trajectory object: a new goal).
    late = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=200.0)
    for t in np.arange(200.0, 200.6, 0.02):
        p = monitor.observe("left_arm", late, late.sample(t - 0.3), t)
    assert p.lag == pytest.approx(0.3, abs=0.02)
    assert p.at == pytest.approx(0.6 - 0.3 - 0.02, abs=0.02)
    # Speed scaling 0.5: the observed rate says so, and the re-timed trajectory matches the arm from then on.
    slow = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=300.0)
    for t in np.arange(300.0, 301.0, 0.02):
        p = monitor.observe("left_arm", slow, slow.sample(300.0 + 0.5 * (t - 300.0)), t)
    assert p.rate == pytest.approx(0.5, abs=0.05)
    assert p.lag == pytest.approx(0.5, abs=0.03)
    retimed = monitor.retimed("left_arm", slow, p, 301.0)
    for t in (301.0, 301.4, 301.9):
        expected = slow.sample(300.0 + 0.5 * (t - 300.0))
        assert np.abs(retimed.sample(t) - expected).max() < 0.05  # seen 20 ms before the re-timing


def test_a_slowed_arm_is_re_timed_at_its_rate_not_again_and_again(cell):
    # An arm at 0.3x speed, watched as the Commander does: re-timed whenever it is more than the tolerance behind
    # what is committed now. Its rate is measured across the re-timings, so after the first few the committed
    # trajectory keeps up with it (measured afresh after each one, it was re-timed at full speed every ~70 ms).
    slow = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=300.0)
    assert slow.duration > 1.0
    monitor = ExecutionMonitor(0.05)
    committed, retimings = slow, 0
    for t in np.arange(300.0, 300.0 + 2.0 * slow.duration, 0.008):  # joint states at 125 Hz
        p = monitor.observe("left_arm", committed, slow.sample(300.0 + 0.3 * (t - 300.0)), t)
        if p.lag > monitor.lag_tolerance:
            committed, retimings = monitor.retimed("left_arm", committed, p, t), retimings + 1
    # While it has hardly moved (a quintic's first ~0.1 s at 0.3x changes the joints by less than STILL) nothing
    # says how fast it is: it is re-timed at full speed whenever it falls the tolerance behind again.
    assert 1 <= retimings <= 8
    assert p.rate == pytest.approx(1.0, abs=0.1)  # relative to the committed (re-timed) trajectory
    for t in (300.0 + 2.0 * slow.duration, 300.0 + 3.0 * slow.duration):  # where it will be, as committed
        assert np.abs(committed.sample(t) - slow.sample(300.0 + 0.3 * (t - 300.0))).max() < 0.05


def test_a_late_arm_endangers_the_arm_that_planned_on_its_timing(cell):
    # Left leaves L_FRONT for home at t = 0; right goes where left was, arriving after left has left.
    left = cell.time_parameterize("left_arm", [L_FRONT, home(cell, "left_arm")], start_time=0.0)
    right = cell.time_parameterize("right_arm", [home(cell, "right_arm"), R_INTO_L_FRONT], start_time=left.end_time)
    planner = Planner(cell)
    checker = planner.collision_checker("right_arm", {"left_arm": left})
    assert checker.is_trajectory_valid("right_arm", right) and planner.rest_is_free(checker, "right_arm", right,
                                                                                    {"left_arm": left})
    monitor = ExecutionMonitor(0.1)
    # Left has not moved at t = 0.5: it may go on at any rate, or not at all.
    now = 0.5
    p = monitor.observe("left_arm", left, L_FRONT, now)
    assert p.lag == pytest.approx(0.5, abs=0.05) and p.at < 0.05  # a min-jerk start barely moves at first
    futures = monitor.futures("left_arm", left, p, now)
    assert [rate for rate, _ in futures] == [0.0, 0.25, 0.5, 1.0]
    assert endangered(planner, "left_arm", futures, {"right_arm": right}) == ["right_arm"]
    # Had left kept to its plan (at full speed from where the plan has it now), right would be safe.
    on_time = [(1.0, left.progressed(now, now))]
    assert endangered(planner, "left_arm", on_time, {"right_arm": right}) == []


def test_progressed_is_the_same_spline_cut_and_stretched(cell):
    traj = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT, home(cell, "left_arm")], 10.0)
    rest = traj.progressed(0.7, 20.0, 0.5)
    for s in np.linspace(0.0, rest.duration, 9):
        assert np.abs(rest.sample(20.0 + s) - traj.sample(10.7 + 0.5 * s)).max() < 1e-9
    assert rest.end_time == pytest.approx(20.0 + (traj.duration - 0.7) / 0.5)
    with pytest.raises(ValueError):
        traj.progressed(0.0, 0.0, 0.0)


def test_an_arm_ahead_of_its_plan_is_seen_ahead_and_one_on_time_is_not(cell):
    # A move, a hold of 0.5 s at its end, and back: an arm resting there while the plan rests is on time.
    there = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=100.0)
    back = cell.time_parameterize("left_arm", [L_FRONT, home(cell, "left_arm")], start_time=there.end_time + 0.5)
    from multi_arm_planner.trajectory import concatenate
    plan = concatenate([there, back])
    monitor = ExecutionMonitor(0.05)
    for t in np.arange(100.0, plan.end_time, 0.008):
        p = monitor.observe("left_arm", plan, plan.sample(t), t)
        assert abs(p.lag) < 0.01, (t, p)
    # Running at 1.25x the plan (its speed scaling went up): ahead by a quarter of the time it has run.
    fast = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=200.0)
    for t in np.arange(200.0, 200.0 + 0.7 * fast.duration, 0.008):
        p = monitor.observe("left_arm", fast, fast.sample(200.0 + 1.25 * (t - 200.0)), t)
    assert p.lag == pytest.approx(-0.25 * (t - 200.0), abs=0.02)
    assert p.rate == pytest.approx(1.25, abs=0.05)
    # Arrived at its end early: ahead by the time the plan still needs.
    p = monitor.observe("left_arm", fast, fast.positions[-1], fast.end_time - 0.3)
    assert p.lag == pytest.approx(-0.3, abs=0.03)  # (the last few ms of a move are within encoder noise of its end)


def test_a_late_start_does_not_count_as_a_slow_arm(cell):
    # The arm stands at its start for 0.3 s, then runs at half speed, watched as the Commander does: its rate is
    # measured once it moves, so its re-timed trajectory runs at half speed, not at the average that includes the
    # standing (measured so, every re-timing made the prediction slower: 2.5 s grew to 8 s).
    plan = cell.time_parameterize("left_arm", [home(cell, "left_arm"), L_FRONT], start_time=300.0)
    monitor = ExecutionMonitor(0.05)

    def real(t):
        return plan.sample(300.0 + 0.5 * max(t - 300.3, 0.0))
    committed, retimings = plan, 0
    for t in np.arange(300.0, 300.3 + 2.0 * plan.duration, 0.008):
        p = monitor.observe("left_arm", committed, real(t), t)
        if abs(p.lag) > monitor.lag_tolerance:
            committed, retimings = monitor.retimed("left_arm", committed, p, t), retimings + 1
    assert retimings <= 10  # every ~56 ms while it stands (re-timed at full speed: nothing says it is slow yet)
    assert committed.end_time == pytest.approx(300.3 + 2.0 * plan.duration, abs=0.1)


def test_a_late_arm_endangers_every_arm_that_planned_on_its_timing():
    """Four arms (config/four_arms.yaml): the south-west arm, due to leave SW_GOAL, has not moved; the south-east
    and north-west arms are on their way to rests that collide with it there (test_commander's blockers), the
    north-east arm moves far from it. Both of the first two are endangered, the third is not."""
    import os

    from multi_arm_planner import Cell, cell_config
    from test_commander import BLOCKER_NW, BLOCKER_SE, SW_GOAL

    four = Cell.load(os.path.join(cell_config.PACKAGE_DIR, "config", "four_arms.yaml"))
    late = four.time_parameterize("south_west_arm", [SW_GOAL, home(four, "south_west_arm")], start_time=0.0)
    arriving = {arm: four.time_parameterize(arm, [home(four, arm), q], start_time=late.end_time)
                for arm, q in (("south_east_arm", BLOCKER_SE), ("north_west_arm", BLOCKER_NW))}
    far = home(four, "north_east_arm") + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])  # a short pan, at its base
    arriving["north_east_arm"] = four.time_parameterize("north_east_arm", [home(four, "north_east_arm"), far],
                                                        start_time=0.0)
    planner = Planner(four)
    monitor = ExecutionMonitor(0.1)
    now = 0.5
    p = monitor.observe("south_west_arm", late, SW_GOAL, now)
    futures = monitor.futures("south_west_arm", late, p, now)
    assert sorted(endangered(planner, "south_west_arm", futures, arriving)) == ["north_west_arm", "south_east_arm"]
    on_time = [(1.0, late.progressed(now, now))]
    assert endangered(planner, "south_west_arm", on_time, arriving) == []
