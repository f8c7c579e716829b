"""Generates the cell's URDF from its configuration (Debian has no xacro).

Each arm's chain comes from config/models/<model>.yaml, prefixed and mounted on `world`
at its base pose. URDF has no capsule: a capsule is written as a <collision> named
"capsule..." holding a cylinder (radius, length of the straight part); the core reads it
back as a capsule, and the visual shows the cylinder with its two end spheres."""

import os
import xml.etree.ElementTree as ET
from xml.sax.saxutils import quoteattr

from . import cell_config


def _f(values):
    return " ".join(repr(float(v)) for v in values)


def _origin(shape):
    return f'<origin xyz="{_f(shape.get("xyz", [0, 0, 0]))}" rpy="{_f(shape.get("rpy", [0, 0, 0]))}"/>'


def _geometry(kind, shape):
    if kind == "box":
        return f'<box size="{_f(shape["size"])}"/>'
    if kind == "sphere":
        return f'<sphere radius="{float(shape["radius"])!r}"/>'
    if kind in ("cylinder", "capsule"):
        return f'<cylinder radius="{float(shape["radius"])!r}" length="{float(shape["length"])!r}"/>'
    raise cell_config.CellConfigError(f"unknown collision shape type {kind!r}")


def _link(name, shapes, colour):
    out = [f"  <link name={quoteattr(name)}>"]
    for i, shape in enumerate(shapes):
        kind = shape["type"]
        geometry = _geometry(kind, shape)
        out.append(f'    <collision name="{kind}_{i}">{_origin(shape)}<geometry>{geometry}</geometry></collision>')
        out.append(f'    <visual>{_origin(shape)}<geometry>{geometry}</geometry>'
                   f'<material name="{colour}"/></visual>')
    out.append("  </link>")
    return out


def _read_xml(path, what):
    try:
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        raise cell_config.CellConfigError(f"{what} {path}: {e}") from None


def _absolute_meshes(robot, directory):
    """Mesh file names relative to the URDF's own directory become file:// URIs (the cell's URDF lives elsewhere)."""
    for mesh in robot.iter("mesh"):
        name = mesh.get("filename", "")
        if name and "://" not in name and not os.path.isabs(name):
            mesh.set("filename", "file://" + os.path.abspath(os.path.join(directory, name)))


def _prefixed_arm(arm, frame):
    """The elements of an arm's own URDF with every link, joint and material name prefixed, mounted on `frame` at
    the arm's base pose by a fixed joint. Only links, joints and materials are kept (transmissions and gazebo tags
    name joints of the arm's own namespace and mean nothing to the cell)."""
    robot = _read_xml(arm["urdf"], f"arm {arm['name']}: URDF")
    _absolute_meshes(robot, os.path.dirname(arm["urdf"]))
    prefix = arm["prefix"]
    children = {c.get("link") for j in robot.findall("joint") for c in j.findall("child")}
    roots = [link.get("name") for link in robot.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise cell_config.CellConfigError(f"arm {arm['name']}: URDF {arm['urdf']} has {len(roots)} root links")
    for element in robot.iter():
        if element.tag in ("link", "joint", "material") and element.get("name"):
            element.set("name", prefix + element.get("name"))
        if element.tag in ("parent", "child") and element.get("link"):
            element.set("link", prefix + element.get("link"))
        if element.tag == "mimic" and element.get("joint"):
            element.set("joint", prefix + element.get("joint"))
    kept = [e for e in robot if e.tag in ("link", "joint", "material")]
    mount = (f'<joint name="{prefix}base_mount_joint" type="fixed"><parent link={quoteattr(frame)}/>'
             f'<child link="{prefix}{roots[0]}"/>'
             f'<origin xyz="{_f(arm["base_xyz"])}" rpy="{_f(arm["base_rpy"])}"/></joint>')
    return ["  " + ET.tostring(e, encoding="unicode").strip() for e in kept] + ["  " + mount]


def _parameter(name, required):
    """A description on the parameter server (relative names in the node's namespace), as given."""
    import rospy

    try:
        return rospy.get_param(name) if required else rospy.get_param(name, "")
    except KeyError:
        raise cell_config.CellConfigError(f"urdf: the configuration takes the robot from the parameter "
                                          f"{rospy.resolve_name(name)}, which is not set") from None
    except OSError as e:  # no master to ask
        raise cell_config.CellConfigError(f"urdf: {name} is read from the ROS parameter server: {e}") from None


def generate(cfg):
    """Returns the URDF text for a parsed cell configuration: the robot_description parameter as given when the
    configuration says `urdf: robot_description`, the cell's own URDF file when it names one (mesh paths made
    absolute), else the arms' models and own URDFs mounted at their base poses."""
    if cfg.get("urdf") == cell_config.PARAMETER_URDF:
        return _parameter(cell_config.PARAMETER_URDF, required=True)
    if "urdf" in cfg:
        robot = _read_xml(cfg["urdf"], "URDF")
        _absolute_meshes(robot, os.path.dirname(cfg["urdf"]))
        return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"
    lines = ['<?xml version="1.0"?>',
             f'<!-- Generated by multi_arm_planner/urdf_generator.py from the cell configuration. Do not edit. -->',
             f'<robot name={quoteattr(cfg.get("name", "cell"))}>',
             '  <material name="arm"><color rgba="0.7 0.7 0.75 1"/></material>',
             '  <material name="joint"><color rgba="0.2 0.4 0.8 1"/></material>',
             f'  <link name={quoteattr(cfg["frame"])}/>']
    for arm in cfg["arms"]:
        if "urdf" in arm:
            lines += _prefixed_arm(arm, cfg["frame"])
            continue
        model = cell_config.load_model(arm["model"])
        prefix = arm["prefix"]
        links = [model["base_link"]] + [j["child"] for j in model["joints"]]
        for link in links:
            lines += _link(prefix + link, model["collision"].get(link, []), "arm")
        lines.append(f'  <joint name="{prefix}base_mount_joint" type="fixed">'
                     f'<parent link={quoteattr(cfg["frame"])}/><child link="{prefix}{model["base_link"]}"/>'
                     f'<origin xyz="{_f(arm["base_xyz"])}" rpy="{_f(arm["base_rpy"])}"/></joint>')
        for joint in model["joints"]:
            kind = joint.get("type", "revolute")
            body = (f'<parent link="{prefix}{joint["parent"]}"/><child link="{prefix}{joint["child"]}"/>'
                    f'<origin xyz="{_f(joint["xyz"])}" rpy="{_f(joint["rpy"])}"/>')
            if kind == "revolute":
                body += (f'<axis xyz="{_f(joint["axis"])}"/>'
                         f'<limit lower="{float(joint["lower"])!r}" upper="{float(joint["upper"])!r}" '
                         f'effort="{float(joint["effort"])!r}" velocity="{float(joint["velocity"])!r}"/>')
            lines.append(f'  <joint name="{prefix}{joint["name"]}" type="{kind}">{body}</joint>')
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def generate_srdf(cfg):
    """The SRDF text of a parsed cell configuration ('' when it has none): the cell's own SRDF, or the arms' own
    SRDFs with their links and joints prefixed and each group_state (of the arm's `group`, if it names one) moved to
    the arm's own group (its name)."""
    if cfg.get("srdf") == cell_config.PARAMETER_SRDF or (cfg.get("urdf") == cell_config.PARAMETER_URDF
                                                         and "srdf" not in cfg):
        return _parameter(cell_config.PARAMETER_SRDF, required="srdf" in cfg)
    if "srdf" in cfg:
        with open(cfg["srdf"]) as f:
            return f.read()
    parts = []
    for arm in cfg["arms"]:
        if "srdf" not in arm:
            continue
        prefix = arm["prefix"]
        for element in _read_xml(arm["srdf"], f"arm {arm['name']}: SRDF"):
            if element.tag == "disable_collisions":
                for key in ("link1", "link2"):
                    element.set(key, prefix + element.get(key, ""))
            elif element.tag == "group_state":
                # The arm's own file names its groups its way: with `group`, only that group's states are the arm's.
                if "group" in arm and element.get("group") != arm["group"]:
                    continue
                element.set("group", arm["name"])
                for joint in element.findall("joint"):
                    joint.set("name", prefix + joint.get("name", ""))
            else:
                continue
            parts.append("  " + ET.tostring(element, encoding="unicode").strip())
    if not parts:
        return ""
    head = f'<?xml version="1.0"?>\n<robot name={quoteattr(cfg.get("name", "cell"))}>\n'
    return head + "\n".join(parts) + "\n</robot>\n"
