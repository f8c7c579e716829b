"""Tests of single-arm planning requests (multi_arm_planner.arm_planning, scripts/plan_arm) on the default cell.

Every trajectory is judged by an oracle that knows nothing of conservative advancement: the whole cell's state
(`Cell.check`, the other arms where the request parks them) sampled every 2 ms, and `Cell.check_limits`."""

import math
import pathlib
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from cell_poses import L_FRONT, R_INTO_L_FRONT
from multi_arm_planner import Trajectory
from multi_arm_planner import arm_planning
from multi_arm_planner.arm_planning import ArmPlan, plan_arm
from ompl_seed import seed_ompl

# Seeded at import, before any test plans, with test_motion.py's seed (the later seed wins when both are collected):
# the RRT-Connect and Rework searches draw the same numbers on every run.
seed_ompl(20240607)

ROOT = pathlib.Path(__file__).resolve().parents[2]
REQUESTS = ROOT / "test" / "fixtures" / "plan_requests"
ARM = "right_arm"
H = np.array([0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0])  # home, every arm
# A goal in front of the cell (test_motion.py's G): the straight move from H runs into the left arm at L_FRONT.
G = np.array([-0.654, -1.828, -1.761, 0.448, 0.654, 1.571])
# The left arm where the right arm's tool is at G: every IK solution of G's tool pose collides with it.
LEFT_ON_G = np.array([0.809, -1.543, 1.529, 0.014, 0.809, -1.57])
# The left arm where the nearest IK solution of G's tool pose (not G) collides with it, and G does not.
LEFT_ON_NEAREST = np.array([0.174, -1.907, 1.516, -0.699, -0.751, 2.573])
FOLDED = np.array([0.0, -math.pi / 2, math.pi, 0.0, 0.0, 0.0])  # elbow folded onto the upper arm
# Halfway along the straight move H -> G the right arm's tool is here (the fixture right_arm_around_sphere.yaml).
SPHERE_CENTRE = [-0.0102, 0.2858, 0.8302]
SPHERE_RADIUS = 0.08
ORACLE_STEP = 0.002  # s
BUDGET = 5.0  # s: generous for a loaded machine; an unloaded plan takes milliseconds


def translation(xyz):
    pose = np.eye(4)
    pose[:3, 3] = xyz
    return pose


def cell_state(cell, arms):
    """The full cell state with {arm: joints} set, the other arms at home."""
    state = cell.home.copy()
    for arm, q in arms.items():
        state[cell.arm_slice(arm)] = q
    return state


def assert_free_every_sample(cell, trajectory, others=None):
    """Every 2 ms, and at the end, the cell state with the planned arm on `trajectory` is valid."""
    times = trajectory.start_time + np.append(np.arange(0.0, trajectory.duration, ORACLE_STEP), trajectory.duration)
    states = np.tile(cell_state(cell, others or {}), (len(times), 1))
    states[:, cell.arm_slice(ARM)] = trajectory.states(times)[0]
    valid = cell.check_many(states)
    assert valid.all(), f"in collision at t = {times[~valid][:5]} s"


def assert_certified_answer(cell, plan, start, others=None):
    """What every successful ArmPlan must be: at rest at `start` at t = 0, at rest at its goal joints at the end,
    within the limits and free at every sample."""
    assert isinstance(plan, ArmPlan)
    assert plan.success and plan.error == "", plan.error
    trajectory = plan.trajectory
    assert trajectory.joint_names == cell.arm_joint_names(ARM)
    assert trajectory.start_time == 0.0 and trajectory.times[0] == 0.0
    np.testing.assert_allclose(trajectory.positions[0], start, atol=1e-12)
    np.testing.assert_allclose(trajectory.positions[-1], plan.goal_joints, atol=1e-12)
    for end in (0, -1):
        np.testing.assert_allclose(trajectory.velocities[end], 0.0, atol=1e-12)
        np.testing.assert_allclose(trajectory.accelerations[end], 0.0, atol=1e-12)
    np.testing.assert_allclose(plan.path[0], start, atol=1e-12)
    np.testing.assert_allclose(plan.path[-1], plan.goal_joints, atol=1e-12)
    assert cell.check_limits(ARM, trajectory) == ""
    assert_free_every_sample(cell, trajectory, others)


def timed_plan(*args, **kwargs):
    """plan_arm, and the wall time around it."""
    began = time.perf_counter()
    plan = plan_arm(*args, **kwargs)
    return plan, time.perf_counter() - began


# --- goals ------------------------------------------------------------------------------------------------------
def test_joint_goal_is_reached_by_a_certified_trajectory(cell):
    plan, wall = timed_plan(cell, ARM, H, G, budget=BUDGET)
    assert_certified_answer(cell, plan, H)
    np.testing.assert_allclose(plan.goal_joints, G, atol=1e-12)
    assert len(plan.path) == 2  # nothing in the way: the straight move
    assert 0.0 < plan.planning_time <= wall


def test_pose_goal_ends_at_the_pose(cell):
    pose = cell.fk(ARM, G)
    plan = plan_arm(cell, ARM, H, pose, budget=BUDGET)
    assert_certified_answer(cell, plan, H)
    reached = cell.fk(ARM, plan.trajectory.positions[-1])
    assert np.linalg.norm(reached[:3, 3] - pose[:3, 3]) < 1e-6  # m
    assert np.linalg.norm(reached[:3, :3].T @ pose[:3, :3] - np.eye(3)) < 1e-6


def test_pose_goal_takes_another_ik_solution_when_a_parked_arm_stands_at_the_nearest(cell):
    pose = cell.fk(ARM, G)
    others = {"left_arm": LEFT_ON_NEAREST}
    nearest = cell.naive_plan(ARM, H, pose).goal
    assert not cell.check(cell_state(cell, {**others, ARM: nearest}))
    assert cell.check(cell_state(cell, {**others, ARM: G}))
    plan = plan_arm(cell, ARM, H, pose, others=others, budget=BUDGET)
    assert_certified_answer(cell, plan, H, others)
    assert np.abs(plan.goal_joints - nearest).max() > 0.1
    np.testing.assert_allclose(cell.fk(ARM, plan.goal_joints), pose, atol=1e-6)


# --- in the way -------------------------------------------------------------------------------------------------
def test_an_obstacle_on_the_straight_move_is_avoided(fresh_cell):
    fresh_cell.add_object("blocker", "sphere", [SPHERE_RADIUS], translation(SPHERE_CENTRE))
    assert not fresh_cell.check_segment(cell_state(fresh_cell, {ARM: H}), cell_state(fresh_cell, {ARM: G}))
    plan = plan_arm(fresh_cell, ARM, H, G, budget=BUDGET)
    assert_certified_answer(fresh_cell, plan, H)
    assert len(plan.path) > 2


@pytest.mark.parametrize("stop_at_waypoints", [False, True])
def test_a_parked_arm_in_the_way_is_avoided(cell, stop_at_waypoints):
    others = {"left_arm": L_FRONT}
    assert not cell.check_segment(cell_state(cell, {**others, ARM: H}), cell_state(cell, {**others, ARM: G}))
    plan = plan_arm(cell, ARM, H, G, others=others, budget=BUDGET, stop_at_waypoints=stop_at_waypoints)
    assert_certified_answer(cell, plan, H, others)
    np.testing.assert_allclose(plan.goal_joints, G, atol=1e-12)
    assert len(plan.path) > 2
    if stop_at_waypoints:  # it rests at every waypoint of its path, in order
        np.testing.assert_allclose(plan.trajectory.positions[plan.trajectory.rest_points()], plan.path, atol=1e-12)


# --- refusals ---------------------------------------------------------------------------------------------------
def rotation_scaled_pose():
    pose = np.eye(4)
    pose[0, 0] = 2.0
    return pose


REFUSALS = [
    ("unknown_arm", dict(arm="middle_arm"), "invalid_request", "unknown arm 'middle_arm'"),
    ("short_start", dict(start=H[:5]), "invalid_request", "start must hold the 6 joints"),
    ("nan_start", dict(start=np.r_[np.nan, H[1:]]), "invalid_request", "start must be finite"),
    ("long_goal", dict(goal=np.r_[G, 0.0]), "invalid_request", "goal must hold the 6 joints"),
    ("infinite_goal", dict(goal=np.r_[G[:5], np.inf]), "invalid_request", "goal must be finite"),
    ("goal_3x3", dict(goal=np.eye(3)), "invalid_request", "4x4 tool pose"),
    ("nan_pose", dict(goal=np.full((4, 4), np.nan)), "invalid_request", "finite"),
    ("pose_not_a_rotation", dict(goal=rotation_scaled_pose()), "invalid_request", "rotation"),
    ("unknown_planner", dict(planner="prm"), "invalid_request", "unknown planner 'prm'"),
    ("zero_budget", dict(budget=0.0), "invalid_request", "budget must be a positive number"),
    ("nan_budget", dict(budget=math.nan), "invalid_request", "budget must be a positive number"),
    ("text_budget", dict(budget="1"), "invalid_request", "budget must be a positive number"),
    ("others_not_a_mapping", dict(others=[H]), "invalid_request", "others must map arm names to joints"),
    ("others_unknown_arm", dict(others={"middle_arm": H}), "invalid_request", "unknown arm(s) 'middle_arm'"),
    ("others_planned_arm", dict(others={ARM: H}), "invalid_request", "must not hold the planned arm"),
    ("others_short", dict(others={"left_arm": H[:3]}), "invalid_request", "others['left_arm'] must hold the 6"),
    ("others_nan", dict(others={"left_arm": np.r_[H[:5], np.nan]}), "invalid_request", "must be finite"),
    ("others_outside_limits", dict(others={"left_arm": np.r_[H[:5], 4.0]}), "invalid_request", "outside the limits"),
    ("start_outside_limits", dict(start=np.r_[H[:5], 4.0]), "start_invalid", "right_wrist_3_joint = 4 outside"),
    ("start_self_collision", dict(start=FOLDED), "start_invalid", "in collision (right_"),
    ("start_in_parked_arm", dict(start=R_INTO_L_FRONT, others={"left_arm": L_FRONT}), "start_invalid", "left_"),
    ("goal_outside_limits", dict(goal=np.r_[G[:5], -4.0]), "outside_limits", "right_wrist_3_joint = -4 outside"),
    ("goal_in_the_ground", dict(goal=np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])), "goal_in_collision", "collide"),
    ("goal_in_parked_arm", dict(others={"left_arm": LEFT_ON_G}), "goal_in_collision", "left_"),
    ("pose_unreachable", dict(goal=translation([2.5, 0.0, 0.5])), "unreachable", "out of reach"),
    ("pose_in_the_ground", dict(goal=translation([0.55, 0.0, -0.5])), "goal_in_collision", "collide"),
    ("pose_in_parked_arm", dict(goal="pose of G", others={"left_arm": LEFT_ON_G}), "goal_in_collision", "left_"),
]


@pytest.mark.parametrize("change, code, says", [r[1:] for r in REFUSALS], ids=[r[0] for r in REFUSALS])
def test_bad_requests_are_refused_saying_why(cell, change, code, says):
    request = dict(arm=ARM, start=H, goal=G, budget=BUDGET)
    request.update(change)
    if isinstance(request["goal"], str):
        request["goal"] = cell.fk(ARM, G)
    plan, wall = timed_plan(cell, **request)
    assert not plan.success
    assert plan.error.startswith(code + ": ") and says in plan.error, plan.error
    assert plan.trajectory is None and plan.goal_joints is None and plan.path is None
    assert 0.0 < plan.planning_time <= wall


# --- request files and the script -------------------------------------------------------------------------------
def write_request(tmp_path, request):
    path = tmp_path / "request.yaml"
    path.write_text(yaml.safe_dump(request))
    return str(path)


def test_load_request_reads_both_pose_forms_and_the_obstacles(tmp_path):
    # A tool pointing down (roll pi about x): the quaternion [1, 0, 0, 0].
    base = {"arm": ARM, "start": H.tolist(), "others": {"left_arm": H.tolist()}, "planner": "rrt", "budget": 0.5}
    cell, by_rpy = arm_planning.load_request(write_request(tmp_path, {
        **base, "goal_pose": {"xyz": [0.4, 0.3, 0.3], "rpy": [math.pi, 0.0, 0.0]},
        "objects": [{"name": "post", "type": "box", "dimensions": [0.1, 0.1, 0.6], "xyz": [0.5, 0.3, 0.3]}]}))
    _, by_quaternion = arm_planning.load_request(write_request(tmp_path, {
        **base, "goal_pose": {"position": [0.4, 0.3, 0.3], "orientation": [1.0, 0.0, 0.0, 0.0]}}))
    expected = np.diag([1.0, -1.0, -1.0, 1.0])
    expected[:3, 3] = [0.4, 0.3, 0.3]
    for arguments in (by_rpy, by_quaternion):
        np.testing.assert_allclose(arguments.pop("goal"), expected, atol=1e-12)
        assert arguments == {"arm": ARM, "start": H.tolist(), "others": {"left_arm": H.tolist()}, "planner": "rrt",
                             "budget": 0.5}
    post = next(o for o in cell.objects() if o["name"] == "post")
    assert post["type"] == "box" and post["dimensions"] == [0.1, 0.1, 0.6]
    np.testing.assert_allclose(post["pose"], translation([0.5, 0.3, 0.3]), atol=1e-12)


BAD_REQUESTS = [
    ("not_a_mapping", [1, 2], "must be a mapping"),
    ("unknown_key", {"arm": ARM, "start": [0] * 6, "goal": [0] * 6, "speed": 2}, "unknown key(s) speed"),
    ("no_goal", {"arm": ARM, "start": [0] * 6}, "one of goal, goal_pose"),
    ("two_goals", {"arm": ARM, "start": [0] * 6, "goal": [0] * 6, "goal_pose": {"xyz": [0] * 3, "rpy": [0] * 3}},
     "one of goal, goal_pose"),
    ("pose_keys", {"arm": ARM, "start": [0] * 6, "goal_pose": {"xyz": [0] * 3}}, "goal_pose must be"),
    ("quaternion_not_unit", {"arm": ARM, "start": [0] * 6,
                             "goal_pose": {"position": [0] * 3, "orientation": [0, 0, 0, 2]}}, "unit quaternion"),
    ("short_rpy", {"arm": ARM, "start": [0] * 6, "goal_pose": {"xyz": [0] * 3, "rpy": [0, 0]}}, "goal_pose.rpy"),
    ("object_keys", {"arm": ARM, "start": [0] * 6, "goal": [0] * 6, "objects": [{"name": "a", "type": "box"}]},
     "objects[0] needs"),
    ("object_shape", {"arm": ARM, "start": [0] * 6, "goal": [0] * 6,
                      "objects": [{"name": "a", "type": "blob", "dimensions": [1], "xyz": [0, 0, 2]}]}, "blob"),
    ("missing_config", {"config": "no_such_cell.yaml", "arm": ARM, "start": [0] * 6, "goal": [0] * 6},
     "does not exist"),
]


@pytest.mark.parametrize("request_data, says", [r[1:] for r in BAD_REQUESTS], ids=[r[0] for r in BAD_REQUESTS])
def test_load_request_rejects_malformed_files(tmp_path, request_data, says):
    with pytest.raises(ValueError, match=re.escape(says)):
        arm_planning.load_request(write_request(tmp_path, request_data))


# MoveIt's .scene text (multi_arm_planner.scene_import): one box, 0.2 m wide, 0.6 m above the right arm's base.
CRATE_SCENE = """crate_scene
* crate
0 0 0
0 0 0 1
1
box
0.2 0.2 0.2
0.25 0.0 0.625
0 0 0 1
0 0 0 0
0
.
"""


def test_load_request_loads_a_scene_file_relative_to_the_request(tmp_path):
    (tmp_path / "crate.scene").write_text(CRATE_SCENE)
    cell, _ = arm_planning.load_request(write_request(tmp_path, {"arm": ARM, "start": H.tolist(), "goal": G.tolist(),
                                                                 "scene": "crate.scene"}))
    crate = next(o for o in cell.objects() if o["name"] == "crate")
    assert crate["type"] == "box" and crate["dimensions"] == [0.2, 0.2, 0.2]
    np.testing.assert_allclose(crate["pose"], translation([0.25, 0.0, 0.625]), atol=1e-12)


def run_plan_arm(*args):
    return subprocess.run([sys.executable, str(ROOT / "scripts" / "plan_arm"), *map(str, args)],
                          capture_output=True, text=True, timeout=60)


def test_script_plans_a_request_and_writes_the_trajectory(tmp_path, fresh_cell):
    output = tmp_path / "trajectory.yaml"
    run = run_plan_arm(REQUESTS / "right_arm_around_sphere.yaml", "--output", output)
    assert run.returncode == 0, run.stderr
    printed = yaml.safe_load(run.stdout)
    assert printed["success"] is True and printed["planning_time_ms"] > 0.0 and printed["waypoints"] > 2
    written = yaml.safe_load(output.read_text())
    points = written["points"]
    assert printed["points"] == len(points)
    trajectory = Trajectory(written["joint_names"], [p["time_from_start"] for p in points],
                            [p["positions"] for p in points], 0.0, [p["velocities"] for p in points],
                            [p["accelerations"] for p in points])
    assert trajectory.duration == pytest.approx(printed["duration_s"], abs=1e-4)
    np.testing.assert_allclose(trajectory.positions[[0, -1]], [H, G], atol=1e-9)
    fresh_cell.add_object("blocker", "sphere", [SPHERE_RADIUS], translation(SPHERE_CENTRE))
    assert fresh_cell.check_limits(ARM, trajectory) == ""
    assert_free_every_sample(fresh_cell, trajectory)


def test_script_fails_with_the_error_on_stderr(tmp_path):
    output = tmp_path / "trajectory.yaml"
    run = run_plan_arm(REQUESTS / "unreachable_pose.yaml", "--output", output)
    assert run.returncode != 0
    assert "unreachable: the pose is out of reach of right_arm" in run.stderr
    assert yaml.safe_load(run.stdout)["success"] is False
    assert not output.exists()
