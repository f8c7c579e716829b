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
    names, prefixes = set(), set()
    for i, arm in enumerate(arms):
        where = f"arms[{i}]"
        for key in ("name", "model", "prefix", "base_xyz", "base_rpy", "home"):
            if key not in arm:
                raise CellConfigError(f"{where}: missing '{key}'")
        # They become link, joint and topic names, and URDF text.
        for key, pattern in (("name", r"[A-Za-z][A-Za-z0-9_]*"), ("prefix", r"[A-Za-z0-9_]*")):
            if not isinstance(arm[key], str) or not re.fullmatch(pattern, arm[key]):
                raise CellConfigError(f"{where}.{key}: {arm[key]!r} must be letters, digits and underscores"
                                      + (", starting with a letter" if key == "name" else ""))
        if arm["name"] in names or arm["prefix"] in prefixes:
            raise CellConfigError(f"{where}: arm names and prefixes must be unique")
        names.add(arm["name"])
        prefixes.add(arm["prefix"])
        arm["base_xyz"] = _vector(arm["base_xyz"], 3, where + ".base_xyz")
        arm["base_rpy"] = _vector(arm["base_rpy"], 3, where + ".base_rpy")
    cfg.setdefault("frame", "world")
    cfg.setdefault("environment", [])
    cfg.setdefault("collision", {})
    return cfg
