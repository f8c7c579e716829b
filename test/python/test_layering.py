"""The core stays ROS-free: no file under src/core or include/multi_arm_planner includes a ROS header, and the
ROS-free Python modules import no rospy at module level."""

import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]
ROS_INCLUDE = re.compile(r'#include\s*[<"](ros/|actionlib/|[a-z_]+_msgs/)')


def test_core_includes_no_ros_header():
    files = list((ROOT / "src" / "core").rglob("*.cpp")) + list((ROOT / "include" / "multi_arm_planner").rglob("*.h"))
    assert files
    offenders = [str(f.relative_to(ROOT)) for f in files if ROS_INCLUDE.search(f.read_text())]
    assert offenders == []


def test_ros_free_python_modules_do_not_import_rospy():
    for name in ("cell", "cell_config", "urdf_generator", "trajectory", "state_checker", "planner", "commander",
                 "goal_queue", "goal_input", "scene_import", "arm_planning"):
        text = (ROOT / "src" / "multi_arm_planner" / f"{name}.py").read_text()
        assert not re.search(r"^(import rospy|from rospy)", text, re.M), name
