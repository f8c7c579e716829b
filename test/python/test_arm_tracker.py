"""The GroupCommander's state, ROS-free (multi_arm_planner.arm_tracker.ArmTracker): status through a whole motion
(idle, planning, waiting, moving, idle), availability, the held point, what the others plan against, lateness.
The clock is a fake one, advanced by the tests."""

import numpy as np
import pytest

from multi_arm_planner import Trajectory
from multi_arm_planner.arm_tracker import ArmTracker

HOME = np.array([0.0, -np.pi / 2, 0.0, 0.0, 0.0, 0.0])
GOAL = np.array([0.5, -1.2, 0.3, 0.0, 0.0, 0.0])
NAMES = [f"j{i}" for i in range(6)]


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


@pytest.fixture
def clock():
    return Clock()


@pytest.fixture
def tracker(clock):
    t = ArmTracker("left_arm", HOME, clock, state_timeout=1.0)
    t.on_joint_state(HOME, clock())
    t.on_server(True)
    return t


def motion(start, duration=2.0):
    return Trajectory(NAMES, [0.0, duration], [HOME, GOAL], start_time=start)


def test_status_follows_a_whole_motion(tracker, clock):
    assert tracker.status() == "idle" and not tracker.busy()
    tracker.set_planning(True)
    assert tracker.status() == "planning"
    trajectory = motion(clock.t + 0.5)
    tracker.commit(trajectory)
    tracker.set_planning(False)
    assert tracker.status() == "waiting" and tracker.busy() and not tracker.start_due()
    clock.t += 0.5
    # Its start has come, but its goal is not sent yet (the motion before ended late): still waiting, not started.
    assert tracker.status() == "waiting" and not tracker.start_due()
    tracker.mark_sent()
    assert tracker.status() == "moving" and tracker.start_due() and not tracker.start_due()  # reported once
    clock.t += 1.0
    tracker.on_joint_state(trajectory.sample(clock.t), clock.t)
    assert tracker.status() == "moving" and tracker.position_known()
    clock.t += 1.0  # the end: still moving until the controller reports
    tracker.on_joint_state(GOAL, clock.t)
    assert tracker.status() == "moving"
    tracker.finish(True)
    assert tracker.status() == "idle" and not tracker.busy()


def test_unavailable_without_fresh_joint_states_or_server(tracker, clock):
    clock.t += 1.5
    assert tracker.status() == "unavailable" and tracker.busy()
    tracker.on_joint_state(HOME, clock.t)
    assert tracker.status() == "idle"
    tracker.on_server(False)
    assert tracker.status() == "unavailable"
    tracker.on_server(True)
    assert tracker.on_foreign_goals(["someone"]) == "began"
    assert tracker.status() == "unavailable" and not tracker.position_known()
    assert tracker.on_foreign_goals([]) == "ended" and tracker.status() == "idle"


def test_a_new_tracker_knows_nothing(clock):
    t = ArmTracker("left_arm", HOME, clock)
    assert t.status() == "unavailable" and not t.has_state()
    np.testing.assert_array_equal(t.motion(), HOME)  # planned against at home until heard of
    with pytest.raises(RuntimeError):
        t.joints()


def test_others_plan_against_the_trajectory_then_the_held_point(tracker, clock):
    trajectory = motion(clock.t + 0.1)
    tracker.commit(trajectory)
    assert tracker.motion() is trajectory
    clock.t += 2.2
    tracker.finish(True)
    # The last joint state is a few milliseconds old, close to the goal: the held point is the truth.
    tracker.on_joint_state(GOAL + 1e-3, clock.t - 0.004)
    np.testing.assert_array_equal(tracker.joints(), GOAL)
    np.testing.assert_array_equal(tracker.motion(), GOAL)
    tracker.on_joint_state(GOAL + 0.2, clock.t)  # moved away from it (by hand, another client): measured
    np.testing.assert_allclose(tracker.joints(), GOAL + 0.2)


def test_a_failed_motion_is_not_planned_against(tracker, clock):
    tracker.commit(motion(clock.t + 0.1))
    clock.t += 1.0
    stopped_at = motion(clock.t - 0.9).sample(clock.t)
    tracker.on_joint_state(stopped_at, clock.t)
    assert tracker.request_stop("another arm is late") and tracker.stop_reason() == "another arm is late"
    tracker.finish(False)
    np.testing.assert_allclose(tracker.motion(), stopped_at)
    assert not tracker.request_stop("nothing runs")


def test_a_stopped_arm_is_planned_against_as_it_decelerates_and_takes_no_motion_until_at_rest(tracker, clock):
    from multi_arm_planner.arm_tracker import SETTLE_TIME
    moving = motion(clock.t + 0.1)
    tracker.commit(moving)
    clock.t += 1.0
    stopping = Trajectory.stopping(NAMES, moving.state(clock.t), clock.t, np.full(6, 5.0))
    assert stopping.duration > 0.05  # it really moves on after the cancel
    tracker.on_joint_state(moving.sample(clock.t), clock.t)
    assert tracker.request_stop("another arm is late", stopping)
    tracker.finish(False)  # the controller reports the cancel at once, the arm still decelerating
    assert tracker.motion() is stopping and tracker.busy() and tracker.settling()
    assert tracker.status() == "moving"
    clock.t = stopping.end_time + SETTLE_TIME / 2
    tracker.on_joint_state(stopping.positions[-1], clock.t)
    # At rest as predicted, but not yet measured there long enough: the cancel may have arrived late.
    np.testing.assert_allclose(tracker.motion(), stopping.positions[-1])
    assert tracker.busy() and tracker.status() == "moving"
    clock.t = stopping.end_time + SETTLE_TIME
    tracker.on_joint_state(stopping.positions[-1] + 1e-3, clock.t)
    assert not tracker.busy() and tracker.status() == "idle"
    np.testing.assert_allclose(tracker.motion(), stopping.positions[-1] + 1e-3)


def test_late_and_overdue_arms_are_not_known(tracker, clock):
    trajectory = motion(clock.t + 0.1)
    tracker.commit(trajectory)
    clock.t += 0.5
    tracker.retime(motion(clock.t))  # fell behind: re-timed, its timing is a guess until it ends
    assert not tracker.position_known()
    tracker.finish(True)
    assert tracker.position_known()
    tracker.commit(motion(clock.t + 0.1))
    clock.t += 2.2  # past its end, still executing: nobody knows where along its path it is
    assert tracker.overdue() and not tracker.position_known()


def test_joint_state_stamps_are_when_the_arm_was_there(tracker, clock):
    tracker.on_joint_state(GOAL, clock.t - 0.03)  # delivered late
    q, seen = tracker.measured()
    np.testing.assert_array_equal(q, GOAL)
    assert seen == pytest.approx(clock.t - 0.03)
    tracker.on_joint_state(HOME, 0.0)  # no stamp: taken as now
    assert tracker.measured()[1] == clock.t
