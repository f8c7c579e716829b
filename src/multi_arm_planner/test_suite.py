"""The paper's interactive test suite (section IV): pre-selected poses for the running cell, from a single-arm move
to a collision during execution, plus random poses; `rosrun multi_arm_planner test_suite`.

The suite drives the cell only through its ROS interface (namespace /two_arms in the default cell), by the cell's
one client, `cell_client.CellClient`: goals go in through `dual_commander/submit_goal` (which answers each goal's
id); outcomes, committed plans and refused attempts come from the goal events (`dual_commander/events`), positions
from `joint_states`, and the independent verdict on collisions from `safety`.

The pre-selected poses are the default two-arm cell's (config/two_arms.yaml). In a cell of more arms they are used
for every pair of arms placed as the default cell's two (`arm_pairs`: e.g. both bases of config/four_arms.yaml), all
each pair's poses taken to its own base frame: the single-arm, synchronized and random tests with every pair at once,
the two conflict tests one pair after another (the other arms at home). The suite reads the running cell's configuration
(`<ns>/cell_config`), so `--ns /four_arms` runs it on that cell.

Layout: `TESTS` is the table of named tests; each is a function of a `RunningTest`, which sends goals through a
`CellClient`, records what happened to them and the test's checks. `run_selection` runs one test (after bringing
the arms home) or the complete suite (home, then every test followed by home); after every test the runner checks
that the safety monitor's collision counter did not rise. Only `CellClient` touches ROS (it imports rospy when
made), so the tables, the random pose generator, the menu and the reports load and run without a master.
"""

import argparse
import collections
import json
import math
import sys
import time

import numpy as np

from . import goal_events as ev
from .cell_client import CellClient
from .trajectory import Trajectory

HOME = np.array([0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0])  # every arm upright: the cell's home and start
GOAL_TIMEOUT = 30.0  # s a goal may take to reach its outcome
CELL_WAIT = 60.0  # s the suite waits for the cell to come up
POSITION_TOLERANCE = 1e-3  # m between a reached tool pose and its goal
ROTATION_TOLERANCE = 0.01  # rad
JOINT_TOLERANCE = 1e-3  # rad between a reached joint state and the expected one
STILL_TOLERANCE = 1e-4  # rad an arm that should not move may drift (noise only)
RANDOM_Z_MIN = 0.15  # m: random tool poses lower than this (near or under the ground) are discarded beforehand

# The pre-selected goals, as joint states sent as the tool poses of their forward kinematics. Each is the IK solution
# the commander's naive plan picks for its pose from home, and home's from it, so the arms really take these
# configurations and come back to the home joint state; test/ros/test_test_suite.py checks that, and why each does
# what its test says, offline.
SINGLE_RIGHT = np.array([0.8, -1.2, 1.5, -1.5, -1.2, 0.0])       # right arm to its front-right; the left stays home
SYNC_LEFT = np.array([1.5, -0.9, 1.4, -1.2, 1.0, 0.0])           # left arm reaches down to the front, the right to
SYNC_RIGHT = np.array([-1.5, -0.9, 1.4, -1.2, -1.0, 0.0])        # the back: ~1.3 s moves, far apart all the way
# One tool pose both arms can reach: between the bases, 0.4 m in front, 0.3 m high, pointing down.
MIDDLE = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.4], [0.0, 0.0, -1.0, 0.3], [0.0, 0.0, 0.0, 1.0]])
# The left arm sweeps out to its front-left (slowed to ~1.9 s by a 3 rad wrist turn) while the right reaches in
# front of the middle, through where the left's forearm passes: the right's straight move collides with the moving
# left arm only (neither with it at home nor parked at its goal), so its plan must be reworked.
CROSS_LEFT = np.array([1.9, -0.6, 0.5, -1.2, -1.57, 3.0])
CROSS_RIGHT = np.array([-0.83, -2.62, -0.79, 0.53, -0.99, 1.55])

# Rework is randomised and its deadline is the commander's estimate (as low as ~0.13 s), so it may find no path in
# time; the commander then plans the goal again with a larger estimate, and the later start may let the straight
# move pass behind the left arm without a rework. The collision test then tries again from home.
COLLISION_TRIES = 3
# Refusals because another arm is where the goal would rest (the Planner's error codes).
REST_CONFLICTS = ("goal_blocked", "rest_blocked")


# ---- geometry, homing and random poses (ROS-free) ----------------------------------------------------------------
PAIR_SPACING = 0.5  # m between the default cell's two bases, along their x axis
PAIR_BASE_HEIGHT = 0.025  # m: the default cell's bases stand this high above its world frame

ArmPair = collections.namedtuple("ArmPair", "left right frame")
ArmPair.__doc__ = ("Two arms placed as the default cell's left_arm and right_arm are, and the world pose (4x4) of "
                   "the frame in which they stand where the default cell's stand in `world`.")


def _rotation(rpy):
    """The URDF convention: roll about x, then pitch about y, then yaw about z, fixed axes."""
    (cr, sr), (cp, sp), (cy, sy) = ((math.cos(a), math.sin(a)) for a in rpy)
    return np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]]) @ np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) @ \
        np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])


def arm_pairs(cell):
    """The cell's arms paired as the default cell's (same model and base orientation, the right one's base
    PAIR_SPACING along the left one's x axis), in configuration order; an arm without such a partner is in none."""
    arms = {a["name"]: a for a in cell.config["arms"]}
    pairs, paired = [], set()
    for left in cell.arms:
        for right in cell.arms:
            a, b = arms[left], arms[right]
            if left == right or {left, right} & paired or a["model"] != b["model"] or \
                    not np.allclose(a["base_rpy"], b["base_rpy"], atol=1e-9):
                continue
            R = _rotation(a["base_rpy"])
            base_a, base_b = np.asarray(a["base_xyz"], float), np.asarray(b["base_xyz"], float)
            if np.allclose(base_b - base_a, R @ [PAIR_SPACING, 0.0, 0.0], atol=1e-6):
                frame = np.eye(4)
                frame[:3, :3] = R
                frame[:3, 3] = (base_a + base_b) / 2 - R @ [0.0, 0.0, PAIR_BASE_HEIGHT]
                pairs.append(ArmPair(left, right, frame))
                paired |= {left, right}
    return pairs


def rotation_angle(r1, r2):
    c = (np.trace(np.asarray(r1).T @ np.asarray(r2)) - 1.0) / 2.0
    return math.acos(max(-1.0, min(1.0, c)))


def pose_error(reached, goal):
    """(metres, radians) between two 4x4 poses."""
    return float(np.linalg.norm(reached[:3, 3] - goal[:3, 3])), rotation_angle(reached[:3, :3], goal[:3, :3])


def naive_goal(cell, arm, start, pose):
    """The joint state the commander's naive plan ends in for the 4x4 pose from joints `start` (among the pose's IK
    solutions, the valid one nearest the start), or None if it finds no plan."""
    plan = cell.naive_plan(arm, start, pose)
    return plan.goal if plan.success else None


def same_joints(q1, q2):
    return q1 is not None and float(np.abs(np.asarray(q1) - q2).max()) < JOINT_TOLERANCE


def home_route(cell, arm, q, candidates=50):
    """(joint states whose poses to send `arm` to in order, ending with HOME; whether the arm will end in HOME).
    Goals are poses, and the home pose has other IK solutions than HOME (in the other shoulder branch, or with the
    elbow or wrist flipped): from some states one of them is the nearest, and a plain home goal ends there. Then the
    arm first goes to a via pose near home (joint states drawn around HOME, always the same ones) from whose naive-plan
    solution -- valid with the other arms at home -- the home pose's nearest solution is HOME."""
    home_pose = cell.fk(arm, HOME)
    if same_joints(naive_goal(cell, arm, q, home_pose), HOME):
        return [HOME], True
    draws = np.random.default_rng(0)
    for k in range(candidates):
        spread = 0.3 + 1.2 * k / candidates  # rad: the nearest to home first
        via = HOME + draws.uniform(-spread, spread, len(HOME))
        reached = naive_goal(cell, arm, q, cell.fk(arm, via))
        if reached is None:
            continue
        state = cell.home.copy()
        state[cell.arm_slice(arm)] = reached
        if cell.check(state) and same_joints(naive_goal(cell, arm, reached, home_pose), HOME):
            return [via, HOME], True
    return [HOME], False


def random_goal_pairs(cell, rng, count, z_min=RANDOM_Z_MIN):
    """`count` random goal pairs {arm: (joint state, 4x4 tool pose)}, one state per arm, drawn uniformly within the
    joint limits; a draw is discarded when the full-cell state is invalid (self or arm-arm collision, or a link in
    the ground or base), a tool is lower than z_min, an arm cannot reach its pose from home (naive plan), or could
    not come back from there to the home joint state (home_route). Returns (pairs, tallies of the discarded draws)."""
    arms = cell.arms
    limits = {arm: np.array(cell.joint_limits(arm))[:, :2] for arm in arms}
    tallies = dict.fromkeys(("drawn", "invalid", "too low", "unreachable", "no way home"), 0)
    pairs = []
    while len(pairs) < count:
        tallies["drawn"] += 1
        draw = {arm: rng.uniform(limits[arm][:, 0], limits[arm][:, 1]) for arm in arms}
        full = cell.home.copy()
        for arm in arms:
            full[cell.arm_slice(arm)] = draw[arm]
        if not cell.check(full):
            tallies["invalid"] += 1
            continue
        poses = {arm: cell.fk(arm, draw[arm]) for arm in arms}
        if min(T[2, 3] for T in poses.values()) < z_min:
            tallies["too low"] += 1
            continue
        reached = {arm: naive_goal(cell, arm, HOME, poses[arm]) for arm in arms}
        if any(q is None for q in reached.values()):
            tallies["unreachable"] += 1
            continue
        if not all(home_route(cell, arm, reached[arm])[1] for arm in arms):
            tallies["no way home"] += 1
            continue
        pairs.append({arm: (draw[arm], poses[arm]) for arm in arms})
    return pairs, tallies


# ---- tests -------------------------------------------------------------------------------------------------------
GoalRecord = collections.namedtuple("GoalRecord", "id arm what outcome outcome_arm reason seconds reworks")
GoalRecord.__doc__ = ("A goal a test sent: its id, the arm it was assigned to, what it was for; its outcome (None if "
                      "it timed out), the arm that ended it, the reason, seconds from sending to the outcome, and the "
                      "reworked stretches of its committed plan (None if it was never committed).")


class RunningTest:
    """One test being run: sends goals, records their outcomes and the test's checks, and echoes both as they come."""

    def __init__(self, test, client, cell, rng, echo, random_pairs):
        self.test, self.client, self.cell, self.rng, self.echo = test, client, cell, rng, echo
        self.random_pairs = random_pairs
        self.goals = []
        self.checks = []  # (ok, text)
        self.notes = []
        self.sent = {}  # goal id -> (arm, what, ROS time sent)
        self.pairs = arm_pairs(cell)  # where the pre-selected poses are sent
        self.seconds = 0.0  # how long the test took, set by Suite.run_test

    @property
    def passed(self):
        return bool(self.checks) and all(ok for ok, _ in self.checks)

    def note(self, text):
        self.notes.append(text)
        self.echo(f"  {text}")

    def check(self, ok, text):
        self.checks.append((bool(ok), text))
        self.echo(f"  {'ok  ' if ok else 'FAIL'} {text}")
        return bool(ok)

    def send(self, arm, pose, what):
        sent = self.client.now()
        goal_id = self.client.send(pose, arm)
        self.sent[goal_id] = (arm, what, sent)
        return goal_id

    def send_q(self, arm, q, what):
        return self.send(arm, self.cell.fk(arm, q), what)

    def wait(self, goal_id):
        """Waits for the goal's outcome and records it; returns the GoalRecord."""
        arm, what, sent = self.sent[goal_id]
        out = self.client.wait_outcome(goal_id, GOAL_TIMEOUT)
        plans = self.client.committed(goal_id)
        reworks = plans[-1].reworks if plans else None
        if out is None:
            record = GoalRecord(goal_id, arm, what, None, "", "", None, reworks)
            self.echo(f"  goal {goal_id} ({arm or 'any arm'}, {what}): no outcome within {GOAL_TIMEOUT:g} s")
        else:
            record = GoalRecord(goal_id, arm, what, out.event, out.arm, out.reason,
                                out.header.stamp.to_sec() - sent, reworks)
            worked = "" if reworks is None else f", {reworks} rework(s)"
            self.echo(f"  goal {goal_id} {out.arm or arm} ({what}): {out.event} after {record.seconds:.2f} s"
                      + worked + (f": {out.reason}" if out.reason else ""))
        self.goals.append(record)
        return record

    def check_reached(self, record):
        return self.check(record.outcome == ev.REACHED and record.outcome_arm == record.arm,
                          f"goal {record.id} ({record.what}) reached by {record.arm}"
                          + ("" if record.outcome == ev.REACHED else f" (it ended {record.outcome}: {record.reason})"))

    def fresh_joints(self, arm):
        """The arm's joints from a joint state published after now (None if none comes within 2 s)."""
        since = self.client.now()
        self.client.wait_until(lambda: self.client.joints(arm, after=since) is not None, 2.0)
        return self.client.joints(arm, after=since)

    def check_at_pose(self, arm, pose, what):
        q = self.fresh_joints(arm)
        if q is None:
            return self.check(False, f"{arm}: no joint state to check {what}")
        dp, dr = pose_error(self.cell.fk(arm, q), pose)
        return self.check(dp < POSITION_TOLERANCE and dr < ROTATION_TOLERANCE,
                          f"{arm} tool at {what}: {dp * 1e3:.2f} mm, {dr:.4f} rad off")

    def moving_interval(self, arm, t0, t1):
        """(first, last) ROS time the arm's joints changed between t0 and t1, or None if it never moved."""
        samples = self.client.joint_history(arm, t0, t1)
        moving = [t for (t, q), (_, q_prev) in zip(samples[1:], samples) if np.abs(q - q_prev).max() > 1e-7]
        return (moving[0], moving[-1]) if moving else None

    def home(self, what="home"):
        """Brings every arm to the home joint state, the arms at once, each along its home_route (a goal at a time);
        returns {arm: the GoalRecords of its route}."""
        routes = {}
        for arm in self.cell.arms:
            routes[arm], found = home_route(self.cell, arm, self.client.joints(arm))
            if not found:
                self.note(f"{arm}: no via pose found from {np.round(self.client.joints(arm), 3).tolist()} that "
                          f"leads to the home joint state; sending the home pose anyway")
        records = {arm: [] for arm in routes}
        for step in range(max(len(r) for r in routes.values())):
            ids = {arm: self.send_q(arm, r[step], what if step == len(r) - 1 else f"{what}, via pose")
                   for arm, r in routes.items() if step < len(r)}
            for arm, goal_id in ids.items():
                records[arm].append(self.wait(goal_id))
        return records

    def check_home(self, records):
        """Every goal of home()'s routes reached and every arm in the home joint state."""
        for arm, route in records.items():
            if all([self.check_reached(r) for r in route]):  # a list: every goal checked, not up to the first miss
                q = self.fresh_joints(arm)
                self.check(same_joints(q, HOME), f"{arm} in the home joint state: "
                                               f"{'no joint state' if q is None else np.round(q, 4).tolist()}")


def home_test(run):
    run.check_home(run.home())


def single_arm_test(run):
    t0 = run.client.now()
    movers = [p.right for p in run.pairs]
    still = {arm: run.client.joints(arm) for arm in run.cell.arms if arm not in movers}  # every other arm
    ids = {arm: run.send_q(arm, SINGLE_RIGHT, "front-right pose") for arm in movers}
    for arm, goal_id in ids.items():
        if run.check_reached(run.wait(goal_id)):
            run.check_at_pose(arm, run.cell.fk(arm, SINGLE_RIGHT), "the goal")
    for arm, q0 in still.items():
        drift = max((np.abs(q - q0).max() for _, q in run.client.joint_history(arm, t0, run.client.now())),
                    default=0.0)
        run.check(drift < STILL_TOLERANCE, f"{arm} stayed where it was (moved at most {drift:.2g} rad)")


def synchronized_test(run):
    t0 = run.client.now()
    goals = {}
    for p in run.pairs:
        goals[p.left] = (run.send_q(p.left, SYNC_LEFT, "down in front"), SYNC_LEFT)
        goals[p.right] = (run.send_q(p.right, SYNC_RIGHT, "down behind"), SYNC_RIGHT)
    for arm, (goal_id, q) in goals.items():
        record = run.wait(goal_id)
        if run.check_reached(record):
            run.check_at_pose(arm, run.cell.fk(arm, q), "the goal")
        if len(run.pairs) == 1:  # with more pairs another pair's arm may be in the way
            run.check(record.reworks == 0, f"{arm}'s plan needed no rework (nothing in its way): "
                                           f"{record.reworks} rework(s)")
    intervals = {arm: run.moving_interval(arm, t0, run.client.now()) for arm in goals}
    if not run.check(all(intervals.values()), f"every arm moved: {intervals}"):
        return
    for p in run.pairs:
        (l0, l1), (r0, r1) = intervals[p.left], intervals[p.right]
        overlap, shorter = min(l1, r1) - max(l0, r0), min(l1 - l0, r1 - r0)
        run.check(overlap >= 0.5 * shorter, f"{p.left} and {p.right}: the two motions overlap in time: "
                                            f"{overlap:.2f} s of the shorter {shorter:.2f} s (at least half)")
    if len(intervals) > 2:
        together = min(b for _, b in intervals.values()) - max(a for a, _ in intervals.values())
        run.check(together > 0, f"all {len(intervals)} arms moved at the same time for {together:.2f} s")


def one_pair_at_a_time(scenario):
    """A scenario run for each pair of arms in turn, every other arm at home: pairs at once would meet across
    their bases (in config/four_arms.yaml the sweeps reach into the row), and what a pair's checks expect (a refusal
    naming its own left arm, a rework around it) would then depend on the other pair."""
    def run_pairs(run):
        for k, pair in enumerate(run.pairs):
            if k:
                run.check_home(run.home(f"home before {pair.left} and {pair.right}"))
            scenario(run, pair)
    run_pairs.__doc__ = scenario.__doc__
    return run_pairs


@one_pair_at_a_time
def end_poses_conflict_test(run, p):
    middle = p.frame @ MIDDLE
    left = run.send(p.left, middle, "the middle pose")
    # The left arm's plan is committed before the right goal arrives, so the right arm plans against it.
    left_plan = run.client.wait_committed(left)
    if not run.check(left_plan is not None, f"goal {left}: {p.left}'s plan committed"):
        return
    right = run.send(p.right, middle, "the same middle pose")
    left_record, right_record = run.wait(left), run.wait(right)
    run.check_reached(left_record)
    refusals = run.client.refusals(right)
    named = [e for e in refusals if e.reason_code in REST_CONFLICTS and p.left in e.reason]
    run.check(named, f"goal {right} ({p.right} to where {p.left} rests) refused ({', '.join(REST_CONFLICTS)}) with "
                     f"a reason naming {p.left}: " + (f"{refusals[0].reason_code}: {refusals[0].reason}"
                                                      if refusals else "no refused event"))
    plans = run.client.committed(right)
    if right_record.outcome == ev.REACHED:  # it waited until the left arm had made way (gone home)
        arrived = left_plan.end_time.to_sec()
        start = plans[0].start_time.to_sec() if plans else math.nan
        run.check(start >= arrived, f"{p.right} set off only after {p.left} had arrived: {start - arrived:.2f} s "
                                    f"after, at attempt {plans[0].attempt if plans else '-'}")
    else:
        run.check(right_record.outcome == ev.DISCARDED and right_record.reason,
                  f"goal {right} discarded with its reason: {right_record.outcome} ({right_record.reason})")
        run.check(not plans, "no plan was committed for the refused goal")


@one_pair_at_a_time
def collision_during_execution_test(run, p):
    for attempt in range(1, COLLISION_TRIES + 1):
        if attempt > 1:
            run.note(f"{p.right}'s Rework failed within its budget ({failed[0]}), and its goal was planned again "
                     f"and reached unreworked; again from home ({attempt} of {COLLISION_TRIES})")
            run.check_home(run.home("home before trying again"))
        before = run.client.counters()["reworks"]
        left = run.send_q(p.left, CROSS_LEFT, "sweep to the front-left")
        # The right goal must be planned while the left arm's sweep is committed (and starting): wait for that commit.
        run.check(run.client.wait_committed(left) is not None, f"goal {left}: {p.left}'s sweep committed")
        right = run.send_q(p.right, CROSS_RIGHT, "reach across the left arm's path")
        records = [run.wait(left), run.wait(right)]
        for record, q in zip(records, (CROSS_LEFT, CROSS_RIGHT)):
            if run.check_reached(record):
                run.check_at_pose(record.arm, run.cell.fk(record.arm, q), "the goal")
        right_plans = run.client.committed(right)
        failed = [e.reason for e in run.client.refusals(right) if e.reason_code == "rework_failed"]
        if any(c.reworks > 0 for c in right_plans) or not failed:
            break
    stretches = [f"{a:.2f}-{b:.2f} s" for c in right_plans for a, b in zip(c.reworked_start, c.reworked_end)]
    # The plan may also avoid the sweep the simple way, when that arrives sooner: stay where it starts (or start
    # later) until the left arm has passed, then go straight.
    sweeps = {p.left: Trajectory.from_msg(e.trajectory) for e in run.client.committed(left)[-1:]}
    reworked = any(c.reworks > 0 for c in right_plans)
    waited = max([waited_for(run.cell, c, sweeps) for c in right_plans], default=0.0) if sweeps else 0.0
    run.check(reworked or waited > 0, f"{p.right}'s plan avoided the moving {p.left}: "
              + (f"reworked {stretches}" if reworked else f"waited {waited:.2f} s for the sweep to pass"
                 if waited else "neither reworked nor waited"))
    if reworked:
        run.client.wait_until(lambda: run.client.counters()["reworks"] > before, 2.0)  # the status comes at 10 Hz
        after = run.client.counters()["reworks"]
        run.check(after > before, f"the commander's reworks counter rose: {before} -> {after}")


def waited_for(cell, committed, others):
    """Seconds from the plan's commit (a `committed` GoalEvent) until the arm first moves — its start, and any hold
    at it — when moving at the commit instead, the same motion, meets `others` ({arm: its committed Trajectory},
    checked every 10 ms): the simple way round another arm's motion, by a hold or by a later start. Else 0."""
    trajectory = Trajectory.from_msg(committed.trajectory).reordered(cell.arm_joint_names(committed.arm))
    start = trajectory.positions[0]
    held = 0  # the last point of the hold at the start
    while held + 1 < len(trajectory) and np.abs(trajectory.positions[held + 1] - start).max() < 1e-9:
        held += 1
    since = committed.header.stamp.to_sec()
    wait = trajectory.start_time + trajectory.times[held] - since
    if wait <= 0.0 or np.abs(trajectory.positions[-1] - start).max() < 1e-3:
        return 0.0
    at_once = Trajectory(trajectory.joint_names, trajectory.times[held:] - trajectory.times[held],
                         trajectory.positions[held:], since, trajectory.velocities[held:],
                         trajectory.accelerations[held:])
    others = {arm: motion.reordered(cell.arm_joint_names(arm)) for arm, motion in others.items()}
    full = cell.home.copy()
    for t in np.arange(at_once.start_time, at_once.end_time + 1e-9, 0.01):
        full[cell.arm_slice(committed.arm)] = at_once.sample(t)
        for arm, motion in others.items():
            full[cell.arm_slice(arm)] = motion.sample(t)
        if not cell.check(full):
            return wait
    return 0.0


def random_poses_test(run):
    pairs, tallies = random_goal_pairs(run.cell, run.rng, run.random_pairs)
    run.note(f"{len(pairs)} random pair(s): {tallies['drawn']} joint-state draws, discarded {tallies['invalid']} "
             f"invalid (collision, in the ground), {tallies['too low']} with a tool below z = {RANDOM_Z_MIN} m, "
             f"{tallies['unreachable']} out of reach, {tallies['no way home']} with no way back home")
    for k, pair in enumerate(pairs):
        if k:
            run.check_home(run.home("home before the next pair"))
        ids = {arm: run.send(arm, T, f"random pose {k + 1}") for arm, (_, T) in pair.items()}
        for arm, goal_id in ids.items():
            record = run.wait(goal_id)
            if record.outcome == ev.REACHED:
                run.check_at_pose(arm, pair[arm][1], f"random pose {k + 1}")
            else:  # the commander may refuse a goal in conflict with the other arm, but must say why
                run.check(record.outcome == ev.DISCARDED and record.reason,
                          f"goal {goal_id} not reached: refused with a reason ({record.outcome}: {record.reason})")


SuiteTest = collections.namedtuple("SuiteTest", "name title run")
TESTS = [
    SuiteTest("home", "Starting position (home)", home_test),
    SuiteTest("single_arm", "Single-arm move", single_arm_test),
    SuiteTest("synchronized", "Synchronized move, no collisions", synchronized_test),
    SuiteTest("end_poses_conflict", "End poses in conflict", end_poses_conflict_test),
    SuiteTest("collision_during_execution", "Collision during trajectory execution", collision_during_execution_test),
    SuiteTest("random_poses", "Random poses", random_poses_test),
]
BY_NAME = {t.name: t for t in TESTS}


# ---- running and reporting ---------------------------------------------------------------------------------------
class Suite:
    def __init__(self, client, cell, rng, echo=print, random_pairs=2):
        self.client, self.cell, self.rng, self.echo = client, cell, rng, echo
        self.random_pairs = random_pairs

    def run_test(self, test):
        """Runs one test and then checks the safety monitor saw no new collision; returns the RunningTest."""
        self.echo(f"== {test.name}: {test.title} ==")
        run = RunningTest(test, self.client, self.cell, self.rng, self.echo, self.random_pairs)
        started = time.monotonic()
        safety_before = self.client.safety()[0]
        try:
            test.run(run)
        except Exception as e:  # a broken test fails, and the suite goes on with the next one
            run.check(False, f"the test raised {e!r}")
        safety = self.client.wait_safety_after(time.monotonic() + 0.2)
        if safety is None:
            run.check(False, "no message from the safety monitor after the test")
        else:
            run.check(safety.collisions == safety_before.collisions,
                      f"safety monitor: no new collision ({safety.collisions} since its start"
                      + (f", last {safety.last_collision}" if safety.last_collision else "")
                      + f"; min arm-arm distance ever {safety.min_arm_arm_distance_ever:.3f} m)")
        run.seconds = time.monotonic() - started
        self.echo(f"  {'PASSED' if run.passed else 'FAILED'} in {run.seconds:.1f} s")
        return run

    def run_selection(self, name):
        """'all': the complete suite (home, then every test followed by home); 'home'; or one test after home.
        Returns the RunningTests."""
        if name == "all":
            runs = [self.run_test(BY_NAME["home"])]
            for test in TESTS[1:]:
                runs += [self.run_test(test), self.run_test(BY_NAME["home"])]
        elif name == "home":
            runs = [self.run_test(BY_NAME["home"])]
        else:
            runs = [self.run_test(BY_NAME["home"]), self.run_test(BY_NAME[name])]
        failed = [r.test.name for r in runs if not r.passed]
        self.echo(f"{len(runs) - len(failed)} passed, {len(failed)} failed" + (f": {', '.join(failed)}" if failed
                                                                                 else ""))
        return runs


def report(runs):
    """The runs as JSON-able dicts (for --report)."""
    return [{"name": r.test.name, "title": r.test.title, "passed": r.passed, "seconds": r.seconds,
             "goals": [g._asdict() for g in r.goals], "checks": [{"ok": ok, "text": t} for ok, t in r.checks],
             "notes": r.notes} for r in runs]


MENU_CHOICES = ["all"] + [t.name for t in TESTS]  # menu number -> selection


def menu_text():
    lines = ["", "Test suite -- choose a test:", "  0  Complete suite"]
    lines += [f"  {k}  {t.title}" for k, t in enumerate(TESTS, start=1)]
    return "\n".join(lines + ["  q  Quit"])


def parse_choice(text):
    """A menu answer -> a selection name ('all' or a test's name), 'quit', or None if not understood."""
    text = text.strip().lower()
    if text in ("q", "quit", "exit"):
        return "quit"
    if text.isdigit() and int(text) < len(MENU_CHOICES):
        return MENU_CHOICES[int(text)]
    return text if text in MENU_CHOICES else None


def interactive(suite, read=input, echo=print):
    """The menu until q or end of input; returns every RunningTest."""
    runs = []
    while True:
        echo(menu_text())
        try:
            answer = read("choice> ")
        except EOFError:
            echo("")
            return runs
        choice = parse_choice(answer)
        if choice == "quit":
            return runs
        if choice is None:
            echo(f"not a choice: {answer.strip()!r}")
            continue
        runs += suite.run_selection(choice)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="test_suite", description="Interactive test suite of the running cell (start it first, e.g. "
                                       "roslaunch multi_arm_planner two_arms.launch). Without --run: a menu.")
    parser.add_argument("--run", metavar="NAME", choices=MENU_CHOICES,
                        help="run the test NAME (see --list; after bringing the arms home) or 'all' (the complete "
                             "suite) without prompts; exit code 1 if an expectation failed")
    parser.add_argument("--list", action="store_true", help="list the tests and exit")
    parser.add_argument("--ns", default="/two_arms", help="the cell's namespace (default /two_arms)")
    parser.add_argument("--seed", type=int, default=None, help="seed of the random poses (default: a new one)")
    parser.add_argument("--random-pairs", type=int, default=2, help="goal pairs of the random poses test (default 2)")
    parser.add_argument("--report", metavar="FILE", help="write every test's goals and checks to FILE as JSON")
    args = parser.parse_args(argv)
    if args.list:
        print("all: Complete suite (home, then every test followed by home)")
        for t in TESTS:
            print(f"{t.name}: {t.title}")
        return 0
    if args.random_pairs < 1:
        parser.error("--random-pairs must be at least 1")

    import rosgraph
    import rospy

    from .cell import Cell

    if not rosgraph.is_master_online():  # rospy.init_node would wait for one forever
        print(f"test_suite: no ROS master at {rosgraph.get_master_uri()}; start the cell first, e.g. roslaunch "
              f"multi_arm_planner two_arms.launch", file=sys.stderr)
        return 1
    seed = args.seed if args.seed is not None else int(np.random.SeedSequence().entropy % 2**31)
    rospy.init_node("test_suite", anonymous=True)
    config_param = args.ns.rstrip("/") + "/cell_config"  # the running cell's configuration, set as it launches
    deadline = time.monotonic() + CELL_WAIT
    while not rospy.has_param(config_param) and time.monotonic() < deadline:
        time.sleep(0.2)
    if not rospy.has_param(config_param):
        print(f"test_suite: no {config_param} parameter after {CELL_WAIT:g} s; start the cell first, e.g. roslaunch "
              f"multi_arm_planner two_arms.launch", file=sys.stderr)
        return 1
    cell = Cell.from_text(rospy.get_param(config_param))
    client = CellClient.for_cell(cell, args.ns)
    print(f"test_suite: waiting for the cell in {client.ns} ...", flush=True)
    missing = client.wait_ready()
    if missing:
        print(f"test_suite: the cell is not up ({missing}); start it first, e.g. roslaunch multi_arm_planner "
              f"two_arms.launch", file=sys.stderr)
        return 1
    print(f"test_suite: random poses seed {seed}", flush=True)
    suite = Suite(client, cell, np.random.default_rng(seed), echo=lambda line: print(line, flush=True),
                  random_pairs=args.random_pairs)
    runs = suite.run_selection(args.run) if args.run else interactive(suite, echo=suite.echo)
    if args.report:
        with open(args.report, "w") as f:
            json.dump({"seed": seed, "tests": report(runs)}, f, indent=2)
    return 0 if all(r.passed for r in runs) else 1
