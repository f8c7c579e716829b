"""Dispatch and SelectGroup with simulated GroupCommanders (no ROS): every goal ends in exactly one outcome
(reached, or rejected with each arm's reason), clear_queue, making way only when it frees the goal, a refused goal
waiting for a change before it is retried (and discarded when nothing will change), selection in priority order by
the arm that finishes soonest, the events of a goal, pipelining, no commit against an arm whose timing is
uncertain."""

import os
import threading
import time

import numpy as np
import pytest

from multi_arm_planner import Cell, cell_config
from multi_arm_planner.arm_tracker import ArmTracker
from multi_arm_planner.commander import Commander
from multi_arm_planner.goal_queue import GoalQueue
from multi_arm_planner.planner import PlanResult
from multi_arm_planner.test_suite import HOME, SYNC_LEFT

from cell_poses import L_FRONT, R_INTO_L_FRONT, arm_home


class FakeGroup(ArmTracker):
    """An arm whose controller executes instantly in simulated time: the arm ends where its trajectory ends."""

    def __init__(self, cell, name, clock):
        super().__init__(name, cell.home[cell.arm_slice(name)], clock, state_timeout=float("inf"))
        self.cell = cell
        self.on_server(True)
        self.on_joint_state(cell.home[cell.arm_slice(name)], clock())
        self.executed = []

    @property
    def q(self):
        return self.measured()[0]

    @q.setter
    def q(self, value):
        self.on_joint_state(value, self.clock())

    def stop(self, reason, stopping=None):
        self.request_stop(reason, stopping)

    def execute(self, trajectory, on_sent=None):
        if on_sent is not None:
            on_sent()
        time.sleep(0.01)
        self.q = trajectory.positions[-1].copy()
        self.executed.append(trajectory)
        return True, ""


@pytest.fixture
def setup():
    cell = Cell.load()
    clock = time.monotonic
    groups = [FakeGroup(cell, a, clock) for a in cell.arms]
    outcomes, events = [], []

    def on_event(event):
        events.append(event)
        if event.final and event.goal is not None:
            outcomes.append(event.goal)
    cmd = Commander(cell, groups, "birrt", GoalQueue(retries=2), clock, on_event=on_event)
    cmd.events = events
    yield cell, cmd, outcomes
    cmd.stop()


def wait_until(predicate, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.01)
    return predicate()


def wait_for(outcomes, n, timeout=20.0):
    deadline = time.monotonic() + timeout
    while len(outcomes) < n and time.monotonic() < deadline:
        time.sleep(0.01)
    return len(outcomes) >= n


def reachable(cell, arm, q):
    return cell.fk(arm, np.asarray(q, dtype=float))


def front_centre():
    """A fruit both arms can pick: in front of the base, between the arms, the tool pointing forward (+y)."""
    pose = np.eye(4)
    pose[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # tool x = world x, tool z = world +y
    pose[:3, 3] = [0.0, 0.45, 0.55]
    return pose


def test_every_goal_ends_in_one_outcome(setup):
    cell, cmd, outcomes = setup
    cmd.start()
    # The assigned goals lie to the outer sides (pan 0 points at the other arm), so the fruit between them is free.
    poses = [("left_arm", [2.3, -1.2, 1.0, -0.8, 1.2, 0.0]), ("right_arm", [0.8, -1.2, 1.0, -0.8, 1.2, 0.0])]
    goals = [cmd.submit(reachable(cell, arm, q), arm, 1) for arm, q in poses]
    goals.append(cmd.submit(front_centre(), "", 1))
    unreachable = np.eye(4)
    unreachable[:3, 3] = [3, 0, 0.5]
    goals.append(cmd.submit(unreachable, "", 0))
    goals.append(cmd.submit(np.eye(4), "middle_arm", 0))
    assert wait_for(outcomes, len(goals))
    assert sorted(g.id for g in outcomes) == sorted(g.id for g in goals)
    by_id = {g.id: g for g in outcomes}
    assert [by_id[g.id].outcome for g in goals[:3]] == ["reached"] * 3, [by_id[g.id].reason for g in goals[:3]]
    # Out of reach of every arm: rejected at once, with each arm's reason, no retries spent.
    assert by_id[goals[3].id].outcome == "rejected" and "no arm can reach" in by_id[goals[3].id].reason
    assert "out of reach" in by_id[goals[3].id].reason and by_id[goals[3].id].attempts == 2
    assert by_id[goals[4].id].outcome == "rejected" and "unknown arm" in by_id[goals[4].id].reason


def overrun_first_plan(cmd):
    """Makes the commander's first plan come back as if planning had taken 0.2 s longer than estimated (its start
    is past); returns the list that will hold that plan's trajectory."""
    plan, overran = cmd.planner.plan, []

    def late_plan(*args, **kwargs):
        result = plan(*args, **kwargs)
        if result.trajectory is not None and not overran:
            result.trajectory.start_time = cmd.clock() - 0.1
            result = result._replace(to_wait=-0.2)
            overran.append(result.trajectory)
        return result
    cmd.planner.plan = late_plan
    return overran


def test_a_plan_that_overran_its_estimate_starts_later_instead_of_being_made_again(setup):
    cell, cmd, outcomes = setup
    overran = overrun_first_plan(cmd)
    cmd.start()
    goal = cmd.submit(front_centre(), "", 0)
    assert wait_for(outcomes, 1) and outcomes[0].outcome == "reached", outcomes[0].reason
    events = [e for e in cmd.events if e.goal_id == goal.id]
    assert [e.event for e in events].count("planned") == 1 and not [e for e in events if e.event == "refused"]
    committed = next(e for e in events if e.event == "committed")
    assert committed.reason_code == "overrun" and "longer than estimated" in committed.reason
    # The executed trajectory is the planned one, started no sooner than it could be sent once committed.
    assert committed.start_time >= committed.stamp and overran[0].start_time < committed.stamp
    np.testing.assert_allclose(committed.trajectory.positions, overran[0].positions)


def test_a_start_moved_later_leaves_room_for_its_own_check(setup):
    # A start that must move later is checked again; in a mesh cell with both arms planning that check took 0.2 s,
    # and the start it had set was past when the plan was committed (the goal then reached its controller late,
    # was bridged beyond the velocity limit and failed).
    cell, cmd, outcomes = setup
    overrun_first_plan(cmd)
    checker_of = cmd.planner.collision_checker

    class SlowChecker:
        def __init__(self, checker):
            self.checker = checker

        def is_trajectory_valid(self, arm, trajectory):
            time.sleep(0.2)
            return self.checker.is_trajectory_valid(arm, trajectory)

        def __getattr__(self, name):
            return getattr(self.checker, name)

    cmd.planner.collision_checker = lambda *args, **kwargs: SlowChecker(checker_of(*args, **kwargs))
    cmd.start()
    goal = cmd.submit(front_centre(), "", 0)
    assert wait_for(outcomes, 1) and outcomes[0].outcome == "reached", outcomes[0].reason
    committed = next(e for e in cmd.events if e.goal_id == goal.id and e.event == "committed")
    assert committed.reason_code == "overrun"
    assert committed.start_time >= committed.stamp + cmd.delivery.bound(), (committed.start_time, committed.stamp)


def test_a_rework_that_ran_out_of_its_estimate_is_tried_again_at_once_one_given_the_budget_waits(setup):
    cell, cmd, outcomes = setup
    cmd.make_way = False
    estimates = []

    def failing_plan(arm, start, target, committed, now=None, min_estimate=0.0, earliest_start=None):
        estimates.append(min_estimate)
        return PlanResult(None, 0.0, "rework failed: no path (test)", 1, estimate, 0.01, error="rework_failed")
    cmd.planner.plan = failing_plan
    goal = cmd.submit(cell.fk("right_arm", [0.8, -1.2, 1.0, -0.8, 1.2, 0.0]), "right_arm", 3)
    # Its Rework's deadline was an estimate short of the budget: the next attempt gets twice that, at once.
    estimate = 0.1
    assert cmd.queue.remove(goal)
    cmd.dispatch(goal, "right_arm")
    assert goal.min_estimate == pytest.approx(0.2) and cmd._ready(goal, "right_arm")
    # Given the whole budget, it waits until something changes (here: the left arm commits a motion).
    estimate = cmd.planner.budget
    assert cmd.queue.remove(goal)
    cmd.dispatch(goal, "right_arm")
    assert goal.min_estimate == pytest.approx(0.2) and not cmd._ready(goal, "right_arm")
    cmd._arm_version["left_arm"] += 1
    assert cmd._ready(goal, "right_arm")
    assert estimates == [0.0, 0.2] and not outcomes and goal in cmd.queue.snapshot()


def test_a_goal_refused_after_a_motion_ended_during_its_planning_is_ready_at_once(setup):
    """A slow attempt (a mesh cell's Rework) outlasts the left arm's motion it was refused for: what it waits to see
    change is the cell as the attempt found it, so the goal is ready at once, not discarded as nothing will move."""
    cell, cmd, outcomes = setup
    cmd.make_way = False

    def plan_while_the_left_motion_ends(arm, start, target, committed, now=None, min_estimate=0.0,
                                        earliest_start=None):
        cmd._arm_version["left_arm"] += 1  # the motion the attempt planned around ended meanwhile
        return PlanResult(None, 0.0, "rework failed: no path (test)", 1, cmd.planner.budget, 0.01,
                          error="rework_failed")
    cmd.planner.plan = plan_while_the_left_motion_ends
    goal = cmd.submit(cell.fk("right_arm", [0.8, -1.2, 1.0, -0.8, 1.2, 0.0]), "right_arm", 3)
    assert cmd.queue.remove(goal)
    cmd.dispatch(goal, "right_arm")
    assert cmd._ready(goal, "right_arm") and not outcomes and goal in cmd.queue.snapshot()


def test_clear_empties_the_queue(setup):
    cell, cmd, outcomes = setup
    for _ in range(3):
        cmd.submit(reachable(cell, "left_arm", [0.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "left_arm", 1)
    cmd.clear()
    assert [g.outcome for g in outcomes] == ["cleared"] * 3
    assert len(cmd.queue) == 0


# No IK solution of this right-arm configuration's tool pose is free of the left arm at home, nor at L_FRONT.
RIGHT_INTO_LEFT_BOTH = np.array([-0.12085348606679602, -2.5554210466071097, 0.29372262675324423, 2.6479068374926396,
                                 0.39535099354976255, 1.5325330310960839])
# No IK solution of this right-arm configuration's tool pose is free of the left arm at home.
RIGHT_INTO_LEFT_HOME = np.array([2.3319360529022024, -1.411364414375902, 0.3883619165708305, -0.6304785570600169,
                                 0.7094312605625182, -1.9060718714386216])


def test_idle_arm_in_the_way_makes_way(setup):
    cell, cmd, outcomes = setup
    left = cmd.groups["left_arm"]
    full = cell.home.copy()
    full[cell.arm_slice("left_arm")] = L_FRONT
    assert cell.check(full)
    left.q = L_FRONT.copy()  # parked in front, idle, nothing queued for it
    cmd.queue.default_retries = 5  # one attempt is refused; the next may need a rework around the arm going home
    goal = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 0)
    cmd.start()
    assert wait_for(outcomes, 1)
    assert goal.outcome == "reached", goal.reason
    home = cell.home[cell.arm_slice("left_arm")]
    assert [np.abs(t.positions[-1] - home).max() < 1e-6 for t in left.executed] == [True]


def test_a_goal_nothing_will_unblock_is_discarded_without_spending_its_retries(setup):
    cell, cmd, outcomes = setup
    goal = cmd.submit(cell.fk("right_arm", RIGHT_INTO_LEFT_HOME), "right_arm", 0)
    cmd.start()
    assert wait_for(outcomes, 1)
    # The left arm is home already and idle with nothing to do, so it does not make way and nothing will move it:
    # retrying against an unchanged cell would give the same answer, so the goal ends after one attempt.
    refused = [e for e in cmd.events if e.event == "refused"]
    assert goal.outcome == "discarded" and "will rest" in goal.reason and "nothing in the cell" in goal.reason
    assert len(refused) == 1 and refused[0].reason_code == "goal_blocked" and not cmd.groups["left_arm"].executed
    assert not [e for e in cmd.events if e.event == "make_way"]


def test_an_arm_that_made_way_waits_at_home_until_the_goal_it_made_way_for_is_taken(setup):
    cell, cmd, outcomes = setup
    blocked = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 0)
    cmd.submit(cell.fk("left_arm", L_FRONT), "left_arm", 0)  # would take the left arm back into its way
    cmd._homing["left_arm"] = blocked  # the left arm went home to make way for it, and is there now
    cmd._motion_reached("left_arm", None)
    assert "left_arm" not in cmd.free_arms() and cmd.select("left_arm") is None
    assert cmd.select("right_arm") is blocked  # taken: the left arm is free again
    assert "left_arm" in cmd.free_arms()
    # Waiting is bounded: a goal nobody takes holds the arm no longer than MAKE_WAY_HOLD.
    cmd.queue.put(blocked)
    cmd.current["right_arm"] = None
    cmd._homing["left_arm"] = blocked
    cmd._motion_reached("left_arm", None)
    cmd._held["left_arm"] = (blocked, cmd.clock() - 1e-3)
    assert "left_arm" in cmd.free_arms()


def test_make_way_only_when_it_frees_the_goal(setup):
    cell, cmd, outcomes = setup
    left = cmd.groups["left_arm"]
    left.q = L_FRONT.copy()  # parked in front, idle; the goal collides with the left arm at home too
    goal = cmd.submit(cell.fk("right_arm", RIGHT_INTO_LEFT_BOTH), "right_arm", 0)
    cmd.start()
    assert wait_for(outcomes, 1)
    assert goal.outcome == "discarded", goal.reason
    assert not left.executed and not [e for e in cmd.events if e.event == "make_way"]


def test_an_arm_in_the_way_makes_way_when_with_it_home_another_ik_solution_of_the_goal_is_free(setup):
    # Seen in an e2e run: the right arm's goal, from where it was, went to an IK solution that collides with the
    # left arm where it rested idle and at home too. Only another solution is free with the left arm home; the
    # left arm was not asked to make way, and the goal was discarded ("nothing in the cell will change that").
    cell, cmd, outcomes = setup
    right_at = np.array([-2.862577245491983, -2.0834624378905313, 1.985812222224499, -1.2194416119561822,
                         2.998020141180595, 0.8139155728466005])
    left_at = np.array([-0.47169095543507333, -1.9581501481356027, 2.673083312551438, 2.0878351316904347,
                        -2.4673233036763955, 0.037587818936142284])
    free_with_left_home = np.array([2.5576173690120356, -0.838318040317797, 0.49631784074592844, 3.0665264722239867,
                                    0.16922888263105929, 3.046947715277486])
    pose = cell.fk("right_arm", free_with_left_home)
    cmd.groups["right_arm"].q, cmd.groups["left_arm"].q = right_at.copy(), left_at.copy()

    def free(left, q):
        full = cell.home.copy()
        full[cell.arm_slice("left_arm")], full[cell.arm_slice("right_arm")] = left, q
        return cell.check(full)
    solutions = cell.ik("right_arm", pose, seed=right_at)
    assert not any(free(left_at, q) for q in solutions)  # blocked where the left arm is
    assert [free(arm_home(cell, "left_arm"), q) for q in solutions].count(True) == 1  # one free with it home
    assert not free(arm_home(cell, "left_arm"), cell.naive_plan("right_arm", right_at, pose).goal)
    cmd.queue.default_retries = 5  # one attempt is refused; the next may need a rework around the arm going home
    goal = cmd.submit(pose, "right_arm", 0)
    cmd.start()
    assert wait_for(outcomes, 1)
    assert goal.outcome == "reached", goal.reason
    assert [e for e in cmd.events if e.event == "make_way" and e.arm == "left_arm"]


def test_an_arm_that_goes_idle_as_a_goal_it_blocks_is_refused_makes_way_once_it_is_idle(setup, monkeypatch):
    """The refused attempt looks once at which arms are idle, for making way and for what to wait for. The left arm,
    parked where the goal goes, is made to turn idle just after that look (its motion ending then): the goal waits
    for it, is tried again, and the left arm makes way. (With a second look, it was neither asked nor waited for,
    and the goal was discarded once the cell was quiet: a rare failure of the test above, timed by real motions.)"""
    cell, cmd, outcomes = setup
    cmd.groups["left_arm"].q = L_FRONT.copy()
    cmd.queue.default_retries = 3  # refused while the left arm is busy, then as it is asked to make way
    real_idle, looks = cmd._idle, []

    def idle(arm):
        if arm == "left_arm" and not looks and cmd.current["right_arm"] is not None:
            looks.append(arm)
            return False  # busy at the first look of the right arm's first attempt
        return real_idle(arm)
    monkeypatch.setattr(cmd, "_idle", idle)
    goal = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 0)
    cmd.start()
    assert wait_for(outcomes, 1)
    story = " | ".join(f"{e.event} {e.arm} {e.reason_code}" for e in cmd.events)
    assert looks and goal.outcome == "reached", f"{goal.reason}; {story}"
    assert [e for e in cmd.events if e.event == "make_way" and e.arm == "left_arm"], story


def test_a_refused_goal_is_tried_again_when_the_blocking_arm_moves(setup):
    cell, cmd, outcomes = setup
    left = cmd.groups["left_arm"]
    left.q = L_FRONT.copy()
    cmd.make_way = False  # the left arm stays in the way until a goal of its own moves it
    blocked = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 1)
    assert cmd.select("right_arm") is blocked
    cmd.dispatch(blocked, "right_arm")
    cmd.current["right_arm"] = None
    assert blocked.outcome == "" and blocked.retries == 1 and "right_arm" in blocked.waiting_for  # one retry spent
    mover = cmd.submit(reachable(cell, "left_arm", [2.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "left_arm", 0)
    # Nothing about the left arm has changed yet: the blocked goal is not tried again, the left arm's goal goes.
    assert cmd.select("right_arm") is None
    cmd.start()
    assert wait_for(outcomes, 2)
    assert mover.outcome == "reached" and blocked.outcome == "reached", blocked.reason
    assert len([e for e in cmd.events if e.event == "refused"]) == 1


def test_an_any_arm_goal_refused_because_a_busy_arm_was_in_its_way_spends_no_retry(setup):
    """An any-arm goal refused because another arm was in its way — where it will rest (goal_blocked), its motion
    (rest_blocked, start_blocked) or a Rework around it (rework_failed) — while an arm still at work may take it
    itself: it keeps its retries and waits for a change (row30 discarded such fruit, reachable, after five
    refusals in 3 s). Refused for another reason, while that arm is unavailable or idle, or assigned to the refused
    arm, it spends one (two_arms.test 7b: an assigned goal blocked again and again loses priority)."""
    cell, cmd, outcomes = setup
    cmd.make_way = False
    refusal = PlanResult(None, 0.0, "the goal configuration collides with where left_arm will rest", 0, 0.1, 0.01,
                         error="goal_blocked", blockers=("left_arm",))
    shared = cmd.submit(front_centre(), "", 1)
    assigned = cmd.submit(front_centre(), "right_arm", 1)
    before = 5
    for goal in (shared, assigned):
        cmd.queue.remove(goal)
        goal.arm = "right_arm"  # as dispatch sets it
        goal.retries = before
    cmd.current["left_arm"] = object()  # the left arm is planning its next motion: busy
    cmd._retry(shared, "goal_blocked", refusal.reason, result=refusal)
    assert shared.retries == before and shared in cmd.queue.snapshot()
    assert "left_arm" in shared.waiting_for["right_arm"]["busy"]  # it waits for the left arm to be idle
    cmd.queue.remove(shared)
    cmd._retry(assigned, "goal_blocked", refusal.reason, result=refusal)
    assert assigned.retries == before - 1
    for code in ("rest_blocked", "rework_failed", "start_blocked"):
        cmd._retry(shared, code, f"refused: {code}")
        assert shared.retries == before and shared in cmd.queue.snapshot(), code
        assert "right_arm" in shared.waiting_for  # it waits for a change
        cmd.queue.remove(shared)
    cmd._retry(shared, "overrun", "planning took longer than estimated")  # not the other arm's doing
    assert shared.retries == before - 1
    cmd.queue.remove(shared)
    cmd.groups["left_arm"].on_server(False)  # busy, but gone: it may never come back to change anything
    cmd._retry(shared, "rest_blocked", "refused: rest_blocked")
    assert shared.retries == before - 2
    cmd.queue.remove(shared)
    cmd.groups["left_arm"].on_server(True)
    cmd.current["left_arm"] = None  # idle now
    cmd._retry(shared, "goal_blocked", refusal.reason, result=refusal)
    assert shared.retries == before - 3 and shared in cmd.queue.snapshot()
    cmd.queue.remove(shared)
    cmd._retry(shared, "rest_blocked", "refused: rest_blocked")
    assert shared.retries == before - 4 and shared in cmd.queue.snapshot()


def test_selection_follows_priority_not_chance(setup):
    cell, cmd, outcomes = setup
    # Two any-arm goals: the higher one is taken first, by the arm that reaches it soonest; never a lower goal
    # by an arm that could have taken the higher one.
    low = cmd.submit(reachable(cell, "left_arm", [2.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "", 0)
    right_of_centre = front_centre()
    right_of_centre[0, 3] = 0.3  # both arms reach it, the right arm sooner (1.32 s from home, the left 1.43 s)
    high = cmd.submit(right_of_centre, "", 5)
    assert all(cell.ik(arm, right_of_centre) for arm in cell.arms)
    first = cmd.select("left_arm")
    assert first is low  # the high goal lies on the right arm's side: the right arm reaches it sooner
    assert cmd.select("right_arm") is high
    cmd.current = dict.fromkeys(cmd.groups)
    cmd.queue.put(low), cmd.queue.put(high)
    cmd.current["right_arm"] = object()  # the right arm is planning: the high goal waits for it, the low goes
    assert cmd.select("left_arm") is low and cmd.select("right_arm") is None
    cmd.queue.put(low)
    cmd.current["left_arm"] = None
    cmd.groups["right_arm"].on_server(False)  # the right arm is gone: the high goal goes to the left arm
    assert cmd.select("left_arm") is high


def test_an_arm_never_takes_a_goal_out_of_its_reach(setup):
    """A goal only the right arm has an IK solution for waits for it while it is busy: the left arm takes a lower
    goal meanwhile (not an inversion: it could not take the higher one) and spends no planning attempt on it."""
    cell, cmd, outcomes = setup
    right_only = cmd.submit(reachable(cell, "right_arm", [0.8, -1.2, 1.0, -0.8, 1.2, 0.0]), "", 5)
    low = cmd.submit(reachable(cell, "left_arm", [2.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "", 0)
    assert not cell.ik("left_arm", right_only.pose)
    cmd.current["right_arm"] = object()  # the right arm is planning
    assert cmd.select("left_arm") is low
    assert cmd.queue.snapshot() == [right_only] and not right_only.unfit


def test_a_shared_goal_goes_to_the_arm_the_others_cannot_relieve(setup):
    cell, cmd, outcomes = setup
    # Goals out of the left arm's reach (its base is 0.5 m to the left): only the right arm can take them.
    rng = np.random.default_rng(3)
    right_only = []
    while len(right_only) < 3:
        pose = reachable(cell, "right_arm", rng.uniform(-np.pi, np.pi, 6))
        if pose[2, 3] > 0.1 and not cell.ik("left_arm", pose):
            right_only.append(pose)
    shared = front_centre()
    shared[0, 3] = 0.25  # above the right arm's base: it gets there 65 ms sooner than the left arm
    goal = cmd.submit(shared, "", 5)
    others = [cmd.submit(pose, "", 1) for pose in right_only]
    assert cmd.finish_time("right_arm", goal) + 0.03 < cmd.finish_time("left_arm", goal)
    backlog = cmd.backlogs(cmd.queue.snapshot())
    assert backlog["left_arm"] == 0.0 and backlog["right_arm"] > 1.0, backlog
    # The right arm has seconds of work nobody else can do: the shared goal, first in the queue, goes left, and
    # the right arm starts on its own (the one of them it reaches soonest: they have equal priorities).
    soonest = min(others, key=lambda g: cmd.finish_time("right_arm", g))
    assert cmd.select("right_arm") is soonest
    assert cmd.select("left_arm") is goal


def test_among_equal_priorities_each_arm_starts_where_the_other_cannot_work(setup):
    cell, cmd, outcomes = setup
    # A row sent from left to right, every fruit for any arm: first fruit only the left arm reaches, then shared
    # ones, then fruit only the right arm reaches. In queue order the right arm would take the second fruit, out
    # of its reach; it starts on its own end instead, and the left arm on its own.
    rng = np.random.default_rng(5)
    only = {"left_arm": [], "right_arm": []}
    while min(len(v) for v in only.values()) < 3:
        arm = "left_arm" if len(only["left_arm"]) < 3 else "right_arm"
        other = "right_arm" if arm == "left_arm" else "left_arm"
        pose = reachable(cell, arm, rng.uniform(-np.pi, np.pi, 6))
        if pose[2, 3] > 0.1 and not cell.ik(other, pose):
            only[arm].append(pose)
    left = [cmd.submit(p, "", 0) for p in only["left_arm"]]
    shared = [cmd.submit(front_centre(), "", 0)]
    right = [cmd.submit(p, "", 0) for p in only["right_arm"]]
    assert cmd.select("right_arm") in right
    assert cmd.select("left_arm") in left
    # Higher priorities still come first: a shared goal above them all goes before any of the row.
    urgent = cmd.submit(front_centre(), "", 3)
    cmd.current = dict.fromkeys(cmd.groups)
    assert urgent in (cmd.select("right_arm"), cmd.select("left_arm"))
    assert len(cmd.queue.snapshot()) == len(left) + len(shared) + len(right) - 3


def test_every_event_of_a_goal_in_order(setup):
    cell, cmd, outcomes = setup
    cmd.start()
    goal = cmd.submit(reachable(cell, "left_arm", [2.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "left_arm", 1)
    assert wait_for(outcomes, 1)
    kinds = [e.event for e in cmd.events if e.goal_id == goal.id]
    assert kinds == ["received", "queued", "planned", "committed", "reached"], kinds  # instant: no "started"
    committed = next(e for e in cmd.events if e.event == "committed")
    assert committed.trajectory is not None and committed.start_time == committed.trajectory.start_time
    assert committed.attempt == 1 and committed.arm == "left_arm" and committed.planning_time > 0


def test_no_commit_against_an_arm_whose_timing_is_uncertain(setup):
    cell, cmd, outcomes = setup
    cmd.groups["left_arm"].position_known = lambda: False  # e.g. it fell behind its plan
    goal = cmd.submit(cell.fk("right_arm", [0.8, -1.2, 1.0, -0.8, 1.2, 0.0]), "right_arm", 0)
    # The right arm's worker waits while the left arm's position is unknown; a plan made just before is refused.
    trajectory, _, failure, error = cmd._plan_and_commit("right_arm", goal.pose)
    assert trajectory is None and error == "commit_conflict" and "left_arm fell behind its plan" in failure
    assert cmd.groups["right_arm"].queued() == 0


class RealTimeGroup(FakeGroup):
    """Executes in real time: execute() returns when the trajectory has ended."""

    def execute(self, trajectory, on_sent=None):
        if on_sent is not None:
            on_sent()
        time.sleep(max(trajectory.end_time - self.clock(), 0.0))
        self.q = trajectory.positions[-1].copy()
        self.executed.append(trajectory)
        return True, ""


def two_left_goals(group_class):
    """A commander over `group_class` arms runs two left-arm goals, one after the other, to their end:
    (commander, groups, events, first goal, second goal)."""
    cell = Cell.load()
    clock = time.monotonic
    events = []
    groups = [group_class(cell, a, clock) for a in cell.arms]
    cmd = Commander(cell, groups, "birrt", GoalQueue(retries=2), clock, on_event=events.append)
    first = cmd.submit(reachable(cell, "left_arm", [2.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "left_arm", 1)
    second = cmd.submit(reachable(cell, "left_arm", [1.5, -0.9, 1.4, -1.2, 1.0, 0.0]), "left_arm", 1)
    cmd.start()
    try:
        assert wait_until(lambda: second.outcome and first.outcome, 20.0)
    finally:
        cmd.stop()
    assert first.outcome == second.outcome == "reached"
    return cmd, groups, events, first, second


def test_an_arm_plans_its_next_goal_while_it_moves():
    cmd, _, events, first, second = two_left_goals(RealTimeGroup)
    order = [(e.event, e.goal_id) for e in events if e.event in ("committed", "reached")]
    # The second goal is committed while the first still runs, to start where and when the first ends.
    assert order.index(("committed", second.id)) < order.index(("reached", first.id)), order
    c1, c2 = (next(e for e in events if e.event == "committed" and e.goal_id == g.id) for g in (first, second))
    assert c2.start_time == pytest.approx(c1.end_time + cmd.pipeline_gap(), abs=1e-6)
    np.testing.assert_allclose(c2.trajectory.positions[0], c1.trajectory.positions[-1], atol=1e-12)


class LateResultGroup(RealTimeGroup):
    """Its controller reports the end of a motion 0.3 s late (as a loaded machine or a slow link would)."""

    def execute(self, trajectory, on_sent=None):
        ok, reason = super().execute(trajectory, on_sent)
        time.sleep(0.3)
        return ok, reason


def test_a_motion_whose_predecessor_ended_late_starts_later_and_says_so():
    cmd, groups, events, first, second = two_left_goals(LateResultGroup)
    of = {kind: [e for e in events if e.event == kind and e.goal_id == second.id]
          for kind in ("committed", "late", "started")}
    committed, = of["committed"]
    late, = [e for e in of["late"] if e.reason_code == "start_postponed"]
    # The first motion's result came 0.3 s after its end, so the second (committed to start a measured gap after
    # that end) could not have reached the controller in time: it starts later, and the events say when.
    assert late.start_time > committed.start_time + 0.2, (late.start_time, committed.start_time)
    assert late.end_time - late.start_time == pytest.approx(committed.end_time - committed.start_time, abs=1e-9)
    # The committed event's trajectory is what was announced, not changed behind the subscriber's back.
    assert committed.trajectory.start_time == committed.start_time
    executed = next(g for g in groups if g.name == "left_arm").executed[-1]
    assert executed.start_time == late.start_time
    started, = of["started"]
    assert started.stamp == started.start_time == late.start_time


class StartCheckingGroup(RealTimeGroup):
    """Really at `true_q`, heard only through the joint states the test feeds it (fresh for 1 s); its controller,
    like the simulated one, rejects a trajectory that does not start there."""

    def __init__(self, cell, name, clock):
        super().__init__(cell, name, clock)
        self.state_timeout = 1.0
        self.true_q = self.q.copy()

    def execute(self, trajectory, on_sent=None):
        if np.abs(trajectory.positions[0] - self.true_q).max() > 1e-3:
            if on_sent is not None:
                on_sent()
            self.executed.append(trajectory)
            return False, "error -2: the trajectory does not start where the arm is"
        ok, reason = super().execute(trajectory, on_sent)
        self.true_q = trajectory.positions[-1].copy()
        return ok, reason


def test_a_replay_of_held_back_joint_states_spends_no_retry():
    """A link that returns delivers the joint states it held back first (TCP replays them; rospy keeps the newest
    queue_size of each read): an arm is not available again, and nothing is planned from where it was, until its
    joint states are current (else each plan from that past is refused, and its retries run out: a reachable goal
    discarded, as seen once in test_multi_host)."""
    cell = Cell.load()
    clock = time.monotonic
    left, right = (StartCheckingGroup(cell, a, clock) for a in ("left_arm", "right_arm"))
    cmd = Commander(cell, [left, right], "birrt", GoalQueue(retries=5), clock)
    # The link dropped as the left arm left home for SYNC_LEFT: the commander heard nothing since, the arm went on.
    dropped = clock()
    left.true_q = SYNC_LEFT.copy()
    while clock() - dropped < 1.2:  # the right arm's controller is heard all along
        right.on_joint_state(right.true_q, clock())
        time.sleep(0.01)
    goal = cmd.submit(cell.fk("left_arm", SYNC_LEFT), "left_arm")
    goal.retries -= 1  # its motion failed once already (controller lost)
    cmd.start()
    try:
        time.sleep(0.1)
        # The link is back: first what it held back (the arm moving, 3 s ago), fast, then the present.
        for k in range(120):
            s = min(k / 100, 1.0)
            left.on_joint_state(HOME + s * (SYNC_LEFT - HOME), clock() - 3.0 + 0.008 * k)
            right.on_joint_state(right.true_q, clock())
            time.sleep(0.0005)
        deadline = clock() + 10.0
        while not goal.outcome and clock() < deadline:
            left.on_joint_state(left.true_q, clock())
            right.on_joint_state(right.true_q, clock())
            time.sleep(0.008)
    finally:
        cmd.stop()
    assert goal.outcome == "reached", (goal.outcome, goal.reason, goal.attempts)
    assert goal.attempts == 1, f"{goal.attempts} attempts: planned from the past before the present came"
    assert all(np.abs(t.positions[0] - SYNC_LEFT).max() < 1e-3 for t in left.executed), "planned from a replayed state"


class RejectingGroup(RealTimeGroup):
    """Its controller rejects the arm's first motion once another arm has committed one (the arm stays where it
    is); every motion can be stopped, and the arm then stays where it is too."""

    def __init__(self, cell, name, clock, others=None):
        super().__init__(cell, name, clock)
        self.others, self.rejected, self.stops = others, False, []
        self.sent = threading.Event()  # set once the commander has handed the arm's first motion to its controller

    def stop(self, reason, stopping=None):
        self.stops.append(reason)
        super().stop(reason, stopping)

    def execute(self, trajectory, on_sent=None):
        self.sent.set()
        if self.others is not None and not self.rejected:
            if on_sent is not None:
                on_sent()
            assert wait_until(lambda: self.others().queued() > 0, 10.0)
            self.rejected = True
            return False, "error -1: the controller rejected the goal"
        if on_sent is not None:
            on_sent()
        while self.clock() < trajectory.end_time and not self.stop_reason():
            time.sleep(0.005)
        if self.stop_reason():
            self.q = trajectory.sample(self.clock())
            return False, f"stopped: {self.stop_reason()}"
        self.q = trajectory.positions[-1].copy()
        self.executed.append(trajectory)
        return True, ""


def stop_before_reaching(cell, events, right, left_at):
    """The oracle of the two tests below: the right arm's committed motion (goal `right`), sampled densely, meets
    the left arm held at `left_at`, and the right arm was stopped (halted_arm) before it got there. The `stopped`
    event."""
    committed = next(e for e in events if e.event == "committed" and e.goal_id == right.id).trajectory
    full = cell.home.copy()
    full[cell.arm_slice("left_arm")] = left_at
    hits = []
    for t in np.arange(committed.start_time, committed.end_time + 1e-9, 0.01):
        full[cell.arm_slice("right_arm")] = committed.sample(t)
        hits.append(not cell.check(full))
    assert any(hits)
    stopped = next(e for e in events if e.event == "stopped")
    assert stopped.arm == "right_arm" and stopped.reason_code == "halted_arm" and stopped.goal_id == right.id
    reached_at = committed.start_time + hits.index(True) * 0.01
    assert stopped.stamp < reached_at, (stopped.stamp, reached_at)
    return stopped


def test_an_arm_whose_motion_failed_stops_the_arm_that_planned_on_it(cell):
    # The left arm leaves L_FRONT for home; the right arm is planned to where the left arm was, after it has left.
    # The left arm's controller rejects its goal, so it stays at L_FRONT: the right arm must not go on.
    clock = time.monotonic
    events = []
    groups = {}
    groups["right_arm"] = RejectingGroup(cell, "right_arm", clock)
    groups["left_arm"] = RejectingGroup(cell, "left_arm", clock, others=lambda: groups["right_arm"])
    groups["left_arm"].q = L_FRONT.copy()
    cmd = Commander(cell, [groups[a] for a in cell.arms], "birrt", GoalQueue(retries=3), clock,
                    on_event=events.append)
    cmd.make_way = False
    left = cmd.submit(cell.fk("left_arm", cell.home[cell.arm_slice("left_arm")]), "left_arm", 1)
    cmd.start()
    try:
        # The right goal comes once the left motion is with its controller: before that, on a slow machine, the left
        # motion could start late and conflict with the right one (not sent: commit_conflict), another stop.
        assert wait_until(groups["left_arm"].sent.is_set, 10.0)
        right = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 0)
        assert wait_until(lambda: any(e.event == "stopped" for e in events), 15.0), \
            " | ".join(f"{e.event} {e.goal_id} {e.arm} {e.reason}" for e in events)
    finally:
        cmd.stop()
    stop_before_reaching(cell, events, right, L_FRONT)
    assert groups["right_arm"].stops and "left_arm's motion failed" in groups["right_arm"].stops[0]
    failed = next(e for e in events if e.event == "failed" and e.goal_id == left.id)
    assert failed.reason_code == "execution_failed"


class FirstResultLateGroup(RejectingGroup):
    """Its controller reports the end of the arm's first motion `late` seconds after it (the arm stands at its end
    meanwhile); every motion can be stopped, as a RejectingGroup's."""

    def __init__(self, cell, name, clock, late):
        super().__init__(cell, name, clock)
        self.late = late

    def execute(self, trajectory, on_sent=None):
        result = super().execute(trajectory, on_sent)
        if self.late:
            time.sleep(self.late)
            self.late = 0.0
        return result


def test_an_arm_whose_next_motion_cannot_start_in_time_stops_the_arm_that_planned_on_it(cell):
    # The left arm, at L_FRONT, turns its wrist, then leaves for home; the right arm is planned to where the left arm
    # was, after it has left. The wrist turn's result comes 2 s late, so the motion home cannot reach the controller
    # before its start: the left arm stays where it is, and the right arm must not go on — stopped before it reaches
    # the left arm, not once the late result has come.
    clock = time.monotonic
    events = []
    groups = {a: FirstResultLateGroup(cell, a, clock, 2.0 if a == "left_arm" else 0.0) for a in cell.arms}
    groups["left_arm"].q = L_FRONT.copy()
    turned = L_FRONT + [0, 0, 0, 0, 0, 0.4]
    cmd = Commander(cell, [groups[a] for a in cell.arms], "birrt", GoalQueue(retries=3), clock,
                    on_event=events.append)
    cmd.make_way = False
    turn = cmd.submit(cell.fk("left_arm", turned), "left_arm", 2)
    home = cmd.submit(cell.fk("left_arm", arm_home(cell, "left_arm")), "left_arm", 1)
    cmd.start()
    try:
        assert wait_until(lambda: any(e.event == "committed" and e.goal_id == home.id for e in events), 10.0)
        right = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 0)
        assert wait_until(lambda: any(e.event == "stopped" for e in events), 15.0), \
            " | ".join(f"{e.event} {e.goal_id} {e.arm} {e.reason}" for e in events)
        assert wait_until(lambda: any(e.event == "reached" and e.goal_id == turn.id for e in events), 5.0)
    finally:
        cmd.stop()
    stop_before_reaching(cell, events, right, turned)
    assert groups["right_arm"].stops and "left_arm's controller has not reported" in groups["right_arm"].stops[0]
    # The motion home was not sent on time: once the result came it started later (checked again) or failed.
    assert any(e.goal_id == home.id and (e.event == "failed" or e.reason_code == "start_postponed") for e in events)
    planned = next(e for e in events if e.event == "committed" and e.goal_id == home.id).start_time
    assert all(t.start_time > planned for t in groups["left_arm"].executed if np.allclose(t.positions[0], turned))


def test_a_shared_goal_refused_for_where_an_arm_rests_goes_to_that_arm(setup):
    # The left arm rests at L_FRONT; a goal for either arm there is refused to the right arm (its goal
    # configuration meets the left arm where it rests). Until that rest changes the right arm does not try again,
    # but the left arm may take it at once — and does, rather than the goal waiting or being discarded.
    cell, cmd, outcomes = setup
    cmd.make_way = False
    cmd.groups["left_arm"].q = L_FRONT.copy()
    goal = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "", 1)
    assert cmd._fastest_move("left_arm", L_FRONT, goal.pose) < float("inf")  # the left arm can reach it
    assert cmd.queue.remove(goal)  # taken by the right arm, as select would give it
    cmd.dispatch(goal, "right_arm")
    cmd.current["right_arm"] = None
    refused, = [e for e in cmd.events if e.event == "refused"]
    assert refused.reason_code == "goal_blocked" and refused.arm == "right_arm"
    assert cmd.select("right_arm") is None
    assert cmd.select("left_arm") is goal
    cmd.current["left_arm"] = None
    cmd.queue.put(goal)
    cmd.start()
    assert wait_for(outcomes, 1)
    assert goal.outcome == "reached" and goal.arm == "left_arm", goal.reason


def test_a_goal_blocked_by_where_a_busy_arm_will_rest_is_tried_again_when_it_is_idle_and_it_makes_way(cell):
    # The left arm is on its way to L_FRONT when a right-arm goal into L_FRONT arrives: refused (the left arm will
    # rest there), it waits. Once the left arm is idle it is tried again, and the left arm makes way (goes home) --
    # nothing moved the left arm's rest, but an idle arm may move out of the way, a busy one could not.
    clock = time.monotonic
    events = []
    groups = [RealTimeGroup(cell, a, clock) for a in cell.arms]
    cmd = Commander(cell, groups, "birrt", GoalQueue(retries=5), clock, on_event=events.append)
    left = cmd.submit(cell.fk("left_arm", L_FRONT), "left_arm", 1)
    cmd.start()
    try:
        assert wait_until(lambda: any(e.event == "committed" and e.goal_id == left.id for e in events), 10.0)
        right = cmd.submit(cell.fk("right_arm", R_INTO_L_FRONT), "right_arm", 0)
        assert wait_until(lambda: right.outcome, 30.0), " | ".join(f"{e.event} {e.goal_id} {e.arm} {e.reason}"
                                                                   for e in events)
    finally:
        cmd.stop()
    story = " | ".join(f"{e.event} {e.goal_id} {e.arm} {e.reason_code} {e.reason}" for e in events)
    assert left.outcome == "reached" and right.outcome == "reached", f"{right.reason}; events: {story}"
    refused = [e for e in events if e.event == "refused" and e.goal_id == right.id]
    assert refused and refused[0].reason_code == "goal_blocked", story
    assert [e for e in events if e.event == "make_way" and e.arm == "left_arm"], story


# A south-west goal pose (four_arms.yaml) whose tool (the same in every IK solution) the south-east arm parked at
# BLOCKER_SE touches, and so does the north-west arm parked at BLOCKER_NW: each alone is in the way of every solution,
# both at home free it, and each goes home straight past the other (found by a seeded search over random states; the
# commander's own checks judge it here).
SW_GOAL = np.array([-0.3265565372961264, -2.727943359426806, 2.328233618555858, 0.1334033972754951,
                    -0.37026910492406767, -2.187571209944545])
BLOCKER_SE = np.array([2.436061722818259, -0.747183534414328, 1.159556025249926, -1.0818712526528689,
                       -0.27001273818086613, -1.514806522462])
BLOCKER_NW = np.array([1.2778222464593227, -0.5517852594828714, 0.3651013382895898, -1.665981042771423,
                       -0.5847675635508582, -0.11931158933707575])


def test_several_idle_arms_in_the_way_make_way_together():
    cell = Cell.load(os.path.join(cell_config.PACKAGE_DIR, "config", "four_arms.yaml"))
    clock = time.monotonic
    groups = {a: FakeGroup(cell, a, clock) for a in cell.arms}
    groups["south_east_arm"].q = BLOCKER_SE.copy()
    groups["north_west_arm"].q = BLOCKER_NW.copy()
    events, outcomes = [], []

    def on_event(event):
        events.append(event)
        if event.final and event.goal is not None:
            outcomes.append(event.goal)
    cmd = Commander(cell, list(groups.values()), "birrt", GoalQueue(retries=5), clock, on_event=on_event)
    # The oracle of "each alone is in the way": with one of them parked (the other at home), every IK solution of
    # the pose is invalid; with both at home, the one the naive plan takes is valid.
    pose = cell.fk("south_west_arm", SW_GOAL)
    solutions = cell.ik("south_west_arm", pose)
    assert len(solutions) >= 4
    full = cell.home.copy()
    full[cell.arm_slice("south_west_arm")] = SW_GOAL
    assert cell.check(full)
    for parked in ("south_east_arm", "north_west_arm"):
        for q in solutions:
            blocked = cell.home.copy()
            blocked[cell.arm_slice("south_west_arm")] = q
            blocked[cell.arm_slice(parked)] = groups[parked].q
            assert not cell.check(blocked), f"{parked} alone is not in the way of {np.round(q, 3).tolist()}"
    goal = cmd.submit(pose, "south_west_arm", 0)
    cmd.start()
    try:
        assert wait_for(outcomes, 1, 60.0)
    finally:
        cmd.stop()
    assert goal.outcome == "reached", goal.reason
    asked = {e.arm for e in events if e.event == "make_way" and e.goal_id == goal.id}
    assert asked == {"south_east_arm", "north_west_arm"}, [(e.event, e.arm, e.reason) for e in events]
    for arm in asked:  # both went home, and only they moved for it
        np.testing.assert_allclose(groups[arm].q, arm_home(cell, arm), atol=1e-6)
    assert not groups["north_east_arm"].executed
