"""Bad GoalPose input gets a clear reason; near-unit quaternions are normalised; the cell frame in its spellings."""

import math

import numpy as np
import pytest

from multi_arm_planner.goal_input import pose_from_goal, quaternion_from_matrix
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
    pose, why = pose_from_goal(msg, "world", ARMS)
    assert pose is None and reason in why


@pytest.mark.parametrize("frame", ["world", "/world", ""])
def test_cell_frame_spellings_are_accepted(frame):
    pose, why = pose_from_goal(goal(frame=frame, assign="right_arm"), "world", ARMS)
    assert why == "" and pose[:3, 3] == pytest.approx([0.1, 0.4, 0.5])


def test_near_unit_quaternion_is_normalised_and_round_trips():
    s = math.sqrt(0.5) * 1.0004
    pose, why = pose_from_goal(goal(q=(s, 0.0, 0.0, s)), "world", ARMS)
    assert why == ""
    r = pose[:3, :3]
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    x, y, z, w = quaternion_from_matrix(r)
    assert (x, y, z, w) == pytest.approx((math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)), abs=1e-12)


def test_tf_frames_resolve_through_the_callback():
    shift = np.eye(4)
    shift[:3, 3] = [1.0, 0.0, 0.0]
    pose, why = pose_from_goal(goal(frame="left_base_link"), "world", ARMS,
                               resolve_frame=lambda f: shift if f == "left_base_link" else None)
    assert why == "" and pose[0, 3] == pytest.approx(1.1)
