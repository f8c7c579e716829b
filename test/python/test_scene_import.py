"""Importing MoveIt scenes: .scene text (with and without object poses) and PlanningScene YAML (message dumps and
robowflex's form) give the objects written by hand here, in the cell's conventions; everything the cell cannot hold is
refused naming the object; apply_to_cell is all or nothing."""
import math
import pathlib
import subprocess

import numpy as np
import pytest

from multi_arm_planner import Cell
from multi_arm_planner.goal_input import matrix_from_pose
from multi_arm_planner.scene_import import (SceneImportError, SceneObject, apply_to_cell, load_scene_file,
                                            parse_planning_scene_yaml, parse_scene_text, to_messages)

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCENES = ROOT / "test" / "fixtures" / "scenes"
S = math.sqrt(0.5)
# Rotations by hand: 90 degrees about z, 90 degrees about x, and the first after the second.
RZ90 = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
RX90 = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
RZ90_RX90 = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])
# The shelf of the fixtures: name -> (type, dimensions, position); every one unrotated.
SHELF = {"shelf_bottom": ("box", [0.6, 0.3, 0.02], [0.0, 0.6, 0.3]),
         "shelf_top": ("box", [0.6, 0.3, 0.02], [0.0, 0.6, 0.7]),
         "side_left": ("box", [0.02, 0.3, 0.42], [-0.31, 0.6, 0.5]),
         "side_right": ("box", [0.02, 0.3, 0.42], [0.31, 0.6, 0.5]),
         "can": ("cylinder", [0.03, 0.12], [0.1, 0.6, 0.37])}


def pose(position, rotation=np.eye(3)):
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = rotation, position
    return out


def refused(parse, text, *words):
    with pytest.raises(SceneImportError) as e:
        parse(text)
    for word in words:
        assert word in str(e.value), str(e.value)
    return str(e.value)


def yaml_object(body, object_id="thing"):
    """A PlanningScene with one collision object; body: its YAML lines below the id (indented 6)."""
    return f"world:\n  collision_objects:\n    - id: {object_id}\n" + "".join(f"      {line}\n" for line in body)


BOX_LINES = ["primitives: [{type: 1, dimensions: [1, 2, 3]}]",
             "primitive_poses: [{position: {x: 0, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 1}}]"]

OLD_SCENE = """old
* ball
1
sphere
0.25
1 2 3
0 0 0 1
0 0 0 0
* post
1
cylinder
0.05 0.4
-1 0 0.2
0 0 {s} {s}
0.5 0.5 0.5 1
.
""".format(s=S)

# Tetrahedron: corners at the origin and on the three axes.
TETRA_VERTICES = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
TETRA_TRIANGLES = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
TETRA_SCENE = """tetra
* tetra
0.5 0 0
0 0 0 1
1
mesh
4 4
0 0 0
1 0 0
0 1 0
0 0 1
0 2 1
0 1 3
0 3 2
1 2 3
0 0 0
0 0 0 1
0 0 0 0
0
.
"""


# --- .scene --------------------------------------------------------------------------------------------------------
def test_scene_fixture_is_the_shelf():
    objects = load_scene_file(str(SCENES / "shelf.scene"))
    assert [o.name for o in objects] == list(SHELF)
    for o in objects:
        kind, dimensions, position = SHELF[o.name]
        assert (o.type, o.dimensions, o.vertices, o.triangles) == (kind, dimensions, None, None)
        np.testing.assert_allclose(o.pose, pose(position), atol=1e-12)


def test_scene_without_object_poses():
    ball, post = parse_scene_text(OLD_SCENE)
    assert (ball.name, ball.type, ball.dimensions) == ("ball", "sphere", [0.25])
    np.testing.assert_allclose(ball.pose, pose([1, 2, 3]), atol=1e-12)
    # saveAsText writes a cylinder as radius, length: the cell's order.
    assert (post.name, post.type, post.dimensions) == ("post", "cylinder", [0.05, 0.4])
    np.testing.assert_allclose(post.pose, pose([-1, 0, 0.2], RZ90), atol=1e-12)


def test_scene_object_pose_is_composed_with_the_shape_poses():
    text = f"""composed
* frame
1 2 3
0 0 {S} {S}
2
box
0.1 0.2 0.3
0.5 0 0
{S} 0 0 {S}
0 0 0 0
sphere
0.1
0 0 1
0 0 0 1
0 0 0 0
0
.
"""
    box, sphere = parse_scene_text(text)
    assert (box.name, sphere.name) == ("frame/0", "frame/1")
    # object (1, 2, 3) turned 90 about z; box 0.5 along the object's x (the world's y), turned 90 about x.
    np.testing.assert_allclose(box.pose, pose([1, 2.5, 3], RZ90_RX90), atol=1e-12)
    # sphere 1 along the object's z, which stays the world's z.
    np.testing.assert_allclose(sphere.pose, pose([1, 2, 4], RZ90), atol=1e-12)


def test_scene_mesh_tetrahedron():
    (tetra,) = parse_scene_text(TETRA_SCENE)
    assert (tetra.name, tetra.type, tetra.dimensions) == ("tetra", "mesh", [1.0, 1.0, 1.0])
    assert tetra.vertices.shape == (4, 3) and tetra.triangles.shape == (4, 3)
    np.testing.assert_array_equal(tetra.vertices, TETRA_VERTICES)
    np.testing.assert_array_equal(tetra.triangles, TETRA_TRIANGLES)
    np.testing.assert_allclose(tetra.pose, pose([0.5, 0, 0]), atol=1e-12)


def test_scene_non_unit_quaternion_is_normalised():
    text = OLD_SCENE.replace(f"0 0 {S} {S}", "0 0 2 2")
    np.testing.assert_allclose(parse_scene_text(text)[1].pose, pose([-1, 0, 0.2], RZ90), atol=1e-12)


def test_scene_object_given_again_replaces_the_first():
    text = OLD_SCENE.replace("* post", "* ball")
    (ball,) = parse_scene_text(text)
    assert ball.type == "cylinder"


def test_scene_object_id_is_the_rest_of_its_line():
    (ball, _) = parse_scene_text(OLD_SCENE.replace("* ball", "*   big ball  "))
    assert ball.name == "big ball"


@pytest.mark.parametrize("edit,words", [
    (("sphere\n0.25", "cone\n0.25 1"), ["line 4", "'ball'", "cones are not supported"]),
    (("sphere\n0.25", "plane\n0 0 1 0"), ["line 4", "'ball'", "planes are not supported"]),
    (("sphere\n0.25", "capsule\n0.25 1"), ["line 4", "'ball'", "unknown shape type 'capsule'"]),
    (("sphere\n0.25", "sphere\nnan"), ["line 5", "'ball'", "not a finite number"]),
    (("sphere\n0.25", "sphere\n0.2x"), ["line 5", "'ball'", "expected a number, got '0.2x'"]),
    (("sphere\n0.25", "sphere\n-0.25"), ["line 4", "'ball'", "positive"]),
    (("1 2 3\n0 0 0 1", "1 2 3\n0 0 0 0"), ["line 6", "'ball'", "zero quaternion"]),
    (("* post\n1", "* post\n0"), ["line 9", "'post'", "no shapes"]),
    (("* post\n1", "* post\n1.5"), ["line 10", "'post'", "whole number"]),
    (("* post", "% post"), ["line 9", "unknown marker '%'"]),
    (("* post", "*"), ["line 9", "without an id"]),
])
def test_scene_refusals_name_the_line_and_object(edit, words):
    refused(parse_scene_text, OLD_SCENE.replace(*edit), *words)


def test_truncated_scene_is_refused():
    lines = OLD_SCENE.splitlines()
    refused(parse_scene_text, "\n".join(lines[:12]), "line 12", "'post'", "file ends", "truncated")
    refused(parse_scene_text, OLD_SCENE.replace(".\n", ""), "'.'", "file ends")  # no end marker


def test_scene_mesh_index_out_of_range():
    text = TETRA_SCENE.replace("1 2 3\n0 0 0\n", "1 2 4\n0 0 0\n")
    refused(parse_scene_text, text, "line 6", "'tetra'", "vertex index 4", "4 vertices")


# --- PlanningScene YAML --------------------------------------------------------------------------------------------
def test_planning_scene_fixture_is_the_same_shelf():
    from_yaml = load_scene_file(str(SCENES / "shelf_planning_scene.yaml"))
    from_scene = load_scene_file(str(SCENES / "shelf.scene"))
    assert [o.name for o in from_yaml] == [o.name for o in from_scene] == list(SHELF)
    for a, b in zip(from_yaml, from_scene):
        assert (a.type, a.dimensions) == (b.type, b.dimensions) == SHELF[a.name][:2]
        np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)


def test_yaml_primitives_and_cylinder_order():
    text = yaml_object([
        "header: {frame_id: world}",
        "primitives:",
        "  - {type: 3, dimensions: [0.4, 0.05]}",  # SolidPrimitive: [height, radius]
        "  - {type: 2, dimensions: [0.25]}",
        "  - {type: 1, dimensions: [0.1, 0.2, 0.3]}",
        "primitive_poses:",
        f"  - {{position: {{x: -1, y: 0, z: 0.2}}, orientation: {{x: 0, y: 0, z: {S}, w: {S}}}}}",
        "  - {position: {x: 1, y: 2, z: 3}, orientation: {x: 0, y: 0, z: 0, w: 1}}",
        "  - {position: {x: 0, y: 0, z: 1}, orientation: {x: 0, y: 0, z: 0, w: 1}}",
    ], "parts")
    cylinder, sphere, box = parse_planning_scene_yaml(text)
    assert [o.name for o in (cylinder, sphere, box)] == ["parts/0", "parts/1", "parts/2"]
    assert (cylinder.type, cylinder.dimensions) == ("cylinder", [0.05, 0.4])
    assert (sphere.type, sphere.dimensions, box.type, box.dimensions) == ("sphere", [0.25], "box", [0.1, 0.2, 0.3])
    np.testing.assert_allclose(cylinder.pose, pose([-1, 0, 0.2], RZ90), atol=1e-12)
    np.testing.assert_allclose(sphere.pose, pose([1, 2, 3]), atol=1e-12)


def test_yaml_object_pose_is_composed_with_the_shape_poses():
    text = yaml_object([
        f"pose: {{position: {{x: 1, y: 2, z: 3}}, orientation: {{x: 0, y: 0, z: {S}, w: {S}}}}}",
        "primitives: [{type: 1, dimensions: [0.1, 0.2, 0.3]}]",
        f"primitive_poses: [{{position: {{x: 0.5, y: 0, z: 0}}, orientation: {{x: {S}, y: 0, z: 0, w: {S}}}}}]",
        "meshes:",
        "  - vertices: [{x: 0, y: 0, z: 0}, {x: 1, y: 0, z: 0}, {x: 0, y: 1, z: 0}, {x: 0, y: 0, z: 1}]",
        "    triangles: [{vertex_indices: [0, 2, 1]}, {vertex_indices: [0, 1, 3]}, {vertex_indices: [0, 3, 2]},",
        "                {vertex_indices: [1, 2, 3]}]",
        "mesh_poses: [{position: {x: 0, y: 0, z: 1}, orientation: {x: 0, y: 0, z: 0, w: 1}}]",
    ], "frame")
    box, tetra = parse_planning_scene_yaml(text)
    assert (box.name, tetra.name) == ("frame/0", "frame/1")  # primitives first, then meshes
    np.testing.assert_allclose(box.pose, pose([1, 2.5, 3], RZ90_RX90), atol=1e-12)
    np.testing.assert_allclose(tetra.pose, pose([1, 2, 4], RZ90), atol=1e-12)
    assert (tetra.type, tetra.dimensions) == ("mesh", [1.0, 1.0, 1.0])
    np.testing.assert_array_equal(tetra.vertices, TETRA_VERTICES)
    np.testing.assert_array_equal(tetra.triangles, TETRA_TRIANGLES)


def test_yaml_non_unit_quaternion_is_normalised_and_unset_object_pose_is_none():
    text = yaml_object([
        # A message's unset pose (all zeros) means no object pose, as in MoveIt.
        "pose: {position: {x: 0, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 0}}",
        "primitives: [{type: 2, dimensions: [0.1]}]",
        "primitive_poses: [{position: {x: 1, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 2, w: 2}}]",
    ])
    (ball,) = parse_planning_scene_yaml(text)
    np.testing.assert_allclose(ball.pose, pose([1, 0, 0], RZ90), atol=1e-12)


def test_yaml_in_robowflex_form():
    """MotionBenchMaker's scenes as robowflex writes them: names for types and operations, lists for points,
    quaternions and triangles, no header meaning the world frame."""
    text = """
world:
  collision_objects:
    - id: can
      primitives:
        - type: cylinder
          dimensions: [0.14, 0.03]
      primitive_poses:
        - position: [0.9, 0, 1.08]
          orientation: [0, 0, 0, 1]
    - id: can
      operation: append
      meshes:
        - vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
          triangles: [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]
      mesh_poses:
        - position: [0, 0, 2]
          orientation: [0, 0, 0, 1]
"""
    cylinder, tetra = parse_planning_scene_yaml(text)
    assert (cylinder.name, cylinder.type, cylinder.dimensions) == ("can/0", "cylinder", [0.03, 0.14])
    np.testing.assert_allclose(cylinder.pose, pose([0.9, 0, 1.08]), atol=1e-12)
    assert (tetra.name, tetra.type) == ("can/1", "mesh")
    np.testing.assert_array_equal(tetra.triangles, TETRA_TRIANGLES)


def test_yaml_add_replaces_an_object_of_the_same_id():
    text = yaml_object(BOX_LINES) + "    - id: thing\n      primitives: [{type: 2, dimensions: [0.5]}]\n"
    (thing,) = parse_planning_scene_yaml(text)
    assert (thing.name, thing.type, thing.dimensions) == ("thing", "sphere", [0.5])
    np.testing.assert_allclose(thing.pose, np.eye(4))  # no primitive_poses: at the object's origin


@pytest.mark.parametrize("body,words", [
    (["primitives: [{type: 4, dimensions: [1, 0.5]}]"], ["'thing'", "cones are not supported"]),
    (["primitives: [{type: cone, dimensions: [1, 0.5]}]"], ["'thing'", "cones are not supported"]),
    (["primitives: [{type: 7, dimensions: [1]}]"], ["'thing'", "unknown primitive type 7"]),
    (["planes: [{coef: [0, 0, 1, 0]}]"] + BOX_LINES, ["'thing'", "planes are not supported"]),
    (["operation: 1"] + BOX_LINES, ["'thing'", "REMOVE is not supported"]),
    (["operation: remove"] + BOX_LINES, ["'thing'", "REMOVE is not supported"]),
    (["operation: 3"] + BOX_LINES, ["'thing'", "MOVE is not supported"]),
    (["operation: 9"] + BOX_LINES, ["'thing'", "unknown operation 9"]),
    (["header: {frame_id: base_link}"] + BOX_LINES, ["'thing'", "frame_id 'base_link'", "cell frame 'world'"]),
    (["primitives: [{type: 1, dimensions: [1, .nan, 3]}]"], ["'thing'", "not a finite number"]),
    (["primitives: [{type: 1, dimensions: [1, 2, 0]}]"], ["'thing'", "positive"]),
    (["primitives: [{type: 1, dimensions: [1, 2]}]"], ["'thing'", "a box has 3 dimensions"]),
    (["primitives: [{type: 1, dimensions: [1, two, 3]}]"], ["'thing'", "expected a number, got 'two'"]),
    (["primitives: [{type: 1, dimensions: [1, 2, 3]}]",
      "primitive_poses: [{position: {x: 0, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 0}}]"],
     ["'thing'", "primitive_poses[0]", "zero quaternion"]),
    (["primitives: [{type: 1, dimensions: [1, 2, 3]}]",
      "primitive_poses: [{position: {x: 0, y: .inf, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 1}}]"],
     ["'thing'", "position.y", "not a finite number"]),
    (BOX_LINES + ["primitive_poses: [{}, {}]"], ["'thing'", "2 primitive_poses for 1 primitives"]),
    (["meshes: [{vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]], triangles: [[0, 1, 3]]}]"],
     ["'thing'", "meshes[0]", "vertex index 3", "3 vertices"]),
    (["meshes: [{vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]], triangles: [[0, 1]]}]"],
     ["'thing'", "three vertex indices"]),
    (["meshes: [{resource: 'package://x/shelf.stl'}]"], ["'thing'", "meshes from files", "shelf.stl"]),
    (["header: {frame_id: world}"], ["'thing'", "no primitives or meshes"]),
])
def test_yaml_refusals_name_the_object(body, words):
    refused(parse_planning_scene_yaml, yaml_object(body), *words)


def test_yaml_refuses_octomaps_and_attached_objects():
    octomap = "world:\n  octomap:\n    octomap: {id: OcTree, binary: true, resolution: 0.05, data: [1, 2, 3]}\n"
    refused(parse_planning_scene_yaml, yaml_object(BOX_LINES) + octomap.replace("world:\n", ""), "octomap")
    attached = ("robot_state:\n  attached_collision_objects:\n    - link_name: left_tool0\n"
                "      object: {id: gripper_box, primitives: [{type: 1, dimensions: [1, 1, 1]}]}\n")
    refused(parse_planning_scene_yaml, yaml_object(BOX_LINES) + attached, "'gripper_box'", "attach API")


def test_yaml_refuses_what_is_not_a_planning_scene():
    refused(parse_planning_scene_yaml, "world: [1, 2", "not valid YAML")
    refused(parse_planning_scene_yaml, "- 1\n- 2\n", "must be a mapping")
    refused(parse_planning_scene_yaml, "world:\n  collision_objects:\n    - primitives: []\n", "needs an id")


def test_names_of_shapes_must_not_clash_with_other_objects():
    text = yaml_object(BOX_LINES, "a/1") + "    - id: a\n      primitives: [{type: 2, dimensions: [1]}, " \
        "{type: 2, dimensions: [2]}]\n"
    refused(parse_planning_scene_yaml, text, "'a/1'", "two objects")


# --- files and the script ------------------------------------------------------------------------------------------
def test_load_scene_file_formats_and_errors(tmp_path):
    copy = tmp_path / "shelf.txt"
    copy.write_text((SCENES / "shelf.scene").read_text())
    assert len(load_scene_file(str(copy), format="scene")) == len(SHELF)
    with pytest.raises(SceneImportError, match="cannot tell the format"):
        load_scene_file(str(copy))
    with pytest.raises(SceneImportError, match="cannot read"):
        load_scene_file(str(tmp_path / "missing.scene"))
    with pytest.raises(SceneImportError, match="unknown scene format 'urdf'"):
        load_scene_file(str(copy), format="urdf")
    bad = tmp_path / "bad.yml"
    bad.write_text(yaml_object(["primitives: [{type: 4, dimensions: [1, 1]}]"]))
    with pytest.raises(SceneImportError, match=r"^" + str(bad) + ": collision object 'thing'"):
        load_scene_file(str(bad))


def test_load_scene_check_prints_what_would_be_loaded(tmp_path):
    script = str(ROOT / "scripts" / "load_scene")
    run = subprocess.run([script, "--check", str(SCENES / "shelf.scene")], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert [line.split(":")[0] for line in run.stdout.splitlines()] == list(SHELF)
    assert "can: cylinder [0.03, 0.12] at [0.1, 0.6, 0.37]" in run.stdout
    bad = tmp_path / "bad.scene"
    bad.write_text(OLD_SCENE.replace("sphere\n0.25", "cone\n0.25 1"))
    run = subprocess.run([script, "--check", str(bad)], capture_output=True, text=True, timeout=60)
    assert run.returncode != 0 and "line 4, object 'ball': cones are not supported" in run.stderr


# --- applying to a Cell and to messages ----------------------------------------------------------------------------
def environment(cell):
    return [(o["name"], o["type"], o["dimensions"], o["pose"].tolist()) for o in cell.objects()]


def test_apply_to_cell_adds_and_replaces():
    cell = Cell.load()
    cell.add_object("old", "sphere", [0.1], pose([0, 1, 1]))
    cell.add_object("can", "sphere", [0.2], pose([0, 1, 2]))
    objects = load_scene_file(str(SCENES / "shelf.scene"))
    after = apply_to_cell(cell, objects)
    assert [o["name"] for o in after] == ["base_box", "ground", "old"] + list(SHELF)
    can = next(o for o in after if o["name"] == "can")
    assert (can["type"], can["dimensions"]) == ("cylinder", [0.03, 0.12])  # the scene's can replaced the sphere
    np.testing.assert_allclose(can["pose"], pose([0.1, 0.6, 0.37]), atol=1e-12)


def test_apply_to_cell_replace_keeps_only_the_configurations_objects():
    cell = Cell.load()
    cell.add_object("old", "sphere", [0.1], pose([0, 1, 1]))
    after = apply_to_cell(cell, parse_scene_text(OLD_SCENE), replace=True)
    assert [o["name"] for o in after] == ["base_box", "ground", "ball", "post"]


@pytest.mark.parametrize("replace", [False, True])
@pytest.mark.parametrize("held", [["old", "shelf_top", "last"],  # a scene object's name amid the cell's
                                  ["old", "last", "shelf_bottom"]])  # the scene's first object's name, last
def test_apply_to_cell_is_all_or_nothing(replace, held):
    """The third object is one the core refuses (a negative radius, past the parser): nothing changes, though the
    first two would have replaced objects the cell holds."""
    cell = Cell.load()
    for i, name in enumerate(held):
        cell.add_object(name, "sphere", [0.1], pose([0, 1, i]))
    before = environment(cell)
    objects = load_scene_file(str(SCENES / "shelf.scene"))
    objects[2] = SceneObject(objects[2].name, "sphere", [-0.1], objects[2].pose)
    with pytest.raises(SceneImportError, match=f"'{objects[2].name}': .*radius"):
        apply_to_cell(cell, objects, replace=replace)
    assert environment(cell) == before


def test_apply_to_cell_reports_what_the_core_refuses():
    cell = Cell.load()
    before = environment(cell)
    objects = parse_scene_text(OLD_SCENE) + [SceneObject("horn", "cone", [0.1, 0.2], np.eye(4))]
    with pytest.raises(SceneImportError, match="'horn'.*cone"):
        apply_to_cell(cell, objects)
    assert environment(cell) == before


def test_to_messages():
    objects = parse_scene_text(OLD_SCENE) + parse_scene_text(TETRA_SCENE)
    ball, post, tetra = to_messages(objects)
    assert (ball.name, ball.type, list(ball.dimensions)) == ("ball", "sphere", [0.25])
    assert (post.name, post.type, list(post.dimensions)) == ("post", "cylinder", [0.05, 0.4])
    o = post.pose.orientation
    np.testing.assert_allclose([o.x, o.y, o.z, o.w], [0, 0, S, S], atol=1e-12)
    np.testing.assert_allclose(matrix_from_pose(post.pose), objects[1].pose, atol=1e-12)
    assert ball.vertices == [] and ball.triangles == []
    assert [(v.x, v.y, v.z) for v in tetra.vertices] == [tuple(v) for v in TETRA_VERTICES]
    assert list(tetra.triangles) == [i for triangle in TETRA_TRIANGLES for i in triangle]
    assert tetra.mesh == ""


def test_scene_loader_node_answers_every_request():
    """The node's service handler (no master needed): scenes by path or text go to apply_environment as messages;
    bad requests, refused scenes and a failing apply_environment are answered, not raised."""
    import rospy

    from multi_arm_planner.scene_loader import SceneLoader
    from multi_arm_planner.srv import ApplyEnvironmentResponse, LoadSceneRequest

    applied = []

    def apply(objects, replace):
        applied.append(([o.name for o in objects], replace))
        return ApplyEnvironmentResponse(success=True, error="", objects=objects)

    loader = SceneLoader("world", apply)
    answer = loader.load(LoadSceneRequest(path=str(SCENES / "shelf_planning_scene.yaml"), replace=True))
    assert (answer.success, answer.error, [o.name for o in answer.objects]) == (True, "", list(SHELF))
    answer = loader.load(LoadSceneRequest(text=OLD_SCENE, format="scene"))
    assert answer.success and applied == [(list(SHELF), True), (["ball", "post"], False)]
    for request, words in [
            (LoadSceneRequest(), "path or its text"),
            (LoadSceneRequest(path=str(SCENES / "shelf.scene"), text=OLD_SCENE), "path or its text"),
            (LoadSceneRequest(text=OLD_SCENE), "needs its format"),
            (LoadSceneRequest(text=OLD_SCENE.replace("sphere\n0.25", "cone\n0.25 1"), format="scene"),
             "line 4, object 'ball': cones"),
            (LoadSceneRequest(path=str(SCENES / "missing.scene")), "cannot read")]:
        answer = loader.load(request)
        assert not answer.success and words in answer.error, answer.error
    assert len(applied) == 2
    answer = SceneLoader("table", apply).load(LoadSceneRequest(path=str(SCENES / "shelf_planning_scene.yaml")))
    assert not answer.success and "frame_id 'world' is not the cell frame 'table'" in answer.error

    def refuse(objects, replace):
        return ApplyEnvironmentResponse(success=False, error="environment object 'can': refused", objects=[])

    def fail(objects, replace):
        raise rospy.ServiceException("service apply_environment unavailable")

    answer = SceneLoader("world", refuse).load(LoadSceneRequest(text=OLD_SCENE, format="scene"))
    assert (answer.success, answer.error) == (False, "environment object 'can': refused")
    answer = SceneLoader("world", fail).load(LoadSceneRequest(text=OLD_SCENE, format="scene"))
    assert not answer.success and answer.error == "apply_environment: service apply_environment unavailable"


def test_apply_to_cell_mesh_and_its_restore():
    cell = Cell.load()
    tetra = apply_to_cell(cell, parse_scene_text(TETRA_SCENE))[-1]
    assert (tetra["name"], tetra["type"]) == ("tetra", "mesh")
    np.testing.assert_array_equal(tetra["vertices"], TETRA_VERTICES)
    np.testing.assert_array_equal(tetra["triangles"], TETRA_TRIANGLES)
    np.testing.assert_allclose(tetra["pose"], pose([0.5, 0, 0]), atol=1e-12)

    def shown(objects):
        return [(o["name"], o["type"], o["pose"].tolist(), o.get("vertices", np.zeros(0)).tolist()) for o in objects]

    before = shown(cell.objects())
    with pytest.raises(SceneImportError, match="'horn'"):
        apply_to_cell(cell, parse_scene_text(OLD_SCENE.replace("* ball", "* tetra"))
                      + [SceneObject("horn", "cone", [1, 1], np.eye(4))])
    assert shown(cell.objects()) == before
