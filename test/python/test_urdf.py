"""The generated URDF and the cell configuration loader (ROS-free).

The committed urdf/<cell>.urdf of every shipped cell must be exactly what the generator makes of
config/<cell>.yaml, so it can never go stale; the default cell's joints must be the contract's."""

import math
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

from multi_arm_planner import Cell, CellConfigError, cell_config, urdf_generator

PI = math.pi
COMMITTED_URDF = os.path.join(cell_config.PACKAGE_DIR, "urdf", "two_arms.urdf")
ARM_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
              "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
CONTRACT_JOINTS = [f"{side}_{j}" for side in ("left", "right") for j in ARM_JOINTS]
# Contract ("The cell"): joint origins of ROS-Industrial's ur5.urdf.xacro with UR's DH lengths.
CONTRACT_ORIGINS = {
    "shoulder_pan_joint": ((0, 0, 0.089159), (0, 0, 0)),
    "shoulder_lift_joint": ((0, 0.13585, 0), (0, PI / 2, 0)),
    "elbow_joint": ((0, -0.1197, 0.425), (0, 0, 0)),
    "wrist_1_joint": ((0, 0, 0.39225), (0, PI / 2, 0)),
    "wrist_2_joint": ((0, 0.093, 0), (0, 0, 0)),
    "wrist_3_joint": ((0, 0, 0.09465), (0, 0, 0)),
    "tool0_fixed_joint": ((0, 0.0823, 0), (-PI / 2, 0, 0)),
}


def generated_default():
    return urdf_generator.generate(cell_config.load()[0])


def floats(text):
    return [float(v) for v in text.split()]


def run_check_urdf(path):
    return subprocess.run(["check_urdf", path], capture_output=True, text=True, timeout=30)


@pytest.mark.parametrize("cell", ["two_arms", "four_arms", "eight_arms"])
def test_committed_urdf_is_the_generated_one(cell):
    """Regenerate with scripts/generate_urdf config/<cell>.yaml -o urdf/<cell>.urdf when this fails (the core tests
    read the committed files)."""
    with open(os.path.join(cell_config.PACKAGE_DIR, "urdf", f"{cell}.urdf")) as f:
        committed = f.read()
    config_path = os.path.join(cell_config.PACKAGE_DIR, "config", f"{cell}.yaml")
    assert committed == urdf_generator.generate(cell_config.load(config_path)[0])


def test_generation_is_deterministic():
    assert generated_default() == generated_default()


@pytest.mark.skipif(shutil.which("check_urdf") is None, reason="check_urdf (liburdfdom-tools) is not installed")
def test_check_urdf_parses_committed_urdf():
    result = run_check_urdf(COMMITTED_URDF)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Successfully Parsed" in result.stdout
    assert "root Link: world" in result.stdout


@pytest.mark.skipif(shutil.which("check_urdf") is None, reason="check_urdf (liburdfdom-tools) is not installed")
def test_check_urdf_parses_a_three_arm_urdf(default_config, write_config, tmp_path):
    default_config["arms"].append({"name": "middle_arm", "model": "ur5", "prefix": "middle_",
                                   "base_xyz": [0.0, 0.6, 0.025], "base_rpy": [0.0, 0.0, 0.0],
                                   "home": [0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0]})
    cfg, _ = cell_config.load(write_config(default_config))
    path = tmp_path / "three_arms.urdf"
    path.write_text(urdf_generator.generate(cfg))
    result = run_check_urdf(str(path))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "root Link: world has 3 child(ren)" in result.stdout


def test_urdf_joints_and_limits_are_the_contracts():
    robot = ET.fromstring(generated_default())
    assert robot.tag == "robot" and robot.get("name") == "two_arms"
    revolute = [j for j in robot.iter("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == CONTRACT_JOINTS
    for joint in revolute:
        limit = joint.find("limit")
        assert float(limit.get("lower")) == pytest.approx(-PI, abs=1e-12), joint.get("name")
        assert float(limit.get("upper")) == pytest.approx(PI, abs=1e-12), joint.get("name")
        expected_velocity = 3.2 if "wrist" in joint.get("name") else 3.15
        assert float(limit.get("velocity")) == pytest.approx(expected_velocity), joint.get("name")
        assert float(limit.get("effort")) > 0


def test_urdf_kinematics_are_the_contracts():
    robot = ET.fromstring(generated_default())
    joints = {j.get("name"): j for j in robot.iter("joint")}
    links = {link.get("name") for link in robot.iter("link")}
    assert {"world", "left_tool0", "right_tool0", "left_base_link", "right_base_link"} <= links
    for prefix, base in (("left_", (-0.25, 0, 0.025)), ("right_", (0.25, 0, 0.025))):
        mount = joints[prefix + "base_mount_joint"]
        assert mount.get("type") == "fixed" and mount.find("parent").get("link") == "world"
        assert floats(mount.find("origin").get("xyz")) == pytest.approx(base)
        assert floats(mount.find("origin").get("rpy")) == pytest.approx((0, 0, 0))
        for name, (xyz, rpy) in CONTRACT_ORIGINS.items():
            origin = joints[prefix + name].find("origin")
            assert floats(origin.get("xyz")) == pytest.approx(xyz, abs=1e-12), prefix + name
            assert floats(origin.get("rpy")) == pytest.approx(rpy, abs=1e-12), prefix + name
        assert joints[prefix + "tool0_fixed_joint"].find("child").get("link") == prefix + "tool0"


def test_every_moving_link_has_collision_geometry():
    robot = ET.fromstring(generated_default())
    for link in robot.iter("link"):
        if link.get("name") != "world":
            assert link.findall("collision"), link.get("name")


# --- malformed configurations -----------------------------------------------------------------------
def _arm(name="left_arm", prefix="left_", xyz=(-0.25, 0.0, 0.025)):
    return {"name": name, "model": "ur5", "prefix": prefix, "base_xyz": list(xyz), "base_rpy": [0.0, 0.0, 0.0],
            "home": [0.0, -math.pi / 2, 0.0, 0.0, 0.0, 0.0]}


MALFORMED = [
    ("missing_arms", {"name": "x", "environment": []}, "'arms'"),
    ("empty_arms", {"arms": []}, "'arms'"),
    ("arms_not_a_list", {"arms": {"left_arm": _arm()}}, "'arms'"),
    ("duplicate_arm_names", {"arms": [_arm(), _arm(prefix="other_")]}, "unique"),
    ("duplicate_prefixes", {"arms": [_arm(), _arm(name="right_arm")]}, "unique"),
    ("non_numeric_base_xyz", {"arms": [_arm(xyz=("a", 0.0, 0.0))]}, "arms[0].base_xyz"),
    ("short_base_xyz", {"arms": [_arm(xyz=(0.0, 0.0))]}, "arms[0].base_xyz"),
    ("infinite_base_xyz", {"arms": [_arm(xyz=(float("inf"), 0.0, 0.0))]}, "arms[0].base_xyz"),
    ("missing_model", {"arms": [{k: v for k, v in _arm().items() if k != "model"}]}, "missing 'model'"),
    ("missing_prefix_of_second_arm", {"arms": [_arm(), {k: v for k, v in _arm("r", "r_").items() if k != "prefix"}]},
     "arms[1]: missing 'prefix'"),
    ("not_a_mapping", "- just\n- a list\n", "mapping"),
    ("not_yaml", "arms: [unclosed\n", "not valid YAML"),
]


@pytest.mark.parametrize("content,message", [(c, m) for _, c, m in MALFORMED], ids=[i for i, _, _ in MALFORMED])
def test_malformed_config_raises_cell_config_error(write_config, content, message):
    path = write_config(content)
    with pytest.raises(CellConfigError) as error:
        cell_config.load(path)
    assert isinstance(error.value, ValueError)
    assert message in str(error.value)
    with pytest.raises(ValueError, match="."):
        Cell.load(path)


def test_base_xyz_message_names_the_bad_value(write_config):
    with pytest.raises(CellConfigError, match=r"arms\[0\]\.base_xyz: expected numbers.*'a'"):
        cell_config.load(write_config({"arms": [_arm(xyz=("a", 0.0, 0.0))]}))


def test_unknown_arm_model_raises_cell_config_error(write_config):
    arm = _arm()
    arm["model"] = "ur99"
    cfg, _ = cell_config.load(write_config({"arms": [arm]}))
    with pytest.raises(CellConfigError, match="unknown arm model 'ur99'"):
        urdf_generator.generate(cfg)


def test_missing_config_file_raises_cell_config_error(tmp_path):
    with pytest.raises(CellConfigError, match="does not exist"):
        cell_config.load(str(tmp_path / "nope.yaml"))


def test_minimal_valid_config_gets_defaults(write_config):
    cfg, text = cell_config.load(write_config({"arms": [_arm()]}))
    assert cfg["frame"] == "world" and cfg["environment"] == [] and cfg["collision"] == {}
    assert cfg["arms"][0]["base_xyz"] == [-0.25, 0.0, 0.025]
    assert "left_arm" in text
