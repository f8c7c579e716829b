"""Bad GoalPose input gets a clear reason; near-unit quaternions are normalised; the cell frame in its spellings and
tf frames; tool points inside the environment or below the ground; a flood of rejections summarised in the log."""

import math

import numpy as np
import pytest

from multi_arm_planner.goal_input import RejectionLog, pose_from_goal, quaternion_from_matrix
from multi_arm_planner.goal_queue import GoalQueue
from multi_arm_planner.msg import GoalPose

ARMS = ["left_arm", "right_arm"]


def goal(x=0.1, y=0.4, z=0.5, q=(0.0, 0.0, 0.0, 1.0), frame="world", assign=""):
    g = GoalPose()
    g.pose.header.frame_id = frame
    g.pose.pose.position.x, g.pose.pose.position.y, g.pose.pose.position.z = x, y, z
    o = g.pose.pose.orientation
    o.x, o.y, o.z, o.w = q
    g.assign_to = assign
    return g


@pytest.mark.parametrize("msg,reason", [
    (goal(x=float("nan")), "NaN or infinite"),
    (goal(z=float("inf")), "NaN or infinite"),
    (goal(q=(0, 0, 0, 0)), "zero quaternion"),
    (goal(q=(0, 0, 0, 2.0)), "norm 2"),
    (goal(frame="base_link"), "unknown frame_id 'base_link'"),
    (goal(assign="middle_arm"), "unknown assign_to 'middle_arm'"),
])
def test_bad_goals_are_rejected_with_a_reason(msg, reason):
    pose, _, why = pose_from_goal(msg, "world", ARMS)
    assert pose is None and reason in why


@pytest.mark.parametrize("frame", ["world", "/world", ""])
def test_cell_frame_spellings_are_accepted(frame):
    pose, _, why = pose_from_goal(goal(frame=frame, assign="right_arm"), "world", ARMS)
    assert why == "" and pose[:3, 3] == pytest.approx([0.1, 0.4, 0.5])


def test_near_unit_quaternion_is_normalised_and_round_trips():
    s = math.sqrt(0.5) * 1.0004
    pose, _, why = pose_from_goal(goal(q=(s, 0.0, 0.0, s)), "world", ARMS)
    assert why == ""
    r = pose[:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    x, y, z, w = quaternion_from_matrix(r)
    assert (x, y, z, w) == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)), abs=1e-12)


def test_tf_frames_resolve_through_the_callback():
    shift = np.eye(4)
    shift[:3, 3] = [1.0, 0.0, 0.0]
    pose, _, why = pose_from_goal(goal(frame="left_base_link"), "world", ARMS,
                               resolve_frame=lambda f: shift if f == "left_base_link" else None)
    assert why == "" and pose[0, 3] == pytest.approx(1.1)


def test_an_empty_pose_stamped_is_rejected_for_its_zero_quaternion():
    pose, _, why = pose_from_goal(GoalPose(), "world", ARMS)
    assert pose is None and why == "pose orientation is a zero quaternion"


@pytest.mark.parametrize("q,reason", [
    ((0.0, 0.0, 0.0, 0.5), "norm 0.5"),
    ((0.0, 0.0, 0.0, 1.002), "norm 1.002"),
    ((0.0, float("inf"), 0.0, 1.0), "NaN or infinite"),
    ((float("nan"), 0.0, 0.0, 1.0), "NaN or infinite"),
])
def test_quaternions_far_from_unit_or_not_finite_are_rejected(q, reason):
    pose, _, why = pose_from_goal(goal(q=q), "world", ARMS)
    assert pose is None and reason in why


def test_a_frame_tf_cannot_resolve_is_rejected():
    pose, _, why = pose_from_goal(goal(frame="/nowhere"), "world", ARMS, resolve_frame=lambda f: None)
    assert pose is None and "unknown frame_id '/nowhere'" in why


def test_the_leading_slash_is_stripped_before_asking_tf():
    asked = []
    pose, _, why = pose_from_goal(goal(frame="/left_base_link"), "world", ARMS,
                               resolve_frame=lambda f: asked.append(f) or np.eye(4))
    assert why == "" and asked == ["left_base_link"]


@pytest.fixture(scope="module")
def placement(cell):
    return cell.placement_error


# The default cell's ground is the box 'ground' (2 x 2 x 0.02 m centred at z = -0.025): its top face, z = -0.015.
@pytest.mark.parametrize("xyz,reason", [
    ((0.0, 0.0, 0.01), "lies inside the environment object 'base_box'"),
    ((0.3, -0.1, 0.02), "lies inside the environment object 'base_box'"),
    ((0.0, 0.6, -0.02), "lies inside the environment object 'ground'"),
    ((0.0, 0.6, -0.05), "is below the ground (z < -0.015)"),
    ((5.0, 0.0, -1.0), "is below the ground (z < -0.015)"),
    ((5.0, 0.0, -0.016), "is below the ground (z < -0.015)"),
])
def test_tool_points_inside_the_environment_or_below_the_ground_are_rejected(placement, xyz, reason):
    pose, _, why = pose_from_goal(goal(*xyz), "world", ARMS, placement=placement)
    assert pose is None and reason in why


@pytest.mark.parametrize("xyz", [(0.0, 0.0, 0.03), (0.36, 0.0, 0.01), (0.0, 0.6, 0.0), (0.1, 0.4, 0.5),
                                 (0.0, 0.6, -0.014), (5.0, 0.0, -0.014)])
def test_tool_points_next_to_the_environment_are_accepted(placement, xyz):
    pose, _, why = pose_from_goal(goal(*xyz), "world", ARMS, placement=placement)
    assert why == "" and pose[:3, 3] == pytest.approx(xyz)


def test_the_tool_point_is_checked_in_the_cell_frame_after_tf(placement):
    down = np.eye(4)
    down[:3, 3] = [0.0, 0.0, -0.49]  # the goal's (0.1, 0.4, 0.5) in this frame is 1 cm above z = 0 in world
    pose, _, why = pose_from_goal(goal(frame="lowered"), "world", ARMS, resolve_frame=lambda f: down,
                               placement=placement)
    assert why == "" and pose[2, 3] == pytest.approx(0.01)
    down[2, 3] = -0.56  # 6 cm below z = 0: under the ground box
    pose, _, why = pose_from_goal(goal(frame="lowered"), "world", ARMS, resolve_frame=lambda f: down,
                               placement=placement)
    assert pose is None and "below the ground" in why


def test_environment_shapes_contain_their_interior_only(fresh_cell):
    turned = np.eye(4)
    turned[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # local y along world z, local z along world -y
    turned[:3, 3] = [1.0, 1.0, 1.0]
    inside = {"box": [(1.09, 1.29, 1.19)], "sphere": [(1.0, 1.0, 1.09)],
              "cylinder": [(1.0, 1.29, 1.09)], "capsule": [(1.0, 1.29, 1.0), (1.05, 1.25, 1.05)]}
    outside = {"box": [(1.11, 1.0, 1.0), (1.0, 1.31, 1.0)], "sphere": [(1.08, 1.0, 1.08)],
               "cylinder": [(1.0, 1.31, 1.0), (1.08, 1.0, 1.08)], "capsule": [(1.0, 1.31, 1.0), (1.08, 1.25, 1.08)]}
    for kind, dims in (("box", [0.2, 0.4, 0.6]), ("sphere", [0.1]), ("cylinder", [0.1, 0.6]),
                       ("capsule", [0.1, 0.4])):
        fresh_cell.add_object(kind, kind, dims, turned)
        for p in inside[kind]:
            assert f"inside the environment object {kind!r}" in fresh_cell.placement_error(p), (kind, p)
        for p in outside[kind]:
            assert fresh_cell.placement_error(p) == "", (kind, p)
        fresh_cell.remove_object(kind)


def tilted(angle, z):
    """A pose turned by `angle` about world x, at height z."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, z], [0, 0, 0, 1.0]])


@pytest.mark.parametrize("kind,dims,pose,top", [
    ("box", [2.0, 2.0, 0.02], tilted(0.0, 0.2), 0.21),
    ("box", [2.0, 2.0, 0.02], tilted(math.pi / 2, 0.2), 1.2),           # standing on an edge: y now up
    ("box", [2.0, 1.0, 0.5], tilted(math.pi / 4, 0.0), 0.75 / math.sqrt(2)),
    ("sphere", [0.3], tilted(0.3, -1.0), -0.7),
    ("cylinder", [0.1, 0.4], tilted(math.pi / 2, 0.0), 0.1),             # lying: its radius is its top
    ("cylinder", [0.1, 0.4], tilted(0.0, 0.0), 0.2),
    ("capsule", [0.1, 0.4], tilted(0.0, 0.0), 0.3),
])
def test_the_ground_is_the_top_of_the_object_named_ground(fresh_cell, kind, dims, pose, top):
    fresh_cell.remove_object("ground")
    assert fresh_cell.placement_error((5.0, 5.0, -100.0)) == ""  # no ground object: nothing is below the ground
    fresh_cell.add_object("ground", kind, dims, pose)
    assert fresh_cell.placement_error((5.0, 5.0, top + 1e-6)) == ""
    assert f"is below the ground (z < {top:g})" in fresh_cell.placement_error((5.0, 5.0, top - 1e-6))


def test_placement_follows_the_environment(fresh_cell):
    fresh_cell.add_object("melon", "sphere", [0.1], np.array([[1, 0, 0, 0.1], [0, 1, 0, 0.4], [0, 0, 1, 0.5],
                                                                 [0, 0, 0, 1.0]]))
    pose, _, why = pose_from_goal(goal(), "world", ARMS, placement=fresh_cell.placement_error)
    assert pose is None and "'melon'" in why


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def rejected_goal(queue, reason):
    g = queue.new_goal(None, "", 0, 0.0)
    g.outcome, g.reason = "rejected", reason
    return g


def test_a_flood_of_rejections_is_summarised_in_the_log():
    lines, clock, queue = [], Clock(), GoalQueue()
    log = RejectionLog(lambda level, text: lines.append(text), clock, burst=5, window=1.0)
    for k in range(1000):
        log.rejected(rejected_goal(queue, "queue full" if k % 4 else "zero quaternion"))
        clock.t += 0.0005
    assert len(lines) == 5 and all(": rejected (" in line for line in lines)
    log.flush()
    assert len(lines) == 5  # the window has not ended yet
    clock.t += 1.0
    log.flush()
    assert len(lines) == 6
    assert lines[-1].startswith("995 more goals rejected in ") and "not logged one by one" in lines[-1]
    assert "747 x queue full" in lines[-1] and "248 x zero quaternion" in lines[-1]
    log.flush()
    assert len(lines) == 6
    # a rejection in a later window is logged on its own again
    log.rejected(rejected_goal(queue, "unknown frame_id 'x'"))
    assert len(lines) == 7 and lines[-1].endswith(": rejected (unknown frame_id 'x')")


def test_a_new_window_writes_the_previous_windows_summary_first():
    lines, clock, queue = [], Clock(), GoalQueue()
    log = RejectionLog(lambda level, text: lines.append(text), clock, burst=1, window=1.0)
    for _ in range(3):
        log.rejected(rejected_goal(queue, "queue full"))
    clock.t += 1.5
    log.rejected(rejected_goal(queue, "zero quaternion"))
    assert len(lines) == 3
    assert lines[1].startswith("2 more goals rejected in 1.5 s, not logged one by one: 2 x queue full")
    assert lines[2].endswith(": rejected (zero quaternion)")
