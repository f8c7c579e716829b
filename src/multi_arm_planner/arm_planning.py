"""Single-arm planning requests, the way benchmark suites (MotionBenchMaker, VAMP's) drive a planner: one arm of a
loaded cell from a start joint state to a goal joint state or tool pose, the other arms parked, answered with a
certified, time-parameterised trajectory and the wall time it took.

    from multi_arm_planner import Cell
    from multi_arm_planner.arm_planning import plan_arm
    plan = plan_arm(Cell.load(), "right_arm", start, goal, others={"left_arm": left_joints})

No new planner: the GroupCommander's naive plan (straight, else RRT-Connect; the other arms ignored), kept when the
core certifies it among the parked arms, else the paper's Rework among them. `load_request` reads the request files
of `scripts/plan_arm`. ROS-free."""

import collections.abc
import dataclasses
import math
import numbers
import os
import time

import numpy as np
import yaml

from . import cell_config
from .cell import Cell
from . import scene_import
from .demo_scenario import PLANNERS, _vector as vector, pose_matrix
from .goal_input import UNIT_TOLERANCE, _matrix as quaternion_pose
from .planner import REWORK_REFINE
from .state_checker import StateChecker
from .trajectory import Trajectory

# Trajectories this much shorter than the one that stops at every waypoint are worth their certification.
SHORTER_BY = 1e-6  # s


@dataclasses.dataclass
class ArmPlan:
    """The answer to one request.

    success: a trajectory was found. error: '' on success, else '<code>: <what is wrong>', code one of
    invalid_request, start_invalid, unreachable, outside_limits, goal_in_collision, no_path.
    trajectory: the arm's Trajectory, starting at rest at `start` at t = 0 and ending at rest at `goal_joints`,
    within every joint limit (Cell.check_limits) and certified collision free at every instant — of the arm
    itself, the environment and the other arms where they are parked (StateChecker.is_trajectory_valid); None on
    failure. planning_time: wall-clock seconds of the whole call. goal_joints: the goal configuration reached (the
    IK solution chosen for a pose goal). path: the joint-space waypoints, an (N, joints) array from start to goal;
    with stop_at_waypoints=False the trajectory passes near the inner ones rather than through them."""
    success: bool
    error: str
    trajectory: Trajectory = None
    planning_time: float = 0.0
    goal_joints: np.ndarray = None
    path: np.ndarray = None


def plan_arm(cell, arm, start, goal, others=None, planner="birrt", budget=1.0, stop_at_waypoints=False):
    """Plans `arm` of `cell` from `start` (its joints, at rest) to `goal`: its goal joints, or a 4x4 tool pose in the
    cell frame (reached at the IK solution the naive plan picks, else the nearest one free of the other arms).
    `others` ({arm: joints}) says where other arms stand; those not in it stay at home. The naive plan is kept when
    certified among them, else Rework plans among them with `planner` (rrt, rrt_star, birrt, birrt_star) in what is
    left of `budget` seconds, refining its answer as the Planner does. stop_at_waypoints=False: the moves overlap at
    the corners of the path when that arrives sooner and is certified too. Returns an ArmPlan; a bad request is one
    with success False, not an exception (environment edits go to `cell` before the call: Cell.add_object)."""
    began = time.perf_counter()

    def refused(error):
        return ArmPlan(False, error, planning_time=time.perf_counter() - began)

    try:
        start, goal, parked = _validated(cell, arm, start, goal, others, planner, budget)
        checker = StateChecker.of_world(cell, parked, planned_arm=arm)  # the core checks the parked joints
        if not checker.is_valid(arm, start, 0.0):
            return refused(f"start_invalid: the start is {_why_not_free(cell, arm, start, parked)}")
        outside = _outside_limits(cell, arm, goal) if goal.ndim == 1 else ""
        if outside:
            return refused(f"outside_limits: the goal has {outside}")
        naive = cell.naive_plan(arm, start, goal, 0.0, budget)  # the core checks a pose goal
    except ValueError as e:
        return refused(f"invalid_request: {e}")
    if not naive.success:
        return refused(f"{naive.error}: {naive.reason}")
    if _certified(cell, checker, arm, naive.trajectory):
        trajectory = naive.trajectory
    else:  # in the way of (or into) a parked arm: the naive plan ignores the others
        candidates = [goal] if goal.ndim == 1 else [naive.goal] + list(cell.ik(arm, goal, seed=start))
        goal_joints = next((q for q in candidates if checker.is_valid(arm, q, 0.0)), None)
        if goal_joints is None:
            return refused(f"goal_in_collision: the goal is {_why_not_free(cell, arm, candidates[0], parked)}")
        left = budget - (time.perf_counter() - began)
        if left <= 0.0:
            return refused(f"no_path: the naive plan, not free of the other arms, spent the {budget} s budget")
        # Certified by the core before it returns; the quickest of its runs within REWORK_REFINE, as the Planner's.
        rework = checker.rework(arm, start, 0.0, goal_joints, planner, left, refine=min(REWORK_REFINE, 0.5 * left))
        if not rework.success:
            return refused(f"no_path: {rework.reason}")
        trajectory = rework.trajectory
    path = trajectory.positions[trajectory.rest_points()]
    if not stop_at_waypoints:
        trajectory = _without_stops(cell, checker, arm, trajectory, path)
    return ArmPlan(True, "", trajectory, time.perf_counter() - began, trajectory.positions[-1], path)


def _validated(cell, arm, start, goal, others, planner, budget):
    """(start, goal, {other arm: joints}) as arrays; ValueError saying what is wrong with the request."""
    if arm not in cell.arms:
        raise ValueError(f"unknown arm {arm!r} (known: {', '.join(cell.arms)})")
    if planner not in PLANNERS:
        raise ValueError(f"unknown planner {planner!r} (expected {', '.join(PLANNERS)})")
    if isinstance(budget, bool) or not isinstance(budget, numbers.Real) or not 0.0 < budget < math.inf:
        raise ValueError(f"budget must be a positive number of seconds, got {budget!r}")
    others = {} if others is None else others
    if not isinstance(others, collections.abc.Mapping):
        raise ValueError(f"others must map arm names to joints, got {type(others).__name__}")
    if arm in others:
        raise ValueError(f"others must not hold the planned arm {arm!r}")
    unknown = [name for name in others if name not in cell.arms]
    if unknown:
        raise ValueError(f"others: unknown arm(s) {', '.join(map(repr, unknown))} (known: {', '.join(cell.arms)})")
    parked = {name: _joints(cell, name, q, f"others[{name!r}]") for name, q in others.items()}
    goal = np.asarray(goal, dtype=float)
    if goal.ndim == 1:
        goal = _joints(cell, arm, goal, "goal")
    elif goal.shape != (4, 4):
        raise ValueError(f"goal must be the arm's joints or a 4x4 tool pose, got shape {goal.shape}")
    return _joints(cell, arm, start, "start"), goal, parked


def _joints(cell, arm, values, what):
    q = np.asarray(values, dtype=float)
    count = len(cell.arm_joint_names(arm))
    if q.shape != (count,):
        raise ValueError(f"{what} must hold the {count} joints of {arm}, got shape {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"{what} must be finite, got {q.tolist()}")
    return q


def _certified(cell, checker, arm, trajectory):
    """Within the limits and free at every instant, certified by conservative advancement in the checker's world."""
    return cell.check_limits(arm, trajectory) == "" and checker.is_trajectory_valid(arm, trajectory)


def _why_not_free(cell, arm, q_arm, parked):
    """What makes `arm` at q_arm invalid with the others at `parked` (else home): the limits, or its contacts."""
    outside = _outside_limits(cell, arm, q_arm)
    if outside:
        return f"outside the joint limits: {outside}"
    state = cell.home.copy()
    for name, q in {**parked, arm: q_arm}.items():
        state[cell.arm_slice(name)] = q
    # One entry per pair of links (a link has several primitives), the planned arm's pairs only.
    contacts = list(dict.fromkeys(f"{c['body_a']} - {c['body_b']}" for c in cell.check_contacts(state)["contacts"]
                                  if arm in (cell.arm_of_body(c["body_a"]), cell.arm_of_body(c["body_b"]))))
    return f"in collision ({', '.join(contacts) or 'within the motion clearance of a contact'})"


def _outside_limits(cell, arm, q_arm):
    """'' when q_arm is within `arm`'s position limits, else which joints are not."""
    return ", ".join(f"{name} = {q:.6g} outside [{lower:.6g}, {upper:.6g}]"
                     for name, q, (lower, upper, *_) in zip(cell.arm_joint_names(arm), q_arm, cell.joint_limits(arm))
                     if not lower <= q <= upper)


def _without_stops(cell, checker, arm, trajectory, path):
    """The path without stopping at its inner waypoints when that arrives sooner and is certified, else
    `trajectory` (the corners are cut: the blended motion is not the one certified before)."""
    if len(path) < 3:
        return trajectory
    for smooth in cell.timings_without_stops(arm, path, trajectory.start_time):
        if smooth.duration < trajectory.duration - SHORTER_BY and _certified(cell, checker, arm, smooth):
            return smooth
    return trajectory


# --- request files (scripts/plan_arm) ---------------------------------------------------------------------------
REQUEST_KEYS = {"config", "scene", "arm", "start", "goal", "goal_pose", "others", "planner", "budget",
                "stop_at_waypoints", "objects"}


def load_request(path):
    """(cell, keyword arguments of plan_arm) of a request file:

        config: cells/my_cell.yaml      # optional, default the package's config/two_arms.yaml
        scene: scenes/shelf.scene       # optional, read by multi_arm_planner.scene_import
        arm: right_arm
        start: [0, -1.5708, 0, 0, 0, 0]
        goal: [-0.654, -1.828, -1.761, 0.448, 0.654, 1.571]    # or goal_pose: {xyz, rpy} / {position, orientation}
        others: {left_arm: [...]}       # optional, the rest at home
        planner: birrt                  # optional, as budget (s) and stop_at_waypoints
        objects:                        # optional obstacles, type and dimensions as Cell.add_object takes them
          - {name: post, type: box, dimensions: [0.1, 0.1, 0.6], xyz: [0.5, 0.3, 0.3], rpy: [0, 0, 0]}

    Relative paths are taken from the request file's directory; an orientation is a quaternion [x, y, z, w].
    ValueError saying what is wrong: the file's structure here, the values' by plan_arm."""
    with open(path) as f:
        try:
            request = yaml.safe_load(f)
        except yaml.YAMLError as e:
            raise ValueError(f"not valid YAML: {e}") from None
    if not isinstance(request, dict):
        raise ValueError("a request must be a mapping")
    unknown = sorted(set(request) - REQUEST_KEYS)
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(unknown)} (allowed: {', '.join(sorted(REQUEST_KEYS))})")
    if "arm" not in request or "start" not in request or ("goal" in request) == ("goal_pose" in request):
        raise ValueError("a request needs arm, start and one of goal, goal_pose")
    here = os.path.dirname(os.path.abspath(path))
    cell = Cell.load(os.path.join(here, request.get("config", cell_config.DEFAULT_CONFIG)))
    if "scene" in request:
        scene_import.apply_to_cell(cell, scene_import.load_scene_file(os.path.join(here, request["scene"])))
    for k, entry in enumerate(request.get("objects") or []):
        if not isinstance(entry, dict) or not {"name", "type", "dimensions", "xyz"} <= set(entry):
            raise ValueError(f"objects[{k}] needs name, type, dimensions, xyz (and optionally rpy)")
        where = f"objects[{k}]"
        cell.add_object(entry["name"], entry["type"], entry["dimensions"],
                        pose_matrix(vector(entry["xyz"], 3, where + ".xyz"),
                                    vector(entry.get("rpy", [0.0, 0.0, 0.0]), 3, where + ".rpy")))
    goal = request["goal"] if "goal" in request else _pose(request["goal_pose"])
    arguments = {"arm": request["arm"], "start": request["start"], "goal": goal, "others": request.get("others")}
    arguments.update({k: request[k] for k in ("planner", "budget", "stop_at_waypoints") if k in request})
    return cell, arguments


def _pose(entry):
    """The 4x4 of a goal_pose entry: {xyz, rpy} (URDF's roll-pitch-yaw) or {position, orientation: [x, y, z, w]}."""
    if isinstance(entry, dict) and set(entry) == {"xyz", "rpy"}:
        return pose_matrix(vector(entry["xyz"], 3, "goal_pose.xyz"), vector(entry["rpy"], 3, "goal_pose.rpy"))
    if isinstance(entry, dict) and set(entry) == {"position", "orientation"}:
        quaternion = vector(entry["orientation"], 4, "goal_pose.orientation")
        if not abs(np.linalg.norm(quaternion) - 1.0) <= UNIT_TOLERANCE:
            raise ValueError(f"goal_pose.orientation must be a unit quaternion [x, y, z, w], got {quaternion}")
        return quaternion_pose(*vector(entry["position"], 3, "goal_pose.position"), *quaternion)
    raise ValueError(f"goal_pose must be {{xyz, rpy}} or {{position, orientation}}, got {entry!r}")


def trajectory_to_dict(trajectory):
    """The trajectory as plain data (trajectory_msgs/JointTrajectory's fields, times from its start)."""
    return {"joint_names": list(trajectory.joint_names),
            "points": [{"positions": q.tolist(), "velocities": qd.tolist(), "accelerations": qdd.tolist(),
                        "time_from_start": float(t)}
                       for t, q, qd, qdd in zip(trajectory.times, trajectory.positions, trajectory.velocities,
                                                trajectory.accelerations)]}


def summary(plan):
    """What scripts/plan_arm prints: success, planning time, duration and size of the answer."""
    lines = [f"success: {plan.success}", f"planning_time_ms: {plan.planning_time * 1e3:.3f}"]
    if plan.success:
        lines += [f"duration_s: {plan.trajectory.duration:.4f}", f"waypoints: {len(plan.path)}",
                  f"points: {len(plan.trajectory)}"]
    return "\n".join(lines)
