"""The cell configuration file: which arms stand where, and what surrounds them.

ROS-free. The same YAML text is handed to the C++ core (which reads the arms, the
environment and the collision settings from it) and to the URDF generator (which
reads the arm models and base poses)."""

import math
import os
import re

import yaml

PACKAGE_DIR = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
DEFAULT_CONFIG = os.path.join(PACKAGE_DIR, "config", "two_arms.yaml")
MODELS_DIR = os.path.join(PACKAGE_DIR, "config", "models")
PARAMETER_URDF, PARAMETER_SRDF = "robot_description", "robot_description_semantic"


class CellConfigError(ValueError):
    """The cell configuration is malformed; the message says where."""


def _vector(value, length, where):
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise CellConfigError(f"{where}: expected a list of {length} numbers, got {value!r}")
    try:
        out = [float(v) for v in value]
    except (TypeError, ValueError):
        raise CellConfigError(f"{where}: expected numbers, got {value!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise CellConfigError(f"{where}: numbers must be finite, got {value!r}")
    return out


def resolve_path(value, where):
    """A file named in the configuration: absolute, file://, package://<package>/... or relative to this package's
    directory (as launch files take `config:=`). CellConfigError when it does not exist."""
    if not isinstance(value, str) or not value:
        raise CellConfigError(f"{where}: expected a file name, got {value!r}")
    path = value
    if value.startswith("file://"):
        path = value[len("file://"):]
    elif value.startswith("package://"):
        package, _, inside = value[len("package://"):].partition("/")
        if package == os.path.basename(PACKAGE_DIR) or package == "multi_arm_planner":
            path = os.path.join(PACKAGE_DIR, inside)
        else:
            try:
                import rospkg

                path = os.path.join(rospkg.RosPack().get_path(package), inside)
            except Exception as e:  # rospkg missing or the package unknown
                raise CellConfigError(f"{where}: cannot find package {package!r} ({e})") from None
    elif not os.path.isabs(value):
        path = os.path.join(PACKAGE_DIR, value)
    if not os.path.isfile(path):
        raise CellConfigError(f"{where}: no file {path}")
    return os.path.abspath(path)


def load_model(name):
    """Reads config/models/<name>.yaml: an arm's serial chain and its collision shapes."""
    if not isinstance(name, str) or not name.replace("_", "").isalnum():
        raise CellConfigError(f"arm model name {name!r} must be letters, digits and underscores")
    path = os.path.join(MODELS_DIR, name + ".yaml")
    if not os.path.isfile(path):
        raise CellConfigError(f"unknown arm model {name!r}: no file {path}")
    with open(path) as f:
        model = yaml.safe_load(f)
    for key in ("base_link", "tool_link", "joints", "collision"):
        if key not in model:
            raise CellConfigError(f"model {name}: missing '{key}'")
    return model


def load(path=None):
    """Reads and validates a cell configuration; returns (dict, yaml_text)."""
    path = path or DEFAULT_CONFIG
    if not os.path.isfile(path):
        raise CellConfigError(f"cell configuration {path!r} does not exist")
    with open(path) as f:
        text = f.read()
    return parse(text), text


def parse(text):
    try:
        cfg = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise CellConfigError(f"cell configuration is not valid YAML: {e}") from None
    if not isinstance(cfg, dict):
        raise CellConfigError("cell configuration must be a mapping")
    arms = cfg.get("arms")
    if not isinstance(arms, list) or not arms:
        raise CellConfigError("cell configuration needs a non-empty 'arms' list")
    # The word robot_description (robot_description_semantic): the description already on the parameter server, as
    # given (urdf_generator reads it).
    if "urdf" in cfg and cfg["urdf"] != PARAMETER_URDF:
        cfg["urdf"] = resolve_path(cfg["urdf"], "urdf")
    if "srdf" in cfg and cfg["srdf"] != PARAMETER_SRDF:
        cfg["srdf"] = resolve_path(cfg["srdf"], "srdf")
    names, prefixes = set(), set()
    for i, arm in enumerate(arms):
        where = f"arms[{i}]"
        if not isinstance(arm, dict):
            raise CellConfigError(f"{where}: expected a mapping")
        # Three kinds of arm: a model of this package, an arm's own URDF mounted by a pose, or an arm of the cell's
        # URDF (top-level `urdf`), named by its links.
        if "urdf" in cfg:
            needed = ("name", "base_link", "home")
            for key in ("model", "urdf"):
                if key in arm:
                    raise CellConfigError(f"{where}: '{key}' does not go with the cell's own 'urdf'")
        else:
            needed = ("name", "urdf" if "urdf" in arm else "model", "prefix", "base_xyz", "base_rpy", "home")
        for key in needed:
            if key not in arm:
                raise CellConfigError(f"{where}: missing '{key}'")
        arm.setdefault("prefix", "")
        # They become link, joint and topic names, and URDF text.
        for key, pattern in (("name", r"[A-Za-z][A-Za-z0-9_]*"), ("prefix", r"[A-Za-z0-9_]*")):
            if not isinstance(arm[key], str) or not re.fullmatch(pattern, arm[key]):
                raise CellConfigError(f"{where}.{key}: {arm[key]!r} must be letters, digits and underscores"
                                      + (", starting with a letter" if key == "name" else ""))
        if arm["name"] in names or (arm["prefix"] and arm["prefix"] in prefixes):
            raise CellConfigError(f"{where}: arm names and prefixes must be unique")
        names.add(arm["name"])
        prefixes.add(arm["prefix"])
        semantic = "srdf" in cfg or "srdf" in arm or cfg.get("urdf") == PARAMETER_URDF  # robot_description_semantic
        if isinstance(arm["home"], str) and not semantic:
            raise CellConfigError(f"{where}.home: {arm['home']!r} names a group_state, but there is no 'srdf'")
        for key in ("urdf", "srdf"):
            if key in arm:
                arm[key] = resolve_path(arm[key], f"{where}.{key}")
        if "base_xyz" in arm:
            arm["base_xyz"] = _vector(arm["base_xyz"], 3, where + ".base_xyz")
            arm["base_rpy"] = _vector(arm.get("base_rpy", [0.0, 0.0, 0.0]), 3, where + ".base_rpy")
    cfg.setdefault("frame", "world")
    cfg.setdefault("environment", [])
    cfg.setdefault("collision", {})
    return cfg
