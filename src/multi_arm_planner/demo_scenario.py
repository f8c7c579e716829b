"""The harvest demo's scenario files (format: docs/demo.md): parsing and validation into a Scenario, ROS-free.

A fruit without `expect` is expected `reached`: every goal's outcome is judged."""

import dataclasses
import math
import os
import re

import numpy as np
import yaml

from .goal_events import OUTCOMES, REACHED

PLANNERS = ("rrt", "rrt_star", "birrt", "birrt_star")
SHAPES = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"), "capsule": ("radius", "length")}


class ScenarioError(ValueError):
    """The scenario file is malformed; the message says where and what."""


@dataclasses.dataclass
class Obstacle:
    """An environment object of the scenario: type and dimensions as EnvironmentObject.msg has them, 4x4 pose."""
    name: str
    type: str
    dimensions: list
    pose: np.ndarray


@dataclasses.dataclass
class Fruit:
    """One goal of the scenario: the tool pose that picks the fruit (xyz, rpy in the world frame), who may take it,
    its priority, its wave (sent once every fruit of the earlier waves has an outcome), and what should become of
    it (expect: an outcome; `reached` unless the file says otherwise)."""
    name: str
    xyz: list
    rpy: list
    assign_to: str = ""
    priority: int = 0
    wave: int = 0
    expect: str = REACHED

    @property
    def pose(self):
        return pose_matrix(self.xyz, self.rpy)


@dataclasses.dataclass
class Scenario:
    name: str
    description: str
    planner: str
    timeout: float   # s for the whole harvest
    canopy: list     # [Obstacle]
    fruit: list      # [Fruit], in file order


def rotation_rpy(rpy):
    """The URDF convention (as config/two_arms.yaml): roll about x, then pitch about y, then yaw about z, fixed axes."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def pose_matrix(xyz, rpy):
    m = np.eye(4)
    m[:3, :3] = rotation_rpy(rpy)
    m[:3, 3] = xyz
    return m


def _mapping(value, where, required, optional):
    if not isinstance(value, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {type(value).__name__} {value!r}")
    unknown = [k for k in value if k not in required and k not in optional]
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(map(repr, unknown))} "
                            f"(allowed: {', '.join(list(required) + list(optional))})")
    missing = [k for k in required if k not in value]
    if missing:
        raise ScenarioError(f"{where}: missing key(s) {', '.join(map(repr, missing))}")
    return value


def _number(value, where, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(f"{where}: must be positive, got {value!r}")
    return float(value)


def _vector(value, n, where):
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"{where}: expected a list of {n} numbers, got {value!r}")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def _string(value, where):
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: expected a string, got {value!r}")
    return value


def _integer(value, where, low, high=None):
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        bounds = f">= {low}" if high is None else f"{low}..{high}"
        raise ScenarioError(f"{where}: expected an integer {bounds}, got {value!r}")
    return value


def _name(value, where, seen):
    name = _string(value, where)
    if not re.fullmatch(r"[A-Za-z0-9_\-]+", name):
        raise ScenarioError(f"{where}: {name!r} must be letters, digits, '_' or '-'")
    if name in seen:
        raise ScenarioError(f"{where}: {name!r} is used twice")
    seen.add(name)
    return name


def _obstacle(entry, where, seen, cell_objects):
    _mapping(entry, where, ("name", "type", "xyz"), ("size", "radius", "length", "rpy"))
    name = _name(entry["name"], where + ".name", seen)
    if name in cell_objects:
        raise ScenarioError(f"{where}.name: the cell already has an object {name!r}")
    kind = _string(entry["type"], where + ".type")
    if kind not in SHAPES:
        raise ScenarioError(f"{where}.type: {kind!r} is not one of {', '.join(SHAPES)}")
    given = {k for k in ("size", "radius", "length") if k in entry}
    if given != set(SHAPES[kind]):
        raise ScenarioError(f"{where}: a {kind} takes exactly {' and '.join(SHAPES[kind])}, got "
                            f"{', '.join(sorted(given)) or 'none'}")
    if kind == "box":
        dimensions = _vector(entry["size"], 3, where + ".size")
        if min(dimensions) <= 0:
            raise ScenarioError(f"{where}.size: every side must be positive, got {entry['size']!r}")
    else:
        dimensions = [_number(entry[k], f"{where}.{k}", positive=True) for k in SHAPES[kind]]
    pose = pose_matrix(_vector(entry["xyz"], 3, where + ".xyz"),
                       _vector(entry.get("rpy", [0, 0, 0]), 3, where + ".rpy"))
    return Obstacle(name, kind, dimensions, pose)


def _fruit(entry, where, seen, arms):
    _mapping(entry, where, ("name", "xyz", "rpy"), ("assign_to", "priority", "wave", "expect"))
    assign_to = _string(entry.get("assign_to", ""), where + ".assign_to")
    if assign_to and assign_to not in arms:
        raise ScenarioError(f"{where}.assign_to: unknown arm {assign_to!r} (expected '' or one of {', '.join(arms)})")
    priority = _integer(entry.get("priority", 0), where + ".priority", 0, 255)  # GoalPose's uint8
    wave = _integer(entry.get("wave", 0), where + ".wave", 0)
    expect = entry.get("expect", REACHED)
    if expect not in OUTCOMES:
        raise ScenarioError(f"{where}.expect: {expect!r} is not one of {', '.join(OUTCOMES)}")
    return Fruit(_name(entry["name"], where + ".name", seen), _vector(entry["xyz"], 3, where + ".xyz"),
                 _vector(entry["rpy"], 3, where + ".rpy"), assign_to, priority, wave, expect)


def parse_scenario(text, arms, cell_objects=()):
    """A Scenario from YAML text, for a cell with these arm names whose environment already holds objects of the
    names `cell_objects`; ScenarioError says what is wrong and where (a key path such as fruit[3].assign_to)."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ScenarioError(f"not valid YAML: {e}") from None
    _mapping(data, "the scenario", ("name", "fruit"), ("description", "planner", "timeout", "canopy"))
    name = _string(data["name"], "name")
    description = _string(data.get("description", ""), "description")
    planner = _string(data.get("planner", "birrt"), "planner")
    if planner not in PLANNERS:
        raise ScenarioError(f"planner: {planner!r} is not one of {', '.join(PLANNERS)}")
    canopy, fruit = data.get("canopy", []), data["fruit"]
    if not isinstance(canopy, list):
        raise ScenarioError(f"canopy: expected a list of objects, got {canopy!r}")
    if not isinstance(fruit, list) or not fruit:
        raise ScenarioError(f"fruit: expected a non-empty list of fruit, got {fruit!r}")
    seen = set()
    canopy = [_obstacle(o, f"canopy[{i}]", seen, set(cell_objects)) for i, o in enumerate(canopy)]
    seen = set()
    fruit = [_fruit(f, f"fruit[{i}]", seen, arms) for i, f in enumerate(fruit)]
    timeout = _number(data.get("timeout", 60.0 + 10.0 * len(fruit)), "timeout", positive=True)
    return Scenario(name, description, planner, timeout, canopy, fruit)


def load_scenario(path, cell):
    """The Scenario in file `path` for `cell`; ScenarioError names the file."""
    if not os.path.isfile(path):
        raise ScenarioError(f"scenario file {path!r} does not exist")
    with open(path) as f:
        text = f.read()
    try:
        return parse_scenario(text, cell.arms, [o["name"] for o in cell.objects()])
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None
