#include "multi_arm_planner/cell_config.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

std::invalid_argument configError(const std::string& where, const std::string& what) {
  return std::invalid_argument("cell configuration: " + where + ": " + what);
}

std::vector<double> numbers(const YAML::Node& node, std::size_t expected, const std::string& where) {
  if (!node.IsSequence() || (expected && node.size() != expected))
    throw configError(where, "expected a list of " + std::to_string(expected) + " numbers");
  std::vector<double> out;
  for (const auto& v : node) {
    double x;
    try {
      x = v.as<double>();
    } catch (const YAML::Exception&) {
      throw configError(where, "expected numbers");
    }
    if (!std::isfinite(x)) throw configError(where, "numbers must be finite");
    out.push_back(x);
  }
  return out;
}

double number(const YAML::Node& node, const std::string& where) {
  try {
    double x = node.as<double>();
    if (std::isfinite(x)) return x;
  } catch (const YAML::Exception&) {
  }
  throw configError(where, "expected a finite number");
}

Eigen::Isometry3d pose(const YAML::Node& entry, const std::string& where) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (entry["xyz"]) {
    auto xyz = numbers(entry["xyz"], 3, where + ".xyz");
    t.translation() = Eigen::Vector3d(xyz[0], xyz[1], xyz[2]);
  }
  if (entry["rpy"]) {
    auto rpy = numbers(entry["rpy"], 3, where + ".rpy");
    t.linear() = (Eigen::AngleAxisd(rpy[2], Eigen::Vector3d::UnitZ()) *
                  Eigen::AngleAxisd(rpy[1], Eigen::Vector3d::UnitY()) *
                  Eigen::AngleAxisd(rpy[0], Eigen::Vector3d::UnitX())).toRotationMatrix();
  }
  return t;
}

EnvironmentObject parseEnvironmentObject(const YAML::Node& entry, const std::string& where) {
  EnvironmentObject obj;
  if (!entry.IsMap() || !entry["name"] || !entry["type"]) throw configError(where, "needs 'name' and 'type'");
  obj.name = entry["name"].as<std::string>();
  try {
    obj.shape.type = Shape::parseType(entry["type"].as<std::string>());
  } catch (const std::invalid_argument& e) {
    throw configError(where, e.what());
  }
  if (obj.shape.type == Shape::Type::Mesh) {
    if (!entry["mesh"]) throw configError(where, "a mesh needs 'mesh: <file>' (a path, file:// or package://)");
    Eigen::Vector3d scale = Eigen::Vector3d::Ones();
    if (entry["scale"]) {
      auto s = numbers(entry["scale"], 3, where + ".scale");
      scale = Eigen::Vector3d(s[0], s[1], s[2]);
    }
    try {
      obj.shape = Shape::ofMesh(loadMesh(entry["mesh"].as<std::string>(), scale));
    } catch (const std::invalid_argument& e) {
      throw configError(where, e.what());
    }
  } else if (obj.shape.type == Shape::Type::Box) {
    if (!entry["size"]) throw configError(where, "a box needs 'size: [x, y, z]'");
    auto size = numbers(entry["size"], 3, where + ".size");
    obj.shape.box_size = Eigen::Vector3d(size[0], size[1], size[2]);
  } else {
    if (!entry["radius"]) throw configError(where, std::string("a ") + obj.shape.typeName() + " needs 'radius'");
    obj.shape.radius = number(entry["radius"], where + ".radius");
    if (obj.shape.type != Shape::Type::Sphere) {
      if (!entry["length"]) throw configError(where, std::string("a ") + obj.shape.typeName() + " needs 'length'");
      obj.shape.length = number(entry["length"], where + ".length");
    }
  }
  std::string err = obj.shape.validate();
  if (!err.empty()) throw configError(where, err);
  obj.pose = pose(entry, where);
  return obj;
}

}  // namespace

CellConfig parseCellConfig(const std::string& yaml_text) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(std::string("cell configuration is not valid YAML: ") + e.what());
  }
  if (!root.IsMap()) throw std::invalid_argument("cell configuration must be a YAML mapping");
  CellConfig cfg;
  if (root["name"]) cfg.name = root["name"].as<std::string>();
  if (root["frame"]) cfg.frame = root["frame"].as<std::string>();
  const YAML::Node arms = root["arms"];
  if (!arms || !arms.IsSequence() || arms.size() == 0) throw configError("arms", "a non-empty list is required");
  for (std::size_t i = 0; i < arms.size(); ++i) {
    const std::string where = "arms[" + std::to_string(i) + "]";
    const YAML::Node a = arms[i];
    if (!a.IsMap() || !a["name"] || !a["home"]) throw configError(where, "needs 'name' and 'home'");
    ArmConfig arm;
    arm.name = a["name"].as<std::string>();
    if (a["prefix"]) arm.prefix = a["prefix"].as<std::string>();
    // An arm from its own URDF names its links as that file does; the cell's URDF has them prefixed.
    const std::string own = a["urdf"] ? arm.prefix : "";
    if (a["base_link"]) arm.base_link = own + a["base_link"].as<std::string>();
    if (a["tool_link"]) arm.tool_link = own + a["tool_link"].as<std::string>();
    // An arm's own SRDF has its states moved to the arm's group (urdf_generator.generate_srdf); `group` then names
    // the group in that file.
    if (a["group"] && !a["srdf"]) arm.group = a["group"].as<std::string>();
    if (arm.prefix.empty() && arm.base_link.empty())
      throw configError(where, "needs 'prefix' (a model's arm) or 'base_link' (an arm of the cell's URDF)");
    if (a["home"].IsScalar()) arm.home_state = a["home"].as<std::string>();
    else arm.home = numbers(a["home"], 0, where + ".home");
    if (a["acceleration_limits"]) arm.acceleration_limits = numbers(a["acceleration_limits"], 0, where + ".acceleration_limits");
    if (a["jerk_limits"]) arm.jerk_limits = numbers(a["jerk_limits"], 0, where + ".jerk_limits");
    for (const auto* values : {&arm.acceleration_limits, &arm.jerk_limits})
      for (double v : *values)
        if (!(v > 0.0) || !std::isfinite(v)) throw configError(where, "acceleration and jerk limits must be finite and > 0");
    for (const auto& other : cfg.arms)
      if (other.name == arm.name || (!arm.prefix.empty() && other.prefix == arm.prefix))
        throw configError(where, "arm names and prefixes must be unique");
    cfg.arms.push_back(arm);
  }
  if (const YAML::Node env = root["environment"]) {
    if (!env.IsSequence()) throw configError("environment", "expected a list");
    for (std::size_t i = 0; i < env.size(); ++i) {
      auto obj = parseEnvironmentObject(env[i], "environment[" + std::to_string(i) + "]");
      for (const auto& other : cfg.environment)
        if (other.name == obj.name) throw configError("environment", "duplicate object name '" + obj.name + "'");
      cfg.environment.push_back(obj);
    }
  }
  if (const YAML::Node c = root["collision"]) {
    if (c["padding"]) cfg.padding = number(c["padding"], "collision.padding");
    if (c["motion_clearance"]) cfg.motion_clearance = number(c["motion_clearance"], "collision.motion_clearance");
    if (c["time_margin"]) cfg.time_margin = number(c["time_margin"], "collision.time_margin");
    if (c["default_acceleration_limit"])
      cfg.default_acceleration_limit = number(c["default_acceleration_limit"], "collision.default_acceleration_limit");
    if (c["default_jerk_limit"]) cfg.default_jerk_limit = number(c["default_jerk_limit"], "collision.default_jerk_limit");
    if (c["mesh_approximation"]) cfg.mesh_approximation = c["mesh_approximation"].as<std::string>();
  }
  if (cfg.mesh_approximation != "none" && cfg.mesh_approximation != "capsules")
    throw configError("collision.mesh_approximation", "must be none or capsules, got '" + cfg.mesh_approximation + "'");
  if (cfg.padding < 0.0) throw configError("collision.padding", "must be >= 0");
  if (cfg.motion_clearance <= 0.0) throw configError("collision.motion_clearance", "must be > 0");
  if (!(cfg.time_margin >= 0.0) || !std::isfinite(cfg.time_margin))
    throw configError("collision.time_margin", "must be finite and >= 0");
  if (cfg.default_acceleration_limit <= 0.0) throw configError("collision.default_acceleration_limit", "must be > 0");
  if (!(cfg.default_jerk_limit > 0.0) || !std::isfinite(cfg.default_jerk_limit))
    throw configError("collision.default_jerk_limit", "must be finite and > 0");
  return cfg;
}

}  // namespace multi_arm_planner::core
