"""The scenario files the throughput benchmark runs (config/scenarios/*.yaml, the demo's format, docs/demo.md),
read with the same keys as the demo's loader but without depending on where that loader lives:
name, description, planner, timeout, canopy [name, type, xyz, rpy, size | radius, length],
fruit [name, xyz, rpy, assign_to, priority, wave, expect]. Bad input raises ScenarioError naming the key."""
import math

import yaml

from multi_arm_planner.goal_events import OUTCOMES
from multi_arm_planner.goal_input import quaternion_from_matrix

try:  # the demo's one rpy convention (URDF's), wherever the demo's modules keep it
    from multi_arm_planner.demo_scenario import pose_matrix, rotation_rpy
except ImportError:
    from multi_arm_planner.demo import pose_matrix, rotation_rpy

SHAPES = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length"), "capsule": ("radius", "length")}
PLANNERS = ("rrt", "rrt_star", "birrt", "birrt_star")


class ScenarioError(ValueError):
    pass


def pose_list(xyz, rpy):
    """[x, y, z, qx, qy, qz, qw] (a geometry_msgs/Pose as plain numbers)."""
    return list(xyz) + [float(v) for v in quaternion_from_matrix(rotation_rpy(rpy))]


def _keys(entry, where, required, optional):
    if not isinstance(entry, dict):
        raise ScenarioError(f"{where}: expected a mapping, got {entry!r}")
    unknown = sorted(set(entry) - set(required) - set(optional))
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {', '.join(unknown)}")
    missing = [k for k in required if k not in entry]
    if missing:
        raise ScenarioError(f"{where}: missing key(s) {', '.join(missing)}")


def _vector(value, n, where, positive=False):
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)):
        raise ScenarioError(f"{where}: expected a list of {n} finite numbers, got {value!r}")
    if positive and min(value) <= 0:
        raise ScenarioError(f"{where}: must be positive, got {value!r}")
    return [float(v) for v in value]


def _integer(value, where, low, high):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ScenarioError(f"{where}: expected an integer {low}..{high}, got {value!r}")
    return value


def _unique_name(entry, where, seen):
    name = entry["name"]
    if not isinstance(name, str) or not name or name in seen:
        raise ScenarioError(f"{where}.name: {name!r} is not a name or is used twice")
    seen.add(name)
    return name


def parse_scenario(text, arms):
    """The scenario in YAML `text` for a cell with these arm names, as plain data: {"name", "description",
    "planner", "timeout", "canopy": [{"name", "type", "dimensions", "pose": [x, y, z, qx, qy, qz, qw], "matrix"}],
    "fruit": [{"name", "xyz", "rpy", "pose", "matrix", "assign_to", "priority", "wave", "expect"}]}."""
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ScenarioError(f"not valid YAML: {e}") from None
    _keys(data, "the scenario", ("name", "fruit"), ("description", "planner", "timeout", "canopy"))
    planner = data.get("planner", "birrt")
    if planner not in PLANNERS:
        raise ScenarioError(f"planner: {planner!r} is not one of {', '.join(PLANNERS)}")
    canopy, fruit = data.get("canopy") or [], data["fruit"]
    if not isinstance(canopy, list):
        raise ScenarioError(f"canopy: expected a list, got {canopy!r}")
    if not isinstance(fruit, list) or not fruit:
        raise ScenarioError(f"fruit: expected a non-empty list, got {fruit!r}")
    seen, objects = set(), []
    for i, o in enumerate(canopy):
        where = f"canopy[{i}]"
        _keys(o, where, ("name", "type", "xyz"), ("rpy", "size", "radius", "length"))
        kind = o["type"]
        if kind not in SHAPES:
            raise ScenarioError(f"{where}.type: {kind!r} is not one of {', '.join(SHAPES)}")
        given = {k for k in ("size", "radius", "length") if k in o}
        if given != set(SHAPES[kind]):
            raise ScenarioError(f"{where}: a {kind} takes exactly {' and '.join(SHAPES[kind])}")
        dims = (_vector(o["size"], 3, where + ".size", positive=True) if kind == "box" else
                [_vector([o[k]], 1, f"{where}.{k}", positive=True)[0] for k in SHAPES[kind]])
        xyz, rpy = _vector(o["xyz"], 3, where + ".xyz"), _vector(o.get("rpy", [0, 0, 0]), 3, where + ".rpy")
        objects.append({"name": _unique_name(o, where, seen), "type": kind, "dimensions": dims,
                        "pose": pose_list(xyz, rpy), "matrix": pose_matrix(xyz, rpy)})
    seen, goals = set(), []
    for i, f in enumerate(fruit):
        where = f"fruit[{i}]"
        _keys(f, where, ("name", "xyz", "rpy"), ("assign_to", "priority", "wave", "expect"))
        assign_to = f.get("assign_to", "")
        if assign_to != "" and assign_to not in arms:
            raise ScenarioError(f"{where}.assign_to: {assign_to!r} is not '' or one of {', '.join(arms)}")
        expect = f.get("expect")
        if expect is not None and expect not in OUTCOMES:
            raise ScenarioError(f"{where}.expect: {expect!r} is not one of {', '.join(OUTCOMES)}")
        xyz, rpy = _vector(f["xyz"], 3, where + ".xyz"), _vector(f["rpy"], 3, where + ".rpy")
        goals.append({"name": _unique_name(f, where, seen), "xyz": xyz, "rpy": rpy,
                      "pose": pose_list(xyz, rpy), "matrix": pose_matrix(xyz, rpy),
                      "assign_to": assign_to, "priority": _integer(f.get("priority", 0), where + ".priority", 0, 255),
                      "wave": _integer(f.get("wave", 0), where + ".wave", 0, 10 ** 6), "expect": expect})
    timeout = data.get("timeout", 60.0 + 10.0 * len(goals))
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not timeout > 0:
        raise ScenarioError(f"timeout: expected a positive number of seconds, got {timeout!r}")
    return {"name": str(data["name"]), "description": str(data.get("description", "")), "planner": planner,
            "timeout": float(timeout), "canopy": objects, "fruit": goals}


def load_scenario(path, arms):
    try:
        with open(path) as f:
            text = f.read()
    except OSError as e:
        raise ScenarioError(f"{path}: {e.strerror}") from None
    try:
        return parse_scenario(text, arms)
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None


def waves(scenario):
    """The fruit in sending order, grouped by wave (ascending; file order within a wave)."""
    numbers = sorted({f["wave"] for f in scenario["fruit"]})
    return [[f for f in scenario["fruit"] if f["wave"] == w] for w in numbers]
