"""Cells of more arms from configuration alone (issue 14), ROS-free: the launch text of one simulated controller per
arm, and the test suite's pairs of arms placed as the default cell's two."""

import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from multi_arm_planner import Cell, cell_config
from multi_arm_planner.sim_controllers import launch_xml
from multi_arm_planner.test_suite import MIDDLE, SYNC_LEFT, arm_pairs


def shipped(name):
    return Cell.load(os.path.join(cell_config.PACKAGE_DIR, "config", f"{name}.yaml"))


@pytest.mark.parametrize("name", ["two_arms", "four_arms", "eight_arms"])
def test_every_arm_gets_one_controller_node_with_its_parameters(name):
    cell = shipped(name)
    root = ET.fromstring(launch_xml("/cfg & more.yaml", cell.arms, "/ns/", 125.0, True))
    nodes = root.findall("node")
    assert [n.get("name") for n in nodes] == [f"{arm}_controller_sim" for arm in cell.arms]
    for node, arm in zip(nodes, cell.arms):
        assert (node.get("pkg"), node.get("type"), node.get("ns"), node.get("required")) == \
            ("multi_arm_planner", "sim_controller", "/ns/", "true")
        params = {p.get("name"): p.get("value") for p in node.findall("param")}
        assert params == {"arm": arm, "config": "/cfg & more.yaml", "rate": "125.0"}  # quoted through XML


def test_the_default_cell_is_one_pair_in_its_own_frame():
    pairs = arm_pairs(shipped("two_arms"))
    assert [(p.left, p.right) for p in pairs] == [("left_arm", "right_arm")]
    np.testing.assert_allclose(pairs[0].frame, np.eye(4), atol=1e-12)


def test_a_four_arm_cell_is_two_pairs_whose_frames_carry_the_default_cells_poses():
    """Oracle: a joint state puts each pair's arm, relative to the pair's frame, where it puts the default cell's arm
    in `world` (forward kinematics of both cells)."""
    four, two = shipped("four_arms"), shipped("two_arms")
    pairs = arm_pairs(four)
    assert [(p.left, p.right) for p in pairs] == [("south_west_arm", "south_east_arm"),
                                                  ("north_east_arm", "north_west_arm")]
    for p in pairs:
        for arm, default in ((p.left, "left_arm"), (p.right, "right_arm")):
            np.testing.assert_allclose(np.linalg.inv(p.frame) @ four.fk(arm, SYNC_LEFT), two.fk(default, SYNC_LEFT),
                                       atol=1e-9)
    # The middle pose of each pair is in front of its own base, between its two arms, over the row.
    south, north = (p.frame @ MIDDLE for p in pairs)
    np.testing.assert_allclose(south[:3, 3], [0.0, -0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(north[:3, 3], [0.0, 0.2, 0.3], atol=1e-12)
    assert math.isclose(north[0, 0], -1.0, abs_tol=1e-12)


def test_an_eight_arm_row_has_no_pair_placed_as_the_default_cells():
    assert arm_pairs(shipped("eight_arms")) == []  # its arms stand 1.2 m apart, the default cell's 0.5 m
