"""Importing MoveIt planning scenes into the cell's environment (issue 13).

Two forms are read:

* MoveIt's `.scene` text (RViz's "Export scene", PlanningScene::saveGeometryToStream): the scene's name on the first
  line; then per object `* id`, its pose (two lines, `x y z` and `qx qy qz qw`; only in files of MoveIt versions
  whose objects have a pose), the number of shapes, per shape its text (shapes::saveAsText: `box` x y z, `sphere` r,
  `cylinder` radius length, `mesh` vertex and triangle counts then the vertices and the triangles' indices), its
  pose relative to the object's and its colour `r g b a`; then (versions with object poses) the number of
  subframes and each one's name and pose; a `.` ends the file. Its poses are in the cell frame.
* A moveit_msgs/PlanningScene as YAML, as a message's YAML dump or robowflex (MotionBenchMaker's problem sets) writes
  it: world.collision_objects with primitives, meshes and their poses, relative to the object's `pose` when given.

Both give a list of SceneObject in the cell's conventions (cylinder [radius, length]); a collision object of several
shapes becomes `id/0`, `id/1`, ... Anything the cell cannot hold (cones, planes, octomaps, attached objects, other
frames) is refused with a SceneImportError naming the object, and in a `.scene` file the line, before anything is
returned. `apply_to_cell` applies a list to an in-process Cell all or nothing; `to_messages` gives the
EnvironmentObject messages of the apply_environment service. ROS-free: only to_messages imports message classes."""

import dataclasses
import math
import os
import re

import numpy as np
import yaml


FORMATS = ("scene", "planning_scene")
EXTENSIONS = {".scene": "scene", ".yaml": "planning_scene", ".yml": "planning_scene"}
MIN_QUATERNION_NORM = 1e-12  # below this a quaternion names no rotation

# shape_msgs/SolidPrimitive: type ids, and how many dimensions each has.
PRIMITIVE_TYPES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone"}
PRIMITIVE_DIMENSIONS = {"box": 3, "sphere": 1, "cylinder": 2}
# moveit_msgs/CollisionObject operations.
OPERATIONS = {0: "add", 1: "remove", 2: "append", 3: "move"}


class SceneImportError(ValueError):
    """A scene that cannot be imported; the message names the object (and the line of a .scene file) and why."""


@dataclasses.dataclass
class SceneObject:
    """One obstacle: type box (dimensions [x, y, z]), sphere ([r]), cylinder ([radius, length] along local z) or mesh
    (its scale [1, 1, 1], vertices N x 3 in the object's frame, triangles M x 3 indices into them); pose a 4x4 in the
    scene's frame."""
    name: str
    type: str
    dimensions: list
    pose: np.ndarray
    vertices: np.ndarray = None
    triangles: np.ndarray = None


# --- shapes and poses, shared by both forms ------------------------------------------------------------------------
def _shape(kind, dimensions, where, vertices=None, triangles=None):
    """A SceneObject without name and pose yet, once its sizes (and a mesh's indices) are valid."""
    if not all(d > 0 for d in dimensions):
        raise SceneImportError(f"{where}: the {kind}'s sizes must be positive, got {dimensions}")
    if kind != "mesh":
        return SceneObject("", kind, list(dimensions), np.eye(4))
    vertices = np.array(vertices, dtype=float).reshape(-1, 3)
    triangles = np.array(triangles, dtype=np.int64).reshape(-1, 3)
    if len(vertices) < 3 or len(triangles) < 1:
        raise SceneImportError(f"{where}: a mesh needs at least 3 vertices and 1 triangle, got {len(vertices)} "
                               f"and {len(triangles)}")
    bad = np.argwhere((triangles < 0) | (triangles >= len(vertices)))
    if len(bad):
        triangle, corner = bad[0]
        raise SceneImportError(f"{where}: triangle {triangle} has vertex index {triangles[triangle, corner]}, "
                               f"out of range for {len(vertices)} vertices")
    return SceneObject("", "mesh", [1.0, 1.0, 1.0], np.eye(4), vertices, triangles)


def _pose(position, quaternion, where):
    """4x4 of a position and an (x, y, z, w) quaternion, which is normalised; a zero one is refused."""
    x, y, z, w = quaternion
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm < MIN_QUATERNION_NORM:
        raise SceneImportError(f"{where}: the orientation is a zero quaternion")
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w), position[0]],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w), position[1]],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y), position[2]],
                     [0.0, 0.0, 0.0, 1.0]])


def _named(shapes_by_id):
    """The SceneObjects of {object id: [shape]}: one shape keeps the id, several are id/0, id/1, ..."""
    objects, seen = [], set()
    for object_id, shapes in shapes_by_id.items():
        for index, shape in enumerate(shapes):
            shape.name = object_id if len(shapes) == 1 else f"{object_id}/{index}"
            if shape.name in seen:
                raise SceneImportError(f"object {object_id!r}: two objects would be named {shape.name!r}")
            seen.add(shape.name)
            objects.append(shape)
    return objects


# --- the .scene text -----------------------------------------------------------------------------------------------
class _SceneWords:
    """The words of a .scene file after its first line (the scene's name), read in order. MoveIt reads the file with
    `>>`, so line breaks matter only after `*` (the rest of that line is the object's id)."""

    def __init__(self, text):
        self.lines = text.splitlines()
        self.words = [(number, match.group(), match.end())
                      for number, line in enumerate(self.lines[1:], start=2) for match in re.finditer(r"\S+", line)]
        self.next = 0
        self.object_id = None  # the object being read, for the messages

    def where(self, line):
        return f"line {line}" + (f", object {self.object_id!r}" if self.object_id is not None else "")

    def word(self, what):
        """(line, word) of the next word."""
        if self.next == len(self.words):
            raise SceneImportError(f"{self.where(max(len(self.lines), 1))}: the file ends where {what} should be "
                                   "(truncated?)")
        line, word, _ = self.words[self.next]
        self.next += 1
        return line, word

    def rest_of_line(self):
        """The text after the word just read, to the end of its line, stripped."""
        line, _, end = self.words[self.next - 1]
        while self.next < len(self.words) and self.words[self.next][0] == line:
            self.next += 1
        return self.lines[line - 1][end:].strip()

    def numbers(self, count, what):
        values = []
        for _ in range(count):
            line, word = self.word(what)
            try:
                value = float(word)
            except ValueError:
                raise SceneImportError(f"{self.where(line)}: {what}: expected a number, got {word!r}") from None
            if not math.isfinite(value):
                raise SceneImportError(f"{self.where(line)}: {what}: {word!r} is not a finite number")
            values.append(value)
        return values

    def count(self, what):
        line, word = self.word(what)
        if not re.fullmatch("[0-9]+", word):
            raise SceneImportError(f"{self.where(line)}: {what}: expected a whole number, got {word!r}")
        return int(word)

    def pose(self, what):
        line = self.words[self.next][0] if self.next < len(self.words) else len(self.lines)
        position = self.numbers(3, f"{what} (x y z)")
        return _pose(position, self.numbers(4, f"{what} (qx qy qz qw)"), self.where(line))

    def shape(self):
        """The next shape, as shapes::saveAsText writes it."""
        line, kind = self.word("a shape type")
        where = self.where(line)
        if kind == "box":
            return _shape(kind, self.numbers(3, "the box's size (x y z)"), where)
        if kind == "sphere":
            return _shape(kind, self.numbers(1, "the sphere's radius"), where)
        if kind == "cylinder":
            return _shape(kind, self.numbers(2, "the cylinder's radius and length"), where)
        if kind == "mesh":
            vertex_count, triangle_count = self.count("the mesh's vertex count"), self.count("its triangle count")
            vertices = [self.numbers(3, f"mesh vertex {i}") for i in range(vertex_count)]
            triangles = [[self.count(f"mesh triangle {i}'s vertex index") for _ in range(3)]
                         for i in range(triangle_count)]
            return _shape(kind, [1.0, 1.0, 1.0], where, vertices, triangles)
        if kind in ("cone", "plane"):
            raise SceneImportError(f"{where}: {kind}s are not supported (the cell holds boxes, spheres, cylinders "
                                   "and meshes)")
        raise SceneImportError(f"{where}: unknown shape type {kind!r}")


def parse_scene_text(text, frame="world"):
    """[SceneObject] of MoveIt's .scene text, with and without object poses. Its poses are in the cell frame, so
    `frame` (the cell frame's name) changes nothing; it is taken for the same signature as the YAML parser's."""
    words = _SceneWords(text)
    # As MoveIt's loader tells the versions apart: with object poses, the line after the first `*` line is a
    # position (words separated by spaces), without them it is the number of shapes.
    first = next((i for i, line in enumerate(words.lines) if i > 0 and line.lstrip().startswith("*")), None)
    with_object_poses = first is not None and first + 1 < len(words.lines) and " " in words.lines[first + 1].strip()
    shapes_by_id = {}
    while True:
        words.object_id = None
        line, marker = words.word("'* <object id>' or the end marker '.'")
        if marker == ".":
            return _named(shapes_by_id)
        if marker != "*":
            raise SceneImportError(f"line {line}: unknown marker {marker!r} (expected '* <object id>' or '.')")
        object_id = words.rest_of_line()
        if not object_id:
            raise SceneImportError(f"line {line}: an object without an id")
        words.object_id = object_id
        object_pose = words.pose("the object's pose") if with_object_poses else np.eye(4)
        shapes = []
        for _ in range(words.count("the number of shapes")):
            shape = words.shape()
            shape.pose = object_pose @ words.pose("the shape's pose")
            words.numbers(4, "the colour (r g b a)")
            shapes.append(shape)
        if not shapes:
            raise SceneImportError(f"{words.where(line)}: the object has no shapes")
        if with_object_poses:
            for _ in range(words.count("the number of subframes")):  # names for poses on the object: no geometry
                words.word("a subframe's name")
                words.pose("the subframe's pose")
        shapes_by_id.pop(object_id, None)  # an id given again replaces the object, as in MoveIt's loader
        shapes_by_id[object_id] = shapes


# --- moveit_msgs/PlanningScene as YAML -----------------------------------------------------------------------------
def _yaml_number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneImportError(f"{where}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise SceneImportError(f"{where}: {value!r} is not a finite number")
    return float(value)


def _yaml_vector(node, keys, where):
    """The numbers of a geometry_msgs Point or Quaternion: a mapping {x, y, z[, w]} or (robowflex) a list."""
    if isinstance(node, dict) and set(node) == set(keys):
        node = [node[key] for key in keys]
    if not isinstance(node, list) or len(node) != len(keys):
        raise SceneImportError(f"{where}: expected {{{', '.join(keys)}}} or a list of {len(keys)} numbers, got "
                               f"{node!r}")
    return [_yaml_number(v, f"{where}.{key}") for key, v in zip(keys, node)]


def _yaml_pose(node, where, unset_is_identity=False):
    """4x4 of a geometry_msgs/Pose; a missing pose or orientation is the identity. unset_is_identity: a pose of all
    zeros (a message's unset field, which MoveIt reads as no pose) too."""
    if node is None:
        return np.eye(4)
    if not isinstance(node, dict):
        raise SceneImportError(f"{where}: expected {{position, orientation}}, got {node!r}")
    position = _yaml_vector(node.get("position", [0, 0, 0]), "xyz", f"{where}.position")
    quaternion = _yaml_vector(node.get("orientation", [0, 0, 0, 1]), "xyzw", f"{where}.orientation")
    if unset_is_identity and not any(position + quaternion):
        return np.eye(4)
    return _pose(position, quaternion, where)


def _yaml_list(node, where):
    if node is None:
        return []
    if not isinstance(node, list):
        raise SceneImportError(f"{where}: expected a list, got {node!r}")
    return node


def _enum_name(node, names):
    """The lower-case name of a message constant given as its number or (robowflex) its name; None if neither."""
    if isinstance(node, str):
        return node.lower()
    return names.get(node) if isinstance(node, int) and not isinstance(node, bool) else None


def _primitive(node, where):
    if not isinstance(node, dict):
        raise SceneImportError(f"{where}: expected {{type, dimensions}}, got {node!r}")
    kind = _enum_name(node.get("type"), PRIMITIVE_TYPES)
    if kind == "cone":
        raise SceneImportError(f"{where}: cones are not supported (the cell holds boxes, spheres and cylinders)")
    if kind not in PRIMITIVE_DIMENSIONS:
        raise SceneImportError(f"{where}: unknown primitive type {node.get('type')!r} (1 box, 2 sphere, 3 cylinder)")
    dimensions = [_yaml_number(d, f"{where}.dimensions") for d in _yaml_list(node.get("dimensions"), where)]
    if len(dimensions) != PRIMITIVE_DIMENSIONS[kind]:
        raise SceneImportError(f"{where}: a {kind} has {PRIMITIVE_DIMENSIONS[kind]} dimensions, got {dimensions}")
    if kind == "cylinder":
        dimensions.reverse()  # SolidPrimitive: [height, radius]; the cell: [radius, length]
    return _shape(kind, dimensions, where)


def _mesh(node, where):
    if not isinstance(node, dict):
        raise SceneImportError(f"{where}: expected {{vertices, triangles}}, got {node!r}")
    if "resource" in node:
        raise SceneImportError(f"{where}: meshes from files ({node['resource']!r}) are not supported; give the "
                               "vertices and triangles inline")
    vertices = [_yaml_vector(v, "xyz", f"{where}.vertices[{i}]")
                for i, v in enumerate(_yaml_list(node.get("vertices"), f"{where}.vertices"))]
    triangles = []
    for i, triangle in enumerate(_yaml_list(node.get("triangles"), f"{where}.triangles")):
        indices = triangle.get("vertex_indices") if isinstance(triangle, dict) else triangle  # robowflex: a list
        if (not isinstance(indices, list) or len(indices) != 3
                or not all(isinstance(k, int) and not isinstance(k, bool) for k in indices)):
            raise SceneImportError(f"{where}.triangles[{i}]: expected three vertex indices, got {triangle!r}")
        triangles.append(indices)
    return _shape("mesh", [1.0, 1.0, 1.0], where, vertices, triangles)


def _operation(node, where):
    """'add' or 'append' of a CollisionObject's operation (a number, or robowflex's name); others are refused."""
    name = _enum_name(node, OPERATIONS)
    if name in ("add", "append"):
        return name
    if name in ("remove", "move"):
        raise SceneImportError(f"{where}: operation {name.upper()} is not supported: a scene can only add objects "
                               "(ADD or APPEND); remove or move objects through edit_environment")
    raise SceneImportError(f"{where}: unknown operation {node!r} (0 ADD, 1 REMOVE, 2 APPEND, 3 MOVE)")


def _collision_object(node, index, frame):
    """(id, operation, [shape]) of one world.collision_objects entry, its shapes posed in the cell frame."""
    where = f"world.collision_objects[{index}]"
    if not isinstance(node, dict):
        raise SceneImportError(f"{where}: expected a collision object, got {node!r}")
    object_id = node.get("id")
    if not isinstance(object_id, str) or not object_id:
        raise SceneImportError(f"{where}: a collision object needs an id")
    where = f"collision object {object_id!r} ({where})"
    operation = _operation(node.get("operation", 0), where)
    header = node.get("header") or {}
    if not isinstance(header, dict):
        raise SceneImportError(f"{where}: header must be a mapping, got {header!r}")
    frame_id = str(header.get("frame_id") or "").lstrip("/")
    if frame_id not in ("", frame):
        raise SceneImportError(f"{where}: frame_id {frame_id!r} is not the cell frame {frame!r} (only objects in the "
                               "cell frame can be imported)")
    if _yaml_list(node.get("planes"), f"{where}.planes"):
        raise SceneImportError(f"{where}: planes are not supported (the cell holds no unbounded shapes)")
    object_pose = _yaml_pose(node.get("pose"), f"{where}.pose", unset_is_identity=True)
    shapes = []
    for shapes_key, poses_key, read in (("primitives", "primitive_poses", _primitive), ("meshes", "mesh_poses", _mesh)):
        nodes = _yaml_list(node.get(shapes_key), f"{where}.{shapes_key}")
        poses = _yaml_list(node.get(poses_key), f"{where}.{poses_key}")
        if len(poses) > len(nodes):
            raise SceneImportError(f"{where}: {len(poses)} {poses_key} for {len(nodes)} {shapes_key}")
        for i, shape_node in enumerate(nodes):
            shape = read(shape_node, f"{where}.{shapes_key}[{i}]")
            # As MoveIt: a shape without a pose is at the object's origin.
            shape_pose = _yaml_pose(poses[i], f"{where}.{poses_key}[{i}]") if i < len(poses) else np.eye(4)
            shape.pose = object_pose @ shape_pose
            shapes.append(shape)
    if not shapes:
        raise SceneImportError(f"{where}: the object has no primitives or meshes")
    return object_id, operation, shapes


def parse_planning_scene_yaml(text, frame="world"):
    """[SceneObject] of a moveit_msgs/PlanningScene as YAML; `frame` is the cell frame (an empty frame_id means it).
    Only world.collision_objects is read; octomaps and attached objects are refused, the rest is ignored."""
    try:
        scene = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise SceneImportError(f"not valid YAML: {e}") from None
    if not isinstance(scene, dict):
        raise SceneImportError("a PlanningScene must be a mapping (with world.collision_objects)")
    world = scene.get("world") or {}
    robot_state = scene.get("robot_state") or {}
    if not isinstance(world, dict) or not isinstance(robot_state, dict):
        raise SceneImportError("world and robot_state must be mappings")
    octomap = world.get("octomap")
    if isinstance(octomap, dict) and isinstance(octomap.get("octomap"), dict):
        octomap = octomap["octomap"]  # an OctomapWithPose wraps the Octomap
    if isinstance(octomap, dict) and octomap.get("data"):
        raise SceneImportError("world.octomap holds an octomap: octomaps are not supported; give the obstacles as "
                               "collision objects")
    attached = _yaml_list(robot_state.get("attached_collision_objects"), "robot_state.attached_collision_objects")
    if attached:
        objects = [a.get("object") if isinstance(a, dict) else None for a in attached]
        ids = ", ".join(repr(o.get("id", "?")) if isinstance(o, dict) else "'?'" for o in objects)
        raise SceneImportError(f"robot_state.attached_collision_objects holds {ids}: attached objects are not "
                               "imported; attach them through the attach API")
    shapes_by_id = {}
    for index, node in enumerate(_yaml_list(world.get("collision_objects"), "world.collision_objects")):
        object_id, operation, shapes = _collision_object(node, index, frame)
        if operation == "add":
            shapes_by_id.pop(object_id, None)  # ADD replaces an object of the same id, APPEND adds to it
        shapes_by_id.setdefault(object_id, []).extend(shapes)
    return _named(shapes_by_id)


# --- files ---------------------------------------------------------------------------------------------------------
def scene_format(path, format=""):
    """'scene' or 'planning_scene': `format` when given, else by the path's extension."""
    if format:
        if format not in FORMATS:
            raise SceneImportError(f"unknown scene format {format!r} (scene or planning_scene)")
        return format
    extension = os.path.splitext(path)[1].lower()
    if extension not in EXTENSIONS:
        raise SceneImportError(f"cannot tell the format of {path!r} from its extension (.scene, .yaml or .yml): "
                               "give the format, scene or planning_scene")
    return EXTENSIONS[extension]


def parse_text(text, format, frame="world"):
    """[SceneObject] of a scene's text in `format` ('scene' or 'planning_scene')."""
    parse = {"scene": parse_scene_text, "planning_scene": parse_planning_scene_yaml}.get(format)
    if parse is None:
        raise SceneImportError(f"unknown scene format {format!r} (scene or planning_scene)")
    return parse(text, frame)


def read_scene_file(path, format=""):
    """(text, format) of a scene file; format 'scene', 'planning_scene' or '' (by the extension)."""
    format = scene_format(path, format)
    try:
        with open(path, encoding="utf-8") as f:
            return f.read(), format
    except (OSError, UnicodeDecodeError) as e:
        raise SceneImportError(f"cannot read the scene file {path!r}: {e}") from None


def load_scene_file(path, format="", frame="world"):
    """[SceneObject] of a scene file; format 'scene', 'planning_scene' or '' (by the extension: .scene, .yaml,
    .yml). Errors name the file."""
    text, format = read_scene_file(path, format)
    try:
        return parse_text(text, format, frame)
    except SceneImportError as e:
        raise SceneImportError(f"{path}: {e}") from None


# --- applying ------------------------------------------------------------------------------------------------------
def apply_to_cell(cell, objects, replace=False):
    """Adds the SceneObjects to an in-process Cell, all or nothing: an object whose name exists replaces it (one of
    the same shape is only moved, so a configured object keeps its standing); with replace, every object added at
    run time (not the configuration's own) is removed first. Tried on a copy of the cell first: when the cell refuses
    an object, it is left as it was and SceneImportError says which and why. Returns cell.objects()."""
    from .environment_mirror import EnvironmentEntry, apply_environment

    own = set(cell.configured_objects())
    incoming = {o.name for o in objects}
    wanted = [EnvironmentEntry(o["name"], o["type"], o["dimensions"], o["pose"], o.get("mesh", ""),
                               o.get("vertices"), o.get("triangles"))
              for o in cell.objects() if o["name"] not in incoming and not (replace and o["name"] not in own)]
    scene = [EnvironmentEntry(o.name, o.type, o.dimensions, o.pose, "", o.vertices, o.triangles) for o in objects]
    try:
        apply_environment(cell.copy(), wanted + scene)
    except ValueError:
        # Which object the cell refuses: what it holds already is valid, then the scene's objects one more at a time
        # (the whole scene at once above, so a scene the cell takes costs one call).
        trial = cell.copy()
        for k, o in enumerate(objects):
            try:
                apply_environment(trial, wanted + scene[:k + 1])
            except ValueError as e:
                raise SceneImportError(f"object {o.name!r}: {e} (nothing was changed)") from None
    apply_environment(cell, wanted + scene)
    return cell.objects()


def to_messages(objects):
    """The multi_arm_planner/EnvironmentObject messages of SceneObjects (for apply_environment)."""
    from .environment_mirror import object_msg

    return [object_msg(o.name, o.type, o.dimensions, o.pose, vertices=o.vertices if o.type == "mesh" else None,
                       triangles=o.triangles) for o in objects]
