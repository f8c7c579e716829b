"""The paper's Plan (Fig. 1): the naive trajectory, checked in time against the other arm, reworked where it
collides; the estimate and its moving-average history."""

import os
import time

import numpy as np
import pytest

from multi_arm_planner import Cell, ReworkResult, cell_config
from multi_arm_planner.planner import REWORK_REFINE, MovingAverage, Planner, ReworkTimeEstimator

H = np.array([0.0, -np.pi / 2, 0.0, 0.0, 0.0, 0.0])
L = np.array([1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998,
              1.2200879940265308, -1.5707963267948961])
G = np.array([-0.654, -1.828, -1.761, 0.448, 0.654, 1.571])
# A right-arm goal near the left arm's place in front, whose IK solution nearest home is itself, free once the
# left arm is there, and whose straight, fastest move runs into the left arm on its way there. (Tests of the Rework
# plan to these joints: the pose has another solution reached free of the left arm, which a plan may fall back on.)
C = np.array([-0.688, -2.372, -1.386, -0.17, 0.48, 1.598])


@pytest.fixture(scope="module")
def cell():
    return Cell.load()


def dense_free(cell, result, committed, arm="right_arm", other="left_arm", step=0.005):
    """Every 5 ms of the result, with the other arm where its committed motion puts it."""
    q = cell.home.copy()
    motion = committed[other]
    for t in np.arange(result.start_time, result.end_time + 1e-9, step):
        q[cell.arm_slice(arm)] = result.sample(t)
        q[cell.arm_slice(other)] = motion.sample(t) if hasattr(motion, "sample") else motion
        if not cell.check(q):
            return False
    return True


def test_moving_average_uses_the_papers_alpha():
    avg = MovingAverage(10.0)
    avg.update(0.0)          # alpha = 2 / 2 = 1: the first item replaces the initial guess
    assert avg.value == 0.0
    avg.update(3.0)          # alpha = 2 / 3
    assert avg.value == pytest.approx(2.0)


def test_estimate_follows_the_papers_formula():
    est = ReworkTimeEstimator(scale=2.0, t_path=0.01, t_rework=0.1, collisions=0.5)
    assert est.estimate(5) == pytest.approx(2.0 * (0.01 * 4 + 0.1 * 0.5))
    assert est.rework_time() == pytest.approx(0.2)


def test_the_estimate_is_never_below_the_measured_planning_time():
    est = ReworkTimeEstimator(scale=1.0, t_path=0.0, t_rework=0.0, collisions=0.0)
    for _ in range(20):
        est.update(1, 0.001, 0, 0.0, planning_time=0.03)  # plans without rework took 30 ms
    assert 0.03 < est.estimate(2) < 0.04
    with pytest.raises(ValueError):
        ReworkTimeEstimator(scale=0.0)


def test_plan_without_conflict_keeps_the_naive_trajectory(cell):
    planner = Planner(cell, planner="birrt")
    pose = cell.fk("right_arm", np.array([0.3, -1.2, 1.0, -0.8, 1.2, 0.0]))
    res = planner.plan("right_arm", H, pose, {"left_arm": H}, now=10.0)
    assert res.reason == ""
    assert res.reworks == 0
    assert res.trajectory.start_time == pytest.approx(10.0 + res.estimate + planner.start_lead())
    np.testing.assert_allclose(cell.fk("right_arm", res.trajectory.positions[-1]), pose, atol=1e-9)


def test_plan_reworks_a_collision_with_the_moving_arm(cell):
    left = cell.time_parameterize("left_arm", [H, L], start_time=0.0)
    committed = {"left_arm": left}
    # A generous rework time: the time before the start is Rework's deadline, and this test is about the rework.
    planner = Planner(cell, planner="birrt", budget=2.0, estimator=ReworkTimeEstimator(t_rework=0.5))
    naive = cell.naive_plan("right_arm", H, cell.fk("right_arm", C))
    naive.trajectory.start_time = 0.05
    checker = planner.collision_checker("right_arm", committed)
    assert not checker.is_trajectory_valid("right_arm", naive.trajectory), "the naive move must collide"
    res = planner.plan("right_arm", H, C, committed, now=0.0)
    assert res.reason == "", res.reason
    assert res.reworks >= 1
    assert dense_free(cell, res.trajectory, committed)
    assert cell.check_limits("right_arm", res.trajectory) == ""
    np.testing.assert_allclose(res.trajectory.positions[0], H, atol=1e-12)
    # The history learned from this run.
    assert planner.estimator.t_rework.count == 1


def test_a_rework_never_runs_past_the_budget(cell):
    # A budget with no time for a rework: Plan gives up at once instead of finishing after the promised start.
    left = cell.time_parameterize("left_arm", [H, L], start_time=0.0)
    res = Planner(cell, planner="birrt", budget=0.01).plan("right_arm", H, C,
                                                           {"left_arm": left}, now=0.0)
    assert res.trajectory is None and res.error == "rework_failed"
    assert "no time left for a rework" in res.reason and res.planning_time < 0.5


def test_a_plan_that_needs_a_rework_starts_late_enough_for_it(cell):
    # The estimate promises no time for a rework (none was needed so far); the collision found needs one: the
    # start moves back by what a Rework takes, and that timing is checked.
    left = cell.time_parameterize("left_arm", [H, L], start_time=0.0)
    committed = {"left_arm": left}
    estimator = ReworkTimeEstimator(t_path=0.0, t_rework=0.15, collisions=0.0)
    planner = Planner(cell, planner="birrt", budget=2.0, estimator=estimator, start_lead=0.01)
    res = planner.plan("right_arm", H, C, committed, now=time.monotonic())
    assert res.reason == "", res.reason
    assert res.estimate >= estimator.rework_time()
    assert dense_free(cell, res.trajectory, committed)


def test_the_next_motion_starts_no_sooner_than_the_arm_is_free(cell):
    pose = cell.fk("right_arm", np.array([0.3, -1.2, 1.0, -0.8, 1.2, 0.0]))
    planner = Planner(cell, planner="birrt")
    res = planner.plan("right_arm", H, pose, {"left_arm": H}, now=10.0, earliest_start=15.0)
    assert res.reason == "" and res.trajectory.start_time == 15.0


def test_goal_where_the_other_arm_will_rest_is_not_executable(cell):
    committed = {"left_arm": L}
    # A right-arm goal inside the parked left arm's gripper.
    pose = cell.fk("left_arm", L)
    res = Planner(cell).plan("right_arm", H, pose, committed, now=0.0)
    assert res.trajectory is None
    assert res.reason


def test_a_blocked_goal_names_the_arms_resting_in_its_way_only():
    """In a four-arm cell the refusal names the arms whose rests the goal configuration touches (the south-east
    and north-west arms parked at test_commander's blockers), not every other arm."""
    from test_commander import BLOCKER_NW, BLOCKER_SE, SW_GOAL

    four = Cell.load(os.path.join(cell_config.PACKAGE_DIR, "config", "four_arms.yaml"))
    home = {a: four.home[four.arm_slice(a)] for a in four.arms}
    committed = dict(home, south_east_arm=BLOCKER_SE, north_west_arm=BLOCKER_NW)
    del committed["south_west_arm"]
    res = Planner(four).plan("south_west_arm", home["south_west_arm"], four.fk("south_west_arm", SW_GOAL), committed,
                             now=0.0)
    assert res.trajectory is None and res.error == "goal_blocked"
    assert res.reason.endswith("with where south_east_arm, north_west_arm will rest"), res.reason
    committed["north_west_arm"] = home["north_west_arm"]  # one of them alone
    res = Planner(four).plan("south_west_arm", home["south_west_arm"], four.fk("south_west_arm", SW_GOAL), committed,
                             now=0.0)
    assert res.reason.endswith("with where south_east_arm will rest"), res.reason


def test_unreachable_goal_says_so(cell):
    pose = np.eye(4)
    pose[:3, 3] = [3.0, 0.0, 0.5]
    res = Planner(cell).plan("right_arm", H, pose, {"left_arm": H}, now=0.0)
    assert res.trajectory is None
    assert "out of reach" in res.reason


def test_unknown_planner_is_rejected(cell):
    with pytest.raises(ValueError, match="unknown planner"):
        Planner(cell, planner="prm")


def test_a_goal_in_the_path_of_a_later_motion_is_refused(cell):
    """The right arm would arrive early and rest where the left arm passes later: not executable."""
    # The left arm waits 3 s, then sweeps down through the space in front of the right arm.
    left = cell.time_parameterize("left_arm", [H, [0.0, -0.2, 0.0, 0.0, 0.0, 0.0]], start_time=3.0)
    committed = {"left_arm": left}
    goal_q = np.array([-0.2, -1.2, 0.3, -0.8, 1.2, 0.0])
    q = cell.home.copy()
    q[6:] = goal_q
    q[:6] = [0.0, -0.2, 0.0, 0.0, 0.0, 0.0]
    if cell.check(q):
        pytest.skip("this goal does not lie in the sweep")
    res = Planner(cell).plan("right_arm", H, cell.fk("right_arm", goal_q), committed, now=0.0)
    assert res.trajectory is None
    assert "after arrival" in res.reason or "rest" in res.reason


def test_a_blocked_ik_choice_gives_way_to_another_solution(cell):
    # The naive plan's IK solution for this right-arm pose collides with the left arm parked at L_FRONT; another
    # solution of the same pose does not, and Plan takes it.
    l_front = np.array([1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998, 1.2, 0.0])
    q = np.array([-2.9274832628879293, -0.6011815753984826, 0.4898268400678192, -1.5493170877804023,
                  -0.9536938981968786, 0.6883202097443561])
    pose = cell.fk("right_arm", q)
    naive = cell.naive_plan("right_arm", H, pose, 0.0, 1.0)
    full = cell.home.copy()
    full[cell.arm_slice("left_arm")] = l_front
    full[cell.arm_slice("right_arm")] = naive.goal
    assert naive.success and not cell.check(full)
    res = Planner(cell).plan("right_arm", H, pose, {"left_arm": l_front}, now=0.0)
    assert res.reason == "" and res.trajectory is not None
    goal = res.trajectory.positions[-1]
    full[cell.arm_slice("right_arm")] = goal
    assert cell.check(full) and np.abs(goal - naive.goal).max() > 1e-3
    assert np.abs(cell.fk("right_arm", goal) - pose).max() < 1e-6


# A right-arm start from which the pose of GOAL_Q's tool has a nearest IK solution the arm cannot reach (no path
# within a second), while others are a straight move away (found with the e2e benchmark's goal sampler, seed 12).
START_Q = np.array([-2.201094498778826, -0.48645069788062134, -0.9307164559423504, -2.5855753986231114,
                    -2.864002404734124, -1.8385535881132213])
GOAL_Q = np.array([0.4141335971274702, -0.8212442586551996, -2.3238135857600977, -1.3256555980322378,
                   -1.6061068875658777, 3.059091449496302])


def test_a_naive_plan_takes_an_ik_solution_it_can_reach(cell):
    pose = cell.fk("right_arm", GOAL_Q)
    nearest = cell.ik("right_arm", pose, seed=START_Q)[0]
    assert not cell.naive_plan("right_arm", START_Q, nearest, 0.0, 0.3).success  # that one: no path
    naive = cell.naive_plan("right_arm", START_Q, pose, 0.0, 1.0)
    assert naive.success and naive.straight, naive.reason
    np.testing.assert_allclose(cell.fk("right_arm", naive.trajectory.positions[-1]), pose, atol=1e-9)
    np.testing.assert_allclose(naive.trajectory.positions[-1], naive.goal)


def test_a_naive_plan_to_joints_checks_them(cell):
    naive = cell.naive_plan("right_arm", H, GOAL_Q)
    assert naive.success
    np.testing.assert_array_equal(naive.trajectory.positions[-1], GOAL_Q)
    beyond = GOAL_Q.copy()
    beyond[0] = 7.0  # outside the joint limits (+-2 pi)
    assert cell.naive_plan("right_arm", H, beyond).error == "outside_limits"
    into_base = np.array([0.0, 0.0, np.pi, 0.0, 0.0, 0.0])  # folded back onto itself
    folded = cell.home.copy()
    folded[cell.arm_slice("right_arm")] = into_base
    assert not cell.check(folded)
    assert cell.naive_plan("right_arm", H, into_base).error == "goal_in_collision"


def test_plan_to_joints_ends_exactly_there(cell):
    # Make-way moves go to the home joint state itself, not to an IK solution of its tool pose.
    start = np.array([-1.429, -2.151, 0.94, -1.931, 1.429, 1.571])
    res = Planner(cell).plan("left_arm", start, H, {"right_arm": H}, now=0.0)
    assert res.reason == ""
    np.testing.assert_allclose(res.trajectory.positions[-1], H, atol=1e-12)


def test_a_reworked_plan_arrives_no_later_than_waiting_for_the_other_arm(cell):
    # The simple alternative to a rework: stay at the start until the left arm's motion has ended, then go
    # straight. Plan takes whichever arrives first; the waiting plan, when chosen, is checked densely here.
    left = cell.time_parameterize("left_arm", [H, L], start_time=0.0)
    committed = {"left_arm": left}
    planner = Planner(cell, planner="birrt", budget=2.0, estimator=ReworkTimeEstimator(t_rework=0.5))
    res = planner.plan("right_arm", H, C, committed, now=0.0)
    assert res.reason == "", res.reason
    naive = cell.naive_plan("right_arm", H, cell.fk("right_arm", C))
    waiting = cell.time_parameterize("right_arm", [H, naive.trajectory.positions[-1]], start_time=left.end_time)
    if dense_free(cell, waiting, committed) and res.trajectory.start_time <= left.end_time:
        assert res.trajectory.end_time <= waiting.end_time + 1e-6
    assert dense_free(cell, res.trajectory, committed)
    if res.reworks == 0:  # it waited: it stays at H, then moves as the naive plan
        np.testing.assert_allclose(res.trajectory.sample(res.trajectory.end_time - waiting.duration), H, atol=1e-9)


class FailingReworker:
    """Rework that never finds a path (so the plan must wait); counts its calls."""

    def __init__(self):
        self.calls = 0

    def __call__(self, *args):
        self.calls += 1
        return ReworkResult(False, None, 0.0, "no path (test)", 0, 0.0)


def test_a_waiting_plan_goes_once_the_arm_in_its_way_has_passed(cell):
    # The left arm passes through the right arm's way to C, then goes on moving far from it for 5 more seconds.
    # With no rework, the right arm waits at H and then goes as the naive plan does: once the left arm has
    # passed, not once all its motions have ended.
    far = np.array([2.8, -1.2, 1.0, -0.8, 1.2, 0.0])
    left = cell.time_parameterize("left_arm", [H, L, H, far, H, far], start_time=0.0)
    committed = {"left_arm": left}
    reworker = FailingReworker()
    planner = Planner(cell, budget=2.0, estimator=ReworkTimeEstimator(t_rework=0.5), reworker=reworker)
    res = planner.plan("right_arm", H, C, committed, now=0.0)
    assert res.reason == "" and res.reworks == 0 and reworker.calls >= 1, res.reason
    naive = cell.naive_plan("right_arm", H, cell.fk("right_arm", C)).trajectory
    moves_at = res.trajectory.end_time - naive.duration
    assert dense_free(cell, res.trajectory, committed)
    np.testing.assert_allclose(res.trajectory.sample(moves_at), H, atol=1e-9)
    np.testing.assert_allclose(res.trajectory.positions[-1], naive.positions[-1], atol=1e-9)
    # The oracle: going straight at once meets the left arm; it went seconds before the left arm stopped.
    naive.start_time = res.trajectory.start_time
    assert not dense_free(cell, naive, committed)
    assert moves_at < left.end_time - 3.0, (moves_at, left.end_time)


def test_a_plan_does_not_stop_at_waypoints_unless_it_must(cell):
    """A path of several waypoints is executed without stopping at them when that is certified (and sooner);
    otherwise the trajectory that stops is kept."""
    planner = Planner(cell, planner="birrt")
    committed = {"left_arm": cell.home[cell.arm_slice("left_arm")]}
    checker = planner.collision_checker("right_arm", committed)
    waypoints = [H, H + np.array([-0.5, -0.3, 0.4, 0.0, 0.2, 0.0]), H + np.array([-0.9, -0.2, 0.9, 0.3, 0.2, 0.0])]
    stops = cell.time_parameterize("right_arm", waypoints, start_time=5.0)
    assert checker.is_trajectory_valid("right_arm", stops)
    smooth = planner._without_stops(checker, "right_arm", stops, committed)
    assert len(smooth.rest_points()) == 2 and smooth.end_time < stops.end_time
    assert smooth.start_time == stops.start_time
    assert dense_free(cell, smooth, committed) and cell.check_limits("right_arm", smooth) == ""

    class Refusing:  # a checker for which the cut corners collide
        def is_trajectory_valid(self, arm, trajectory):
            return len(trajectory.rest_points()) == 3
    assert planner._without_stops(Refusing(), "right_arm", stops, committed) is stops

    # Each joint cutting its corner apart goes further from the path than all cutting it together: when only the
    # latter is free, the latter (a path, seed 0 of a search, where both rest nowhere, apart the sooner).
    waypoints = [H, H + np.array([0.1, 0.5, -0.1, 0.2, -0.4, 0.4]), H + np.array([-0.1, 0.5, -0.7, -0.2, 0.0, 0.6])]
    stops = cell.time_parameterize("right_arm", waypoints, start_time=5.0)
    smooth = planner._without_stops(checker, "right_arm", stops, committed)
    together = cell.time_parameterize("right_arm", waypoints, 5.0, stop_at_waypoints=False, per_joint=False)
    assert len(together.rest_points()) == 2 and smooth.duration < together.duration - 0.05

    class FreeOnlyTogether:
        def __getattr__(self, name):
            return getattr(checker, name)

        def is_trajectory_valid(self, arm, trajectory):
            return len(trajectory.rest_points()) == 3 or abs(trajectory.duration - together.duration) < 1e-12
    chosen = planner._without_stops(FreeOnlyTogether(), "right_arm", stops, committed)
    np.testing.assert_array_equal(chosen.times, together.times)
    np.testing.assert_array_equal(chosen.positions, together.positions)


class RunsChecker:
    """A CollisionChecker for which the waypoint segments starting at `colliding` (indices into `waypoints`)
    collide, each a run of its own, and nothing else does; no wait is found."""

    def __init__(self, waypoints, colliding):
        self.starts = [np.asarray(waypoints[i]) for i in colliding]

    def find_collisions(self, arm, segment):
        return {"collides": any(np.allclose(segment.positions[0], s) for s in self.starts)}

    def first_valid_point(self, arm, trajectory, from_index):
        return from_index  # each run is one segment: the trajectory is free again where it ends


class StraightReworker:
    """Rework that moves straight from where the run starts to where it ends, after `refining` seconds of which
    the first `solved` found it; records its requests and the refine times asked for."""

    def __init__(self, cell, solved=0.0, refining=0.0):
        self.cell, self.requests, self.refine = cell, [], []
        self.solved, self.refining = solved, refining

    def __call__(self, cc, arm, start, start_time, goal, planner, budget, committed, sampler, refine):
        self.requests.append((np.asarray(start), start_time, np.asarray(goal)))
        self.refine.append(refine)
        time.sleep(self.refining)
        trajectory = self.cell.time_parameterize(arm, [start, goal], start_time=start_time)
        return ReworkResult(True, trajectory, self.refining, "", 1, self.solved)


def test_a_naive_trajectory_with_two_colliding_runs_gets_both_reworked(cell):
    # Waypoint segments 0 and 2 of four collide (two runs, a free segment between them): each is reworked from
    # where it starts, at the time the trajectory so far reaches it, to where it ends, and the rest follows.
    waypoints = [H, H + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0]), H + np.array([0.3, -0.3, 0.0, 0.0, 0.0, 0.0]),
                 H + np.array([0.3, -0.3, 0.4, 0.0, 0.0, 0.0]), H + np.array([0.3, -0.3, 0.4, 0.5, 0.0, 0.0])]
    naive = cell.time_parameterize("right_arm", waypoints, start_time=1.0)
    reworker = StraightReworker(cell)
    planner = Planner(cell, budget=1.0, reworker=reworker)
    done = planner._rework_collisions(RunsChecker(waypoints, [0, 2]), "right_arm", naive, {}, time.monotonic() + 1.0)
    trajectory, reworked, reworks, resolved, _, _, _, failure = done
    assert failure == "" and reworks == 2 and resolved == 2 and len(reworked) == 2
    for (start, _, goal), i in zip(reworker.requests, (0, 2)):
        np.testing.assert_allclose(start, waypoints[i], atol=1e-12)
        np.testing.assert_allclose(goal, waypoints[i + 1], atol=1e-12)
    # The second run starts when the first rework and the free segment after it have brought the arm there.
    free_segment = cell.time_parameterize("right_arm", waypoints[1:3]).duration
    first = cell.time_parameterize("right_arm", waypoints[0:2]).duration
    assert reworker.requests[1][1] == pytest.approx(1.0 + first + free_segment)
    np.testing.assert_allclose(trajectory.positions[-1], waypoints[-1], atol=1e-12)
    assert trajectory.start_time == pytest.approx(1.0)


def test_a_rework_may_refine_its_answer_and_the_estimate_learns_the_time_to_its_first_solution(cell):
    # The Rework is asked to go on for a quicker answer (REWORK_REFINE, at most half the time left): the start
    # does not wait for it. The estimate of the next plans learns how long finding a solution took, not the refining.
    waypoints = [H, H + np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])]
    naive = cell.time_parameterize("right_arm", waypoints, start_time=1.0)
    reworker = StraightReworker(cell, solved=0.01, refining=0.08)
    planner = Planner(cell, budget=1.0, reworker=reworker)
    for left in (1.0, 0.06):
        done = planner._rework_collisions(RunsChecker(waypoints, [0]), "right_arm", naive, {}, time.monotonic() + left)
        rework_time, failure = done[6], done[7]
        assert failure == ""
        assert 0.0 < reworker.refine[-1] <= min(REWORK_REFINE, 0.5 * left)
        assert rework_time < 0.05, "the 0.07 s of refining are not what a Rework needs"


def test_a_rework_given_the_budget_that_fails_says_so(cell):
    # The left arm rests across the right arm's straight way to a free goal (seen in the e2e benchmark), so no wait
    # helps; the right arm is busy for 2 s, so its Rework has about the whole budget. When that fails, the plan says
    # so at once (it used to try again with no time left, and report that instead).
    start = np.array([-0.5330457064522319, -2.3093903457287457, 0.02163872577815481, -0.955842290981348,
                      -2.40511454397565, 2.79727593321473])
    goal = np.array([1.1737586722703528, -2.453103334656188, 1.7057411655881018, 0.5595228654992443,
                     0.004855897498316651, 2.295788149395778])
    parked = np.array([-0.6752551763136321, -0.9700562205008337, 0.4732193523875235, -0.8119669837831431,
                       -1.6722009257107266, 0.19994034776612674])
    full = cell.home.copy()
    full[cell.arm_slice("left_arm")] = parked
    a, b = full.copy(), full.copy()
    a[cell.arm_slice("right_arm")], b[cell.arm_slice("right_arm")] = start, goal
    assert cell.check(a) and cell.check(b) and not cell.check_segment(a, b)
    reworker = FailingReworker()
    planner = Planner(cell, budget=1.0, reworker=reworker)
    res = planner.plan("right_arm", start, goal, {"left_arm": parked}, now=0.0,
                       earliest_start=2.0)
    assert res.trajectory is None and res.error == "rework_failed" and res.reason == "rework failed: no path (test)"
    assert reworker.calls == 1 and res.reworks == 1


def test_the_estimate_counts_the_time_the_naive_plan_took(cell, monkeypatch):
    # A naive plan that takes 0.2 s (a detour through RRT-Connect; 0.3 s seen in an e2e run) is part of planning:
    # the start the estimate sets leaves room for it, so it neither overruns nor eats the time of what follows.
    naive_plan = cell.naive_plan

    def slow(*args, **kwargs):
        time.sleep(0.2)
        return naive_plan(*args, **kwargs)

    monkeypatch.setattr(cell, "naive_plan", slow)
    planner = Planner(cell, planner="birrt", estimator=ReworkTimeEstimator(t_path=0.02, t_rework=0.0))
    pose = cell.fk("right_arm", np.array([0.3, -1.2, 1.0, -0.8, 1.2, 0.0]))
    res = planner.plan("right_arm", H, pose, {"left_arm": H}, now=time.monotonic())
    assert res.reason == "" and res.planning_time >= 0.2
    assert res.estimate >= 0.2 and res.to_wait >= 0.0, (res.estimate, res.to_wait)


class ReworkerWantingTime:
    """The real Rework, failing when given less than `factor` times the time it had in its first call (a Rework
    that had too little time to find a path); records the times it was given."""

    def __init__(self, factor):
        self.factor, self.budgets = factor, []

    def __call__(self, cc, arm, start, start_time, goal, planner, budget, committed, sampler, refine):
        self.budgets.append(budget)
        if budget < self.factor * self.budgets[0]:
            return ReworkResult(False, None, budget, "no path found in time (test)", 0, 0.0)
        return cc.rework(arm, start, start_time, goal, planner, budget, sampler, refine=refine)


def test_a_rework_that_failed_for_lack_of_time_gets_twice_that_time_with_a_later_start(cell):
    # The estimate leaves the Rework some 0.1 s and it finds nothing in that time: the plan starts later so that
    # the Rework gets twice the time (not once more the estimate's, in which it fails as surely), and succeeds.
    left = cell.time_parameterize("left_arm", [H, L], start_time=0.0)
    committed = {"left_arm": left}
    reworker = ReworkerWantingTime(1.9)
    planner = Planner(cell, planner="birrt", budget=2.0, reworker=reworker,
                      estimator=ReworkTimeEstimator(t_path=0.0, t_rework=0.01, collisions=0.0))
    res = planner.plan("right_arm", H, C, committed, now=time.monotonic(), min_estimate=0.15)
    assert res.reason == "", (res.reason, reworker.budgets)
    assert len(reworker.budgets) == 2 and reworker.budgets[1] >= 1.9 * reworker.budgets[0], reworker.budgets
    assert res.reworks >= 1 and dense_free(cell, res.trajectory, committed)


def test_a_pose_whose_rework_failed_with_the_budget_is_reached_by_another_ik_solutions_free_move(cell):
    # The left arm is parked across the right arm's straight way to the naive plan's IK solution (nearest the
    # start), so no wait helps, and no Rework finds a path (FailingReworker). The right arm is busy for 2 s, so that
    # Rework had about the whole budget: the plan takes another solution of the same pose, reached by a straight move
    # free of the left arm. With a short deadline (a quick retry may still find a path) it is refused instead.
    q = np.array([1.937, -1.188, 1.768, -3.062, 2.333, -2.122])
    pose = cell.fk("right_arm", q)
    committed = {"left_arm": L}
    naive = cell.naive_plan("right_arm", H, pose, 2.0)
    assert np.abs(naive.goal - q).max() > 0.5 and not dense_free(cell, naive.trajectory, committed)
    to_its_own = Planner(cell, reworker=FailingReworker()).plan("right_arm", H, naive.goal, committed, now=0.0,
                                                                earliest_start=2.0)
    assert to_its_own.error == "rework_failed", to_its_own.reason
    reworker = FailingReworker()
    res = Planner(cell, reworker=reworker).plan("right_arm", H, pose, committed, now=0.0, earliest_start=2.0)
    assert res.reason == "" and res.reworks == 0 and reworker.calls == 1, res.reason
    t = res.trajectory
    np.testing.assert_allclose(cell.fk("right_arm", t.positions[-1]), pose, atol=1e-9)
    assert np.abs(t.positions[-1] - naive.goal).max() > 0.5 and len(t.rest_points()) == 2
    assert t.start_time == 2.0 and dense_free(cell, t, committed) and cell.check_limits("right_arm", t) == ""
    short = Planner(cell, reworker=FailingReworker()).plan("right_arm", H, pose, committed, now=0.0)
    assert short.error == "rework_failed", short.reason


def test_a_pose_whose_rework_succeeds_keeps_the_rework(cell):
    # A pose with a free straight way to another IK solution while the left arm moves: a Rework that succeeds is
    # kept (the naive plan's own solution; StraightReworker), the other solution is only a failed Rework's fallback.
    q = np.array([-1.2915, -1.1044, -2.3672, -1.6176, 0.6573, 1.4514])
    pose = cell.fk("right_arm", q)
    committed = {"left_arm": cell.time_parameterize("left_arm", [H, L], start_time=0.0)}
    naive = cell.naive_plan("right_arm", H, pose, 0.1)
    reworker = StraightReworker(cell)
    res = Planner(cell, reworker=reworker).plan("right_arm", H, pose, committed, now=0.0)
    assert res.reason == "" and res.reworks == 1 and len(reworker.requests) == 1, res.reason
    np.testing.assert_allclose(res.trajectory.positions[-1], naive.goal, atol=1e-9)
