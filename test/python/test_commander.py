"""Dispatch with simulated GroupCommanders (no ROS): every goal ends in exactly one outcome (reached, or rejected
with each arm's reason), clear_queue, an idle arm in the way making way, a refused goal waiting for a change
before it is retried, and no commit against an arm whose timing is uncertain. Priority order is not tested here."""

import threading
import time

import numpy as np
import pytest

from multi_arm_planner import Cell
from multi_arm_planner.commander import Commander
from multi_arm_planner.goal_queue import GoalQueue


class FakeGroup:
    """Executes instantly in simulated time: the arm ends where its trajectory ends."""

    def __init__(self, cell, name, clock):
        self.name, self.cell, self.clock = name, cell, clock
        self.q = cell.home[cell.arm_slice(name)].copy()
        self.trajectory = None
        self.executed = []
        self._busy = threading.Event()

    def busy(self):
        return self._busy.is_set()

    def position_known(self):
        return True

    def measured(self):
        return self.q.copy(), self.clock()

    def executing_trajectory(self):
        return None  # executes instantly: never late

    def retime(self, trajectory):
        self.trajectory = trajectory

    def stop(self, reason):
        pass

    def joints(self):
        return self.q.copy()

    def motion(self):
        if self.trajectory is not None and self.trajectory.end_time > self.clock():
            return self.trajectory
        return self.q.copy()

    def commit(self, trajectory):
        self.trajectory = trajectory

    def execute(self, trajectory, on_sent=None):
        self._busy.set()
        if on_sent is not None:
            on_sent()
        time.sleep(0.01)
        self.q = trajectory.positions[-1].copy()
        self.executed.append(trajectory)
        self._busy.clear()
        return True, ""


@pytest.fixture
def setup():
    cell = Cell.load()
    clock = time.monotonic
    groups = [FakeGroup(cell, a, clock) for a in cell.arms]
    outcomes = []
    cmd = Commander(cell, groups, "birrt", GoalQueue(retries=2), clock, on_outcome=outcomes.append)
    yield cell, cmd, outcomes
    cmd.stop()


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


def test_clear_empties_the_queue(setup):
    cell, cmd, outcomes = setup
    for _ in range(3):
        cmd.submit(reachable(cell, "left_arm", [0.3, -1.2, 1.0, -0.8, 1.2, 0.0]), "left_arm", 1)
    cmd.clear()
    assert [g.outcome for g in outcomes] == ["cleared"] * 3
    assert len(cmd.queue) == 0


L_FRONT = np.array([1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998,
                    1.2, 0.0])
# The right arm's goal there collides with the left arm at L_FRONT, not at home.
R_INTO_L_FRONT = np.array([-0.6259, -2.8072, 0.1896, -1.1279, -1.7967, 1.0354])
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


def test_refused_goal_waits_for_a_change_before_its_next_attempt(setup):
    cell, cmd, outcomes = setup
    attempts = []
    cmd.on_refused = lambda arm, goal, reason: attempts.append((time.monotonic(), reason))
    goal = cmd.submit(cell.fk("right_arm", RIGHT_INTO_LEFT_HOME), "right_arm", 0)
    cmd.start()
    assert wait_for(outcomes, 1)
    # The left arm is home already, so it does not make way: the goal is refused until its retries run out.
    assert goal.outcome == "discarded" and "will rest" in goal.reason
    assert len(attempts) == 2 and not cmd.groups["left_arm"].executed
    from multi_arm_planner.commander import RETRY_PAUSE
    assert attempts[1][0] - attempts[0][0] >= RETRY_PAUSE


def test_no_commit_against_an_arm_whose_timing_is_uncertain(setup):
    cell, cmd, outcomes = setup
    cmd.groups["left_arm"].position_known = lambda: False  # e.g. it fell behind its plan
    goal = cmd.submit(cell.fk("right_arm", [0.8, -1.2, 1.0, -0.8, 1.2, 0.0]), "right_arm", 0)
    # The right arm's worker waits while the left arm's position is unknown; a plan made just before is refused.
    trajectory, _, failure, error = cmd._plan_and_commit("right_arm", goal.pose, time.monotonic())
    assert trajectory is None and error == "commit_conflict" and "left_arm fell behind its plan" in failure
    assert cmd.groups["right_arm"].trajectory is None
