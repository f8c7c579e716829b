"""Tests of the safety monitor's logic (multi_arm_planner.safety_monitor.SafetyMonitor), ROS-free: joint states and
the controllers' trajectories are fed with explicit times.

The monitor judges with the default cell's FCL backend and samples trajectories with the system's Trajectory
routine; the tests' oracle is independent of both: collisions from the same cell on the Bullet backend (ORACLE),
motion from quintic_oracle (the quintic Hermite spline through the trajectory's points, solved with numpy).

The crossing state comes from the brief: the left arm at (0, -0.2, 0, 0, 0, 0) reaches over into the upright right
arm."""

import math

import numpy as np
import pytest

from multi_arm_planner import Cell, Trajectory
from multi_arm_planner.safety_monitor import SafetyMonitor, load_cell
from cell_poses import L_FRONT, R_INTO_L_FRONT
from quintic_oracle import spline_state

CROSSING_LEFT = np.array([0.0, -0.2, 0.0, 0.0, 0.0, 0.0])


class Log:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(("error", text))

    def warning(self, text):
        self.lines.append(("warning", text))

    def info(self, text):
        self.lines.append(("info", text))

    def of(self, level, word=""):
        return [t for lv, t in self.lines if lv == level and word in t]


@pytest.fixture(scope="module")
def oracle():
    """The default cell on the Bullet backend: the collision oracle for a monitor that judges with FCL."""
    oracle = Cell.load(backend="bullet")
    assert oracle.backend == "bullet" and Cell.load().backend == "fcl"
    return oracle


@pytest.fixture
def log():
    return Log()


@pytest.fixture
def monitor(cell, log):
    return SafetyMonitor(cell, log=log)


def arm_q(cell, arm, q):
    return np.asarray(q, dtype=float)[cell.arm_slice(arm)]


def feed(monitor, q, t):
    """One joint_states message per arm (as the simulated controllers publish them); returns the events."""
    cell = monitor.cell
    events = [monitor.on_joint_state(cell.arm_joint_names(arm), arm_q(cell, arm, q), t) for arm in cell.arms]
    return [e for e in events if e is not None]


def crossing(cell):
    q = cell.home.copy()
    q[cell.arm_slice("left_arm")] = CROSSING_LEFT
    return q


def left_goal(cell, waypoints, start):
    return cell.time_parameterize("left_arm", waypoints, start_time=start)


def home_left(cell):
    return arm_q(cell, "left_arm", cell.home)


def along(*trajectories):
    """The left arm's positions at time t on the oracle spline of each trajectory in turn (each until its end, the
    last one from then on): what a controller executes when each trajectory starts where and when the one before
    ends."""
    def at(t):
        for traj in trajectories:
            if t <= traj.end_time or traj is trajectories[-1]:
                return spline_state(traj.start_time, traj.times, traj.positions, traj.velocities, traj.accelerations,
                                    t)[0]
    return at


def grid_collisions(oracle, left, step, t1):
    """Independently: the grid times (multiples of step up to t1) at which the left arm at left(t), the right arm at
    home, collide by the oracle, and how many separate collision episodes they form."""
    right = arm_q(oracle, "right_arm", oracle.home)
    times = [k * step for k in range(1, int(math.floor(t1 / step)) + 1)]
    bad = [not oracle.check(np.concatenate([left(t), right])) for t in times]
    episodes = sum(1 for k, b in enumerate(bad) if b and (k == 0 or not bad[k - 1]))
    return [t for t, b in zip(times, bad) if b], episodes


def test_home_is_no_event(monitor, cell, oracle):
    assert oracle.check(cell.home)
    assert feed(monitor, cell.home, 1.0) == []
    s = monitor.status()
    assert s.collisions == 0 and s.last_collision == ""
    clearance = oracle.clearance(cell.home)
    assert 0 < s.min_arm_arm_distance < math.inf
    assert s.min_arm_arm_distance == pytest.approx(clearance["arm_arm"], abs=1e-6)
    assert s.min_arm_environment_distance == pytest.approx(clearance["arm_environment"], abs=1e-6)
    assert s.min_arm_arm_distance_ever == s.min_arm_arm_distance


def test_crossing_is_one_event(monitor, cell, oracle, log):
    assert not oracle.check(crossing(cell))
    feed(monitor, cell.home, 1.0)
    events = feed(monitor, crossing(cell), 1.1)
    assert len(events) == 1
    e = events[0]
    assert e.kind == "joint-state" and e.time == 1.1 and e.depth > 0
    assert sorted(b.split("_")[0] for b in (e.body_a, e.body_b)) == ["left", "right"]
    s = monitor.status()
    assert s.collisions == 1
    assert s.last_collision == f"{e.body_a} / {e.body_b} at 1.100"
    assert s.min_arm_arm_distance == 0.0
    errors = log.of("error")
    assert len(errors) == 1 and e.body_a in errors[0] and "depth" in errors[0] and "1.100" in errors[0]
    assert "joint-state" in errors[0]


def test_persisting_contact_is_one_event(monitor, cell):
    feed(monitor, cell.home, 1.0)
    for k in range(3):
        feed(monitor, crossing(cell), 1.1 + 0.01 * k)
    assert monitor.status().collisions == 1


def test_home_then_crossing_again_is_two_events(monitor, cell):
    feed(monitor, cell.home, 1.0)
    feed(monitor, crossing(cell), 1.1)
    feed(monitor, cell.home, 1.2)
    assert monitor.status().collisions == 1
    feed(monitor, crossing(cell), 1.3)
    s = monitor.status()
    assert s.collisions == 2
    assert s.last_collision.endswith("at 1.300")
    assert [e.number for e in monitor.events] == [1, 2]


def test_waits_until_every_joint_seen_and_says_so_once(monitor, cell, log):
    left = cell.arm_joint_names("left_arm")
    for t in (0.1, 0.2, 0.3):
        assert monitor.on_joint_state(left, CROSSING_LEFT, t) is None
    assert monitor.check_planned(0.4) == []
    assert not monitor.ready
    assert len(log.of("info", "waiting")) == 1
    assert "right_shoulder_pan_joint" in log.of("info", "waiting")[0]
    s = monitor.status()
    assert math.isnan(s.min_arm_arm_distance) and s.collisions == 0
    # The first complete state is checked at once: the left arm's crossing against the right arm's home.
    event = monitor.on_joint_state(cell.arm_joint_names("right_arm"), arm_q(cell, "right_arm", cell.home), 0.5)
    assert monitor.ready and event is not None and event.time == 0.5


def test_min_distance_ever_decreases_monotonically(monitor, cell):
    ever, now = [], []
    for k, s in enumerate(np.concatenate([np.linspace(0, 1, 15), np.linspace(1, 0, 15)])):
        q = cell.home.copy()
        q[cell.arm_slice("left_arm")] = (1 - s) * home_left(cell) + s * CROSSING_LEFT
        feed(monitor, q, 1.0 + 0.01 * k)
        status = monitor.status()
        ever.append(status.min_arm_arm_distance_ever)
        now.append(status.min_arm_arm_distance)
    assert all(b <= a for a, b in zip(ever, ever[1:]))
    assert ever[0] > ever[-1] == 0.0
    np.testing.assert_allclose(ever, np.minimum.accumulate(now))
    assert now[-1] > 0.3  # back at home


def test_unknown_and_malformed_joint_states(monitor, cell, log):
    feed(monitor, cell.home, 1.0)
    assert monitor.on_joint_state(["gripper_joint"], [0.5], 1.1) is None
    assert monitor.on_joint_state(["left_shoulder_lift_joint"], [], 1.2) is None
    assert monitor.on_joint_state(["left_shoulder_lift_joint"], [math.nan], 1.3) is None
    np.testing.assert_array_equal(monitor.joint_states.latest(), cell.home)
    assert len(log.of("warning")) == 3
    # A message with some of an arm's joints moves only those.
    event = monitor.on_joint_state(["left_shoulder_lift_joint", "gripper_joint"], [-0.2, 0.0], 1.4)
    assert event is not None and monitor.status().collisions == 1


def test_planned_collision_between_joint_state_samples(monitor, cell, oracle, log):
    """The left arm home -> crossing, checked densely: an event although every joint state fed shows home."""
    feed(monitor, cell.home, 0.0)
    traj = left_goal(cell, [home_left(cell), CROSSING_LEFT], start=0.5)
    monitor.on_goal("left_arm", traj, 0.1)
    assert monitor.check_planned(0.45) == []  # before the start
    events = monitor.check_planned(traj.end_time + 0.5)
    # On its way the left arm's wrist grazes the right forearm, clears, then the upper arms meet: two episodes.
    colliding, episodes = grid_collisions(oracle, along(traj), monitor.dense_step, traj.end_time + 0.5)
    assert episodes >= 1 and len(events) == episodes
    assert all(e.kind == "planned-motion" for e in events)
    assert traj.start_time < events[0].time < traj.end_time
    assert events[0].time == pytest.approx(colliding[0], abs=1e-9)
    assert monitor.status().collisions == episodes
    assert len(log.of("error", "planned-motion")) == episodes
    assert monitor.status().min_arm_arm_distance > 0  # the joint states never showed it
    assert all(not e.contacts or e.depth == max(c[2] for c in e.contacts) for e in events)


def test_planned_collision_window_inside_the_motion(monitor, cell, oracle):
    """Out and back (lift -1.0 rad: the forearms touch for ~0.37 s around the turn), joint states at home before and
    after only: one event, though checked in many small windows."""
    feed(monitor, cell.home, 0.0)
    out = home_left(cell) + [0, 0.5707963267948966, 0, 0, 0, 0]  # (0, -1.0, 0, 0, 0, 0)
    traj = left_goal(cell, [home_left(cell), out, home_left(cell)], start=0.2)
    assert grid_collisions(oracle, along(traj), monitor.dense_step, traj.end_time)[1] == 1
    monitor.on_goal("left_arm", traj, 0.1)
    events = []
    for t in np.arange(0.05, traj.end_time + 0.3, 0.05):
        events += monitor.check_planned(t)
    feed(monitor, cell.home, traj.end_time + 0.3)
    assert [e.kind for e in events] == ["planned-motion"]
    assert monitor.status().collisions == 1
    # The next collision along a new goal is a new event.
    traj2 = left_goal(cell, [home_left(cell), out, home_left(cell)], start=traj.end_time + 0.5)
    monitor.on_goal("left_arm", traj2, traj.end_time + 0.4)
    assert len(monitor.check_planned(traj2.end_time + 0.1)) == 1
    assert monitor.status().collisions == 2


def test_dense_grid_covers_every_step_once(monitor, cell):
    """Successive windows of any length check every multiple of dense_step exactly once."""
    feed(monitor, cell.home, 0.0)
    checked = []
    sample = monitor.planned_state
    monitor.planned_state = lambda t: (checked.append(t), sample(t))[1]
    traj = left_goal(cell, [home_left(cell), home_left(cell) + [0.3, 0, 0, 0, 0, 0]], start=0.0)
    monitor.on_goal("left_arm", traj, 0.0)
    for t in (0.013, 0.05, 0.0731, 0.1, 0.2):
        monitor.check_planned(t)
    steps = np.round(np.array(checked) / monitor.dense_step).astype(int)
    assert list(steps) == list(range(1, 41))


def test_cancel_stops_the_planned_motion(monitor, cell):
    feed(monitor, cell.home, 0.0)
    traj = left_goal(cell, [home_left(cell), CROSSING_LEFT], start=0.2)
    monitor.on_goal("left_arm", traj, 0.1, goal_id="g1", goal_stamp=0.1)
    monitor.check_planned(0.3)
    monitor.controllers.on_cancel("left_arm", 0.35, goal_id="other")  # not this goal
    assert monitor.controllers.trajectory("left_arm", 0.4) is not None
    monitor.controllers.on_cancel("left_arm", 0.4, goal_id="g1")
    assert monitor.controllers.trajectory("left_arm", 0.39) is not None
    assert monitor.controllers.trajectory("left_arm", 0.41) is None
    assert monitor.check_planned(traj.end_time + 0.5) == []
    assert monitor.status().collisions == 0


@pytest.mark.parametrize("goal_id, stamp", [("", 0.0), ("", 0.2)])
def test_cancel_all_and_by_stamp(monitor, cell, goal_id, stamp):
    feed(monitor, cell.home, 0.0)
    monitor.on_goal("left_arm", left_goal(cell, [home_left(cell), CROSSING_LEFT], start=0.2), 0.1, "g1", 0.1)
    monitor.controllers.on_cancel("left_arm", 0.3, goal_id, stamp)
    assert monitor.controllers.trajectory("left_arm", 0.31) is None


def test_a_new_goal_replaces_the_old_one_from_its_start(monitor, cell):
    """JTC's replacement: the first goal runs until the second one's start, then the second one, bridged from the
    first one's moving state there."""
    feed(monitor, cell.home, 0.0)
    first = left_goal(cell, [home_left(cell), CROSSING_LEFT], start=0.2)
    running = monitor.on_goal("left_arm", first, 0.1, "g1")
    monitor.check_planned(0.3)
    # "Be back home 1 s after 0.5 s": a single point, reached from wherever the first goal has taken the arm then.
    back = Trajectory(cell.arm_joint_names("left_arm"), [1.0], [home_left(cell)], start_time=0.5)
    executed = monitor.on_goal("left_arm", back, 0.35, "g2")
    assert monitor.controllers.trajectory("left_arm", 0.34) is running
    assert monitor.controllers.trajectory("left_arm", 0.4) is executed
    first_state = lambda t: spline_state(first.start_time, first.times, first.positions, first.velocities,  # noqa
                                         first.accelerations, t)
    for t in (0.35, 0.4, 0.45, 0.5):  # still the first goal's motion, until the second start
        np.testing.assert_allclose(executed.sample(t), first_state(t)[0], atol=1e-9)
    q, qd, _ = executed.state(0.5)
    assert np.abs(first_state(0.5)[1]).max() > 0.1  # the arm moves at the switch ...
    np.testing.assert_allclose(qd, first_state(0.5)[1], atol=1e-9)  # ... and the bridge starts at its velocity
    np.testing.assert_allclose(executed.sample(1.5), home_left(cell), atol=1e-12)
    assert monitor.controllers.trajectory("left_arm", 1.6) is None


def test_a_collision_of_the_old_goal_before_the_new_start_is_seen(monitor, cell, oracle):
    """The second goal is sent early, for the end of the first (the commander's next motion while the current one
    runs): the first goal's collision, after the second goal arrived, is still a planned-motion event, and the two
    goals' motions are checked as one continuous motion."""
    feed(monitor, cell.home, 0.0)
    first = left_goal(cell, [home_left(cell), CROSSING_LEFT], start=0.2)
    second = left_goal(cell, [CROSSING_LEFT, home_left(cell)], start=first.end_time)
    colliding, episodes = grid_collisions(oracle, along(first, second), monitor.dense_step, second.end_time + 0.5)
    assert colliding[0] > 0.3 and episodes >= 1
    monitor.on_goal("left_arm", first, 0.1, "g1")
    monitor.on_goal("left_arm", second, 0.3, "g2")  # before the first collision
    events = monitor.check_planned(second.end_time + 0.5)
    assert len(events) == episodes
    assert events[0].time == pytest.approx(colliding[0], abs=1e-9)


def test_rejected_goal_never_replaced_the_running_one(monitor, cell, oracle):
    feed(monitor, cell.home, 0.0)
    traj = left_goal(cell, [home_left(cell), CROSSING_LEFT], start=0.2)
    monitor.on_goal("left_arm", traj, 0.1, "g1")
    monitor.on_goal("left_arm", left_goal(cell, [home_left(cell), home_left(cell)], start=0.3), 0.25, "bad")
    monitor.controllers.on_rejected("left_arm", "bad")
    expected = grid_collisions(oracle, along(traj), monitor.dense_step, traj.end_time)[1]
    assert len(monitor.check_planned(traj.end_time + 0.1)) == expected
    # A rejected goal alone is never sampled.
    monitor2 = SafetyMonitor(cell, log=Log())
    feed(monitor2, cell.home, 0.0)
    monitor2.on_goal("left_arm", traj, 0.1, "g1")
    monitor2.controllers.on_rejected("left_arm", "g1")
    assert monitor2.check_planned(traj.end_time + 0.1) == []


def test_goal_spliced_from_the_current_state(monitor, cell):
    """A single point 1 s after the start is reached from the current state (as the controllers do), so the
    collision happens along the way, not at the start."""
    feed(monitor, cell.home, 0.0)
    names = cell.arm_joint_names("left_arm")
    raw = Trajectory(names[::-1], [1.0], [CROSSING_LEFT[::-1]], start_time=0.5)  # any joint order
    spliced = monitor.on_goal("left_arm", raw, 0.1)
    assert spliced.joint_names == names
    np.testing.assert_allclose(spliced.sample(0.5), home_left(cell))
    np.testing.assert_allclose(spliced.sample(1.5), CROSSING_LEFT)
    events = monitor.check_planned(2.0)
    assert events and 0.8 < events[0].time < 1.5


def test_goal_started_in_the_past_bridges_from_now(monitor, cell):
    q = cell.home.copy()
    q[0] = 0.1
    feed(monitor, q, 1.0)
    traj = left_goal(cell, [home_left(cell), home_left(cell) + [0.5, 0, 0, 0, 0, 0]], start=0.5)
    spliced = monitor.on_goal("left_arm", traj, 1.0)
    np.testing.assert_allclose(spliced.sample(1.0), arm_q(cell, "left_arm", q), atol=1e-12)
    np.testing.assert_allclose(spliced.sample(spliced.end_time), traj.sample(traj.end_time))


def test_bad_goals_are_ignored(monitor, cell, log):
    feed(monitor, cell.home, 0.0)
    right = cell.time_parameterize("right_arm", [arm_q(cell, "right_arm", cell.home)] * 2, start_time=0.0)
    assert monitor.on_goal("left_arm", right, 0.1) is None
    old = left_goal(cell, [home_left(cell), CROSSING_LEFT], start=-5.0)
    assert monitor.on_goal("left_arm", old, 0.1) is None
    assert monitor.on_goal("no_arm", old, 0.1) is None
    assert len(log.of("warning", "ignoring a goal")) == 3
    assert monitor.check_planned(1.0) == []


def test_no_goal_means_no_planned_checks(monitor, cell):
    """Resting arms are the joint-state checks' business: a resting collision is not counted twice."""
    feed(monitor, cell.home, 0.0)
    feed(monitor, crossing(cell), 0.1)
    assert monitor.check_planned(0.5) == []
    assert monitor.status().collisions == 1


def test_one_arm_cell_has_infinite_arm_arm_distance(default_config, write_config, log):
    default_config["arms"] = default_config["arms"][:1]
    cell = Cell.load(write_config(default_config))
    monitor = SafetyMonitor(cell, log=log)
    assert monitor.on_joint_state(cell.joint_names, cell.home, 0.0) is None
    s = monitor.status()
    assert s.min_arm_arm_distance == math.inf and s.min_arm_arm_distance_ever == math.inf
    assert math.isfinite(s.min_arm_environment_distance)


def test_parameters_validated(cell, tmp_path):
    for bad in (0, -0.001, math.nan, math.inf, "x", 0.1):
        with pytest.raises(ValueError, match="dense_step"):
            SafetyMonitor(cell, dense_step=bad)
    with pytest.raises(SystemExit, match="does not exist"):
        load_cell(str(tmp_path / "missing.yaml"))
    bad = tmp_path / "bad.yaml"
    bad.write_text("arms: 3\n")
    with pytest.raises(SystemExit, match="bad.yaml"):
        load_cell(str(bad))
    assert load_cell().arms == ["left_arm", "right_arm"]


def test_arms_are_paired_at_the_same_instant_not_by_their_latest_messages(monitor, cell, oracle):
    """The right arm leaves as the left arm comes in; the right arm's message for that instant arrives after the
    left's. Pairing the latest messages would see the left arm in the right arm's old place; at the same instant
    they never meet."""
    right_away = np.array([0.8, -1.2, 1.0, -0.8, 1.2, 0.0])
    left_in = np.array([-0.203, -0.867, 0.152, -2.956, 2.821, -1.815])  # where the right arm is at home
    both = cell.home.copy()
    both[cell.arm_slice("left_arm")] = left_in
    assert not oracle.check(both)                     # left in, right at home: collide
    both[cell.arm_slice("right_arm")] = right_away
    assert oracle.check(both)                         # left in, right away: free
    right, left = cell.arm_joint_names("right_arm"), cell.arm_joint_names("left_arm")
    home_right = arm_q(cell, "right_arm", cell.home)
    events = [monitor.on_joint_state(right, home_right, 0.98), monitor.on_joint_state(left, home_left(cell), 0.98),
              monitor.on_joint_state(left, left_in, 1.00),   # before the right arm's message of 1.00
              monitor.on_joint_state(right, right_away, 1.00)]
    assert events == [None] * 4 and monitor.status().collisions == 0
    # A real collision at one instant is still seen.
    assert monitor.on_joint_state(right, home_right, 1.02) is None  # the left arm's 1.02 is not in yet
    assert monitor.on_joint_state(left, left_in, 1.02) is not None
    assert monitor.status().collisions == 1


def test_the_time_margin_is_how_soon_one_arm_came_where_the_other_had_been(monitor, cell):
    # The left arm leaves L_FRONT at t = 0; the right arm, starting at 0.6 s, moves into where it was: it never
    # touches it, but its bodies come to places the left arm's had left a moment before.
    left = cell.time_parameterize("left_arm", [L_FRONT, home_left(cell)], start_time=0.0)
    right = cell.time_parameterize("right_arm", [arm_q(cell, "right_arm", cell.home), R_INTO_L_FRONT], start_time=0.6)
    end = right.end_time + 0.5
    # The oracle, by brute force on a 5 ms grid: the least delay d <= 0.3 s such that one arm at t is where the other
    # was at t - d (the plain collision check of that composed state).
    grid = np.arange(0.0, end, 0.005)
    L, R = np.array([left.sample(t) for t in grid]), np.array([right.sample(t) for t in grid])
    true_margin = math.inf
    for k in range(len(grid)):
        assert cell.check(np.concatenate([L[k], R[k]]))  # never a collision at the same instant
        for back in range(1, 61):
            if k - back >= 0 and (not cell.check(np.concatenate([L[k - back], R[k]])) or
                                  not cell.check(np.concatenate([L[k], R[k - back]]))):
                true_margin = min(true_margin, back * 0.005)
                break
    assert 0.02 < true_margin < 0.25, true_margin  # the scenario shows a margin the witness can resolve
    # The monitor, fed joint states at 125 Hz.
    assert monitor.status().min_time_margin_ever == math.inf
    for t in np.arange(0.0, end, 0.008):
        feed(monitor, np.concatenate([left.sample(t), right.sample(t)]), t)
    assert monitor.collisions == 0
    # The witness compares states 20 ms apart: it cannot see a margin smaller than the true one, and sees it within
    # its resolution (plus the 8 ms between joint states).
    assert true_margin - 0.006 <= monitor.status().min_time_margin_ever <= true_margin + 0.03
    # Once both rest far apart in time, the latest margin is beyond the horizon again.
    assert monitor.status().min_time_margin == math.inf
