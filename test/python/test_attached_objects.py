"""Attached objects (issue 13): an object fixed to an arm link is part of that arm for state checks, certified
motions, planning and the environment mirror; it may touch its own link and its touch links, nothing else.

Oracle: a rod along the tool's z axis whose end point is computed from the tool pose and the rod's length by hand;
a sphere placed just beyond that end touches the rod exactly when its radius reaches it."""

import numpy as np
import pytest

from multi_arm_planner import Cell
from multi_arm_planner.arm_planning import plan_arm
from multi_arm_planner.environment_mirror import apply_environment

ROD_LENGTH, ROD_RADIUS = 0.4, 0.015


def along_z(distance):
    t = np.eye(4)
    t[2, 3] = distance
    return t


def tr(point):
    t = np.eye(4)
    t[:3, 3] = point
    return t


@pytest.fixture
def cell():
    return Cell.load()


def rod_end(cell, q_left):
    """The world point at the far end of the rod (its axis) at the left arm's joints q_left."""
    tool = cell.fk("left_arm", q_left)
    return tool[:3, 3] + tool[:3, 2] * (0.05 + ROD_LENGTH)


def attach_rod(cell):
    # A cylinder from 0.05 m to 0.45 m out along the tool's z axis.
    cell.attach_object("rod", "left_tool0", "cylinder", [ROD_RADIUS, ROD_LENGTH], along_z(0.05 + ROD_LENGTH / 2))


def test_an_attached_rod_is_checked_with_the_arm_and_detaching_forgets_it(cell):
    q = cell.home.copy()
    end = rod_end(cell, q[cell.arm_slice("left_arm")])
    tool = cell.fk("left_arm", q[cell.arm_slice("left_arm")])
    beyond = end + tool[:3, 2] * 0.03  # 3 cm past the rod's end, on its axis
    cell.add_object("ball", "sphere", [0.025], tr(beyond))
    assert cell.check(q)  # the arm alone is far from the ball
    attach_rod(cell)
    assert [a["name"] for a in cell.attached_objects()] == ["rod"]
    assert cell.check(q)  # 5 mm between the rod's end and the ball
    cell.move_object("ball", tr(beyond - tool[:3, 2] * 0.01))
    assert not cell.check(q)  # 5 mm into the rod's end face
    contacts = cell.check_contacts(q)["contacts"]
    assert {(c["body_a"], c["body_b"]) for c in contacts} <= {("rod", "ball"), ("ball", "rod")}
    cell.detach_object("rod")
    assert cell.check(q) and cell.attached_objects() == []


def test_the_object_may_touch_only_its_own_link_and_its_touch_links(cell):
    """A 0.16 x 0.16 x 0.2 m block around the flange reaches back into wrist_2, wrist_1 and the forearm at home."""
    q = cell.home.copy()

    def touched():
        return {c["body_a"] if c["body_b"] == "block" else c["body_b"] for c in cell.check_contacts(q)["contacts"]}

    cell.attach_object("block", "left_tool0", "box", [0.16, 0.16, 0.2], along_z(-0.1))
    reasons = {frozenset(p[:2]): p[2] for p in cell.allowed_pairs()}
    assert reasons[frozenset(("block", "left_tool0"))] == "same link"
    assert reasons[frozenset(("block", "left_wrist_3_link"))].startswith("fixed")  # rigid together: the grip
    # Not adjacency: unlike a link's own housing, the block is checked against wrist_2, one joint away.
    assert touched() == {"left_wrist_2_link", "left_wrist_1_link", "left_forearm_link"}
    cell.attach_object("block", "left_tool0", "box", [0.16, 0.16, 0.2], along_z(-0.1),
                       touch_links=["left_wrist_2_link", "left_wrist_1_link"])
    assert touched() == {"left_forearm_link"}
    cell.attach_object("block", "left_tool0", "box", [0.16, 0.16, 0.2], along_z(-0.1),
                       touch_links=["left_wrist_2_link", "left_wrist_1_link", "left_forearm_link"])
    assert cell.check(q)


def test_certified_motions_carry_the_rod(cell):
    """A joint move of the wrist sweeps the rod's end through a ball the arm itself never reaches."""
    attach_rod(cell)
    q1 = cell.home.copy()
    s = cell.arm_slice("left_arm")
    q2 = q1.copy()
    q2[s.start + 4] += 0.6  # wrist_2 turns the tool, and the rod with it
    mid = q1.copy()
    mid[s.start + 4] += 0.3
    cell.add_object("ball", "sphere", [0.02], tr(rod_end(cell, mid[s]) - cell.fk("left_arm", mid[s])[:3, 2] * 0.1))
    assert cell.check(q1) and cell.check(q2)
    assert not cell.check_segment(q1, q2)
    cell.detach_object("rod")
    assert cell.check_segment(q1, q2)


def test_planning_goes_around_with_the_rod(cell):
    attach_rod(cell)
    s = cell.arm_slice("left_arm")
    start = cell.home[s].copy()
    goal = start.copy()
    goal[4] += 0.6
    mid = start.copy()
    mid[4] += 0.3
    cell.add_object("ball", "sphere", [0.02], tr(rod_end(cell, mid) - cell.fk("left_arm", mid)[:3, 2] * 0.1))
    plan = plan_arm(cell, "left_arm", start, goal, budget=2.0)
    assert plan.success, plan.error
    trajectory = plan.trajectory
    for t in np.arange(trajectory.start_time, trajectory.end_time, 0.002):
        q = cell.home.copy()
        q[s] = trajectory.sample(t)
        assert cell.check(q), t


@pytest.mark.parametrize("call, message", [
    (lambda c: c.attach_object("x", "no_such_link", "sphere", [0.1]), "no arm link no_such_link"),
    (lambda c: c.attach_object("ground", "left_tool0", "sphere", [0.1]), "names an environment object"),
    (lambda c: c.attach_object("x", "left_tool0", "sphere", [-0.1]), "radius"),
    (lambda c: c.attach_object("left_forearm_link", "left_tool0", "sphere", [0.1]), "named like a robot link"),
    (lambda c: c.attach_object("x", "left_tool0", "sphere", [0.1], touch_links=["nope"]), "touch link nope"),
    (lambda c: c.detach_object("nothing"), "no attached object named 'nothing'"),
])
def test_bad_attachments_are_refused_and_change_nothing(cell, call, message):
    attach_rod(cell)
    before = cell.attached_objects()
    with pytest.raises(ValueError, match=message):
        call(cell)
    assert [a["name"] for a in cell.attached_objects()] == [a["name"] for a in before]


def test_the_mirror_attaches_what_the_server_publishes(cell):
    other = Cell.load()
    attach_rod(other)
    published = other.attached_objects()
    objects = [(o["name"], o["type"], o["dimensions"], o["pose"]) for o in cell.objects()]
    assert apply_environment(cell, objects, published) == ["rod"]
    assert apply_environment(cell, objects, published) == []  # unchanged: nothing rebuilt
    np.testing.assert_allclose(cell.attached_objects()[0]["pose"], along_z(0.05 + ROD_LENGTH / 2))
    assert apply_environment(cell, objects, []) == ["attached objects"]
    assert cell.attached_objects() == []
    attach_rod(cell)
    assert cell.copy().attached_objects()[0]["name"] == "rod"  # part of the robot: a copy carries it
