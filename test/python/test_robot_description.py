"""Cells from a robot's own files (issue 13): arms from URDF files with meshes, mounted by a pose or all in one
URDF, grippers hanging off the chain, an SRDF's disabled pairs and named states, the shipped mesh cell.

The oracles are independent of the package: FK by hand-multiplied transforms, and box meshes whose exact extent
is known, so a contact or its absence follows from plain geometry."""

import filecmp
import os
import struct
import subprocess
import textwrap

import numpy as np
import pytest

from multi_arm_planner import Cell, CellConfigError, cell_config, urdf_generator

BOX_FACES = [(0, 2, 1), (1, 2, 3), (4, 5, 6), (5, 7, 6), (0, 1, 4), (1, 5, 4), (2, 6, 3), (3, 6, 7),
             (0, 4, 2), (2, 4, 6), (1, 3, 5), (3, 7, 5)]


def write_box_stl(path, half, centre=(0.0, 0.0, 0.0)):
    corners = [np.array(centre) + np.array([sx, sy, sz]) * half
               for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
    out = bytearray(b"box".ljust(80)) + struct.pack("<I", len(BOX_FACES))
    for face in BOX_FACES:
        out += struct.pack("<12fH", 0, 0, 0, *corners[face[0]], *corners[face[1]], *corners[face[2]], 0)
    with open(path, "wb") as f:
        f.write(bytes(out))


# A two-joint arm: a 0.1 m pedestal-mounted base, a vertical column (joint a about z), a 0.5 m boom along x (joint
# b about y) ending in a flange with a fixed finger and a sliding one (a joint no arm moves). The boom's geometry is
# a mesh named relative to the URDF file.
ARM_URDF = """\
<?xml version="1.0"?>
<robot name="boom_arm">
  <link name="base"/>
  <link name="column">
    <collision><origin xyz="0 0 0.15"/><geometry><cylinder radius="0.04" length="0.3"/></geometry></collision>
  </link>
  <link name="boom">
    <collision><geometry><mesh filename="meshes/boom.stl"/></geometry></collision>
  </link>
  <link name="flange"/>
  <link name="finger_fixed">
    <collision><origin xyz="0.03 0.02 0"/><geometry><box size="0.06 0.01 0.02"/></geometry></collision>
  </link>
  <link name="finger_sliding">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.01 0.02"/></geometry></collision>
  </link>
  <joint name="a" type="revolute"><parent link="base"/><child link="column"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3.14" upper="3.14" effort="10" velocity="2"/></joint>
  <joint name="b" type="revolute"><parent link="column"/><child link="boom"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="10" velocity="2"/></joint>
  <joint name="boom_end" type="fixed"><parent link="boom"/><child link="flange"/><origin xyz="0.5 0 0"/></joint>
  <joint name="finger_fixed_joint" type="fixed"><parent link="flange"/><child link="finger_fixed"/></joint>
  <joint name="finger_slide" type="prismatic"><parent link="flange"/><child link="finger_sliding"/>
    <origin xyz="0 -0.02 0"/><axis xyz="0 1 0"/><limit lower="0.005" upper="0.02" effort="1" velocity="0.1"/>
  </joint>
</robot>
"""

ARM_SRDF = """\
<?xml version="1.0"?>
<robot name="boom_arm">
  <group name="manipulator"><chain base_link="base" tip_link="flange"/></group>
  <group_state name="ready" group="manipulator"><joint name="a" value="0.25"/><joint name="b" value="-0.5"/>
  </group_state>
  <disable_collisions link1="base" link2="column" reason="Adjacent"/>
  <disable_collisions link1="column" link2="boom" reason="Adjacent"/>
</robot>
"""


@pytest.fixture
def arm_files(tmp_path):
    (tmp_path / "meshes").mkdir()
    # The boom: a 0.5 x 0.06 x 0.06 m box from the joint outwards along x.
    write_box_stl(tmp_path / "meshes" / "boom.stl", np.array([0.25, 0.03, 0.03]), centre=(0.25, 0.0, 0.0))
    (tmp_path / "boom_arm.urdf").write_text(ARM_URDF)
    (tmp_path / "boom_arm.srdf").write_text(ARM_SRDF)
    return tmp_path


def two_boom_arms(arm_files, home="ready", extra=""):
    return textwrap.dedent(f"""\
        name: boom_cell
        arms:
          - {{name: west, urdf: {arm_files}/boom_arm.urdf, srdf: {arm_files}/boom_arm.srdf, prefix: w_,
              base_xyz: [-0.6, 0, 0], base_rpy: [0, 0, 0], tool_link: flange, home: {home}}}
          - {{name: east, urdf: {arm_files}/boom_arm.urdf, srdf: {arm_files}/boom_arm.srdf, prefix: e_,
              base_xyz: [0.6, 0, 0], base_rpy: [0, 0, 3.141592653589793], tool_link: flange, home: [0, 0]}}
        {extra}""")


def rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def tr(x, y, z):
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def test_arms_from_their_own_urdf_are_prefixed_mounted_and_follow_its_kinematics(arm_files):
    cell = Cell.from_text(two_boom_arms(arm_files))
    assert cell.arms == ["west", "east"]
    assert cell.joint_names == ["w_a", "w_b", "e_a", "e_b"]
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-1.4, 1.4, 2)
        for arm, mount in (("west", tr(-0.6, 0, 0)), ("east", tr(0.6, 0, 0) @ rz(np.pi))):
            expected = mount @ tr(0, 0, 0.1) @ rz(q[0]) @ tr(0, 0, 0.3) @ ry(q[1]) @ tr(0.5, 0, 0)
            np.testing.assert_allclose(cell.fk(arm, q), expected, atol=1e-9)


def test_an_srdf_group_state_is_a_home_and_its_pairs_are_disabled(arm_files):
    cell = Cell.from_text(two_boom_arms(arm_files))
    np.testing.assert_allclose(cell.home, [0.25, -0.5, 0.0, 0.0])
    reasons = {(a, b): why for a, b, why in cell.allowed_pairs()}
    assert reasons[("w_column", "w_boom")] == "disabled in the SRDF"
    assert reasons[("e_column", "e_boom")] == "disabled in the SRDF"
    with pytest.raises(ValueError, match="'parked' is no group_state"):
        Cell.from_text(two_boom_arms(arm_files, home="parked"))


def test_the_boom_mesh_and_the_gripper_fingers_are_the_arms_geometry(arm_files):
    """Obstacles placed just beside the boom's box (known exactly), then just beside each finger."""
    cell = Cell.from_text(two_boom_arms(arm_files))
    q = np.zeros(4)  # both booms along the x axis, towards the cell's centre; tops of the booms at z = 0.43
    for name, centre, free_gap in (("above_boom", (-0.35, 0.0, 0.43 + 0.02), 0.01),
                                   # the fixed finger spans y 0.015..0.025; the sliding one is held at its lower
                                   # limit, 0.005 m out: y -0.02..-0.01
                                   ("beside_fixed_finger", (-0.07, 0.025 + 0.02, 0.4), 0.01),
                                   ("beside_sliding_finger", (-0.07, -0.02 - 0.02, 0.4), 0.01)):
        probe = cell.copy()
        probe.add_object(name, "sphere", [0.02 - free_gap / 2], tr(*centre))
        assert probe.check(q), name
        probe.remove_object(name)
        probe.add_object(name, "sphere", [0.02 + free_gap / 2], tr(*centre))
        assert not probe.check(q), name


def test_an_arms_own_srdf_group_picks_its_states(arm_files):
    """A gripper group's state of the same name comes first in the file: `group` picks the arm's."""
    (arm_files / "boom_arm.srdf").write_text(ARM_SRDF.replace(
        '<group_state name="ready"', '<group_state name="ready" group="gripper"><joint name="finger_slide" '
        'value="0.01"/></group_state>\n  <group_state name="ready"', 1))
    text = two_boom_arms(arm_files).replace("tool_link: flange, home: ready", "tool_link: flange, home: ready, "
                                            "group: manipulator")
    np.testing.assert_allclose(Cell.from_text(text).home, [0.25, -0.5, 0.0, 0.0])


def test_one_urdf_with_both_arms_named_by_links(arm_files, tmp_path):
    """The cell's own URDF (here the composed one, written to a file with a pedestal fixed to the world): arms named
    by their base and tool links; the pedestal, fixed to the root outside every arm, joins the environment."""
    composed = urdf_generator.generate(cell_config.parse(two_boom_arms(arm_files)))
    composed = composed.replace('<link name="world"/>', '<link name="world"><collision><origin xyz="0 0 -0.05"/>'
                                '<geometry><box size="2 1 0.1"/></geometry></collision></link>')
    (tmp_path / "cell.urdf").write_text(composed)
    (tmp_path / "cell.srdf").write_text(urdf_generator.generate_srdf(cell_config.parse(two_boom_arms(arm_files))))
    cell = Cell.from_text(textwrap.dedent(f"""\
        urdf: {tmp_path}/cell.urdf
        srdf: {tmp_path}/cell.srdf
        arms:
          - {{name: west, base_link: w_base, tool_link: w_flange, home: ready}}
          - {{name: east, base_link: e_base, tool_link: e_flange, home: [0, 0]}}
        """))
    assert cell.joint_names == ["w_a", "w_b", "e_a", "e_b"]
    np.testing.assert_allclose(cell.home, [0.25, -0.5, 0.0, 0.0])
    assert [o["name"] for o in cell.objects()] == ["world"]
    np.testing.assert_allclose(cell.objects()[0]["pose"], tr(0, 0, -0.05), atol=1e-12)
    assert not cell.check([0.0, 1.4, 0.0, 0.0])  # the west boom tilted down into the pedestal


@pytest.mark.parametrize("broken, message", [
    ("home: parked", "names a group_state, but there is no 'srdf'"),
    ("urdf: /no/such/file.urdf", "no file /no/such/file.urdf"),
])
def test_configuration_errors_say_what_is_wrong(arm_files, broken, message):
    text = f"arms:\n  - {{name: a, model: ur5, prefix: a_, base_xyz: [0, 0, 0], base_rpy: [0, 0, 0], {broken}}}\n"
    if broken.startswith("urdf"):
        text = f"{broken}\narms:\n  - {{name: a, base_link: a_base_link, home: [0, 0, 0, 0, 0, 0]}}\n"
    with pytest.raises(CellConfigError, match=message):
        cell_config.parse(text)


def test_a_robot_taken_from_the_parameter_server_needs_it_there(monkeypatch):
    """urdf: robot_description reads the parameter as given; without it (here no ROS master at all) a clear error."""
    monkeypatch.setenv("ROS_MASTER_URI", "http://127.0.0.1:9")  # nothing listens there
    text = "urdf: robot_description\narms:\n  - {name: a, base_link: a_base_link, home: [0, 0, 0, 0, 0, 0]}\n"
    cfg = cell_config.parse(text)
    assert cfg["urdf"] == "robot_description"
    with pytest.raises(CellConfigError, match="robot_description"):
        urdf_generator.generate(cfg)


def test_a_relative_mesh_path_without_a_base_is_refused(tmp_path):
    urdf = ARM_URDF.replace('<robot name="boom_arm">', '<robot name="cell"><link name="world"/><joint name="m" '
                            'type="fixed"><parent link="world"/><child link="base"/></joint>', 1)
    with pytest.raises(ValueError, match="a relative path has no base"):
        from multi_arm_planner import _core

        _core.Scene(urdf, "arms:\n  - {name: a, base_link: base, tool_link: flange, home: [0, 0]}\n")


def test_the_shipped_mesh_cell_is_the_default_cell_in_meshes():
    """config/two_arms_meshes.yaml: same joints and home as the default cell, its meshes contain the primitives
    (every state the mesh cell finds free is free in the primitive cell), and tools/make_mesh_cell rewrites the
    committed files unchanged."""
    meshes = Cell.load(os.path.join(cell_config.PACKAGE_DIR, "config", "two_arms_meshes.yaml"))
    primitives = Cell.load()
    assert meshes.joint_names == primitives.joint_names
    np.testing.assert_allclose(meshes.home, primitives.home)
    rng = np.random.default_rng(8)
    free = 0
    for _ in range(400):
        q = primitives.home + rng.normal(0.0, 0.8, len(primitives.home))
        if meshes.check(q):
            free += 1
            assert primitives.check(q), q
    assert free > 50


def mesh_cell_text(approximation):
    with open(os.path.join(cell_config.PACKAGE_DIR, "config", "two_arms_meshes.yaml")) as f:
        text = f.read()
    return text.replace("collision:\n", f"collision:\n  mesh_approximation: {approximation}\n")


def test_the_capsule_approximation_is_conservative_and_all_capsules():
    """collision.mesh_approximation: capsules: every robot body a capsule containing its mesh, so every state the
    approximated cell finds free is free with the meshes, and most free states stay free."""
    meshes = Cell.from_text(mesh_cell_text("none"))
    capsules = Cell.from_text(mesh_cell_text("capsules"))
    rng = np.random.default_rng(9)
    free = both = 0
    for _ in range(400):
        q = meshes.home + rng.normal(0.0, 0.8, len(meshes.home))
        if capsules.check(q):
            both += 1
            assert meshes.check(q), q
        free += meshes.check(q)
    assert both > 0.5 * free > 20
    with pytest.raises(ValueError, match="must be none or capsules"):
        Cell.from_text(mesh_cell_text("spheres"))


def test_the_shipped_mesh_cell_files_are_what_make_mesh_cell_writes(tmp_path):
    subprocess.run([os.path.join(cell_config.PACKAGE_DIR, "tools", "make_mesh_cell"), "--into", str(tmp_path)],
                   check=True, timeout=60)
    written = sorted(os.path.relpath(os.path.join(d, f), tmp_path) for d, _, fs in os.walk(tmp_path) for f in fs)
    assert "urdf/two_arms_meshes.urdf" in written and "urdf/meshes/ur5/forearm_link.stl" in written
    for name in written:
        shipped = os.path.join(cell_config.PACKAGE_DIR, name)
        if name.endswith(".stl"):  # numpy's sin and cos may differ in the last bit from one CPU to another
            np.testing.assert_allclose(stl_facets(tmp_path / name), stl_facets(shipped), rtol=0, atol=1e-6,
                                       err_msg=name)
        else:
            assert filecmp.cmp(tmp_path / name, shipped, shallow=False), name


def stl_facets(path):
    """A binary STL's facets: (normal, three vertices) per facet, float32, as an array of shape (n, 12)."""
    with open(path, "rb") as f:
        data = f.read()
    count = int.from_bytes(data[80:84], "little")
    assert len(data) == 84 + 50 * count, path
    records = np.frombuffer(data[84:], dtype=np.dtype([("v", "<f4", 12), ("attribute", "<u2")]), count=count)
    return records["v"]
