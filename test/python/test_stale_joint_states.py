"""A link that returns delivers the joint states it held back first (TCP replays them; rospy keeps the newest
queue_size of each read): an arm is not available again, and nothing is planned from where it was, until its joint
states are current (else each plan from that past is refused, and its retries run out: a reachable goal
discarded, as seen once in test_multi_host)."""

import time

import numpy as np

from multi_arm_planner import Cell
from multi_arm_planner.arm_tracker import ArmTracker
from multi_arm_planner.commander import Commander
from multi_arm_planner.goal_queue import GoalQueue
from multi_arm_planner.test_suite import HOME, SYNC_LEFT


class Arm(ArmTracker):
    """Really at `true_q`; its controller, like the simulated one, rejects a trajectory that does not start there."""

    def __init__(self, cell, name, clock):
        super().__init__(name, cell.home[cell.arm_slice(name)], clock, state_timeout=1.0)
        self.true_q = cell.home[cell.arm_slice(name)].copy()
        self.on_server(True)
        self.on_joint_state(self.true_q, clock())
        self.sent = []

    def stop(self, reason, stopping=None):
        self.request_stop(reason, stopping)

    def execute(self, trajectory, on_sent=None):
        if on_sent is not None:
            on_sent()
        self.sent.append(trajectory)
        if np.abs(trajectory.positions[0] - self.true_q).max() > 1e-3:
            return False, "error -2: the trajectory does not start where the arm is"
        time.sleep(max(trajectory.end_time - self.clock(), 0.0))
        self.true_q = trajectory.positions[-1].copy()
        self.on_joint_state(self.true_q, self.clock())
        return True, ""


def test_a_replay_of_held_back_joint_states_spends_no_retry():
    cell = Cell.load()
    clock = time.monotonic
    left, right = (Arm(cell, a, clock) for a in ("left_arm", "right_arm"))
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
    assert all(np.abs(t.positions[0] - SYNC_LEFT).max() < 1e-3 for t in left.sent), "planned from a replayed state"
