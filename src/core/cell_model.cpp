#include "multi_arm_planner/cell_model.h"

#include "multi_arm_planner/bounding_volume.h"
#include "multi_arm_planner/mesh.h"

#include <kdl/tree.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

Eigen::Isometry3d toEigen(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z).toRotationMatrix();
  return t;
}

Shape toShape(const urdf::Collision& c, const std::string& link) {
  const auto* g = c.geometry.get();
  if (!g) throw std::invalid_argument("link " + link + ": collision element without geometry");
  switch (g->type) {
    case urdf::Geometry::BOX: {
      const auto* b = static_cast<const urdf::Box*>(g);
      return Shape::box(b->dim.x, b->dim.y, b->dim.z);
    }
    case urdf::Geometry::SPHERE:
      return Shape::sphere(static_cast<const urdf::Sphere*>(g)->radius);
    case urdf::Geometry::CYLINDER: {
      const auto* cy = static_cast<const urdf::Cylinder*>(g);
      const bool capsule = c.name.rfind("capsule", 0) == 0;
      return capsule ? Shape::capsule(cy->radius, cy->length) : Shape::cylinder(cy->radius, cy->length);
    }
    case urdf::Geometry::MESH: {
      const auto* m = static_cast<const urdf::Mesh*>(g);
      try {
        return Shape::ofMesh(loadMesh(m->filename, Eigen::Vector3d(m->scale.x, m->scale.y, m->scale.z)));
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument("link " + link + ": " + e.what());
      }
    }
  }
  throw std::invalid_argument("link " + link + ": unknown collision geometry");
}

// The arm's base: the prefixed link attached to the root. Its tool: the single leaf below it.
void findArmLinks(const urdf::ModelInterface& model, ArmConfig& arm) {
  if (arm.base_link.empty()) {
    for (const auto& child : model.getRoot()->child_links)
      if (child->name.rfind(arm.prefix, 0) == 0) arm.base_link = child->name;
    if (arm.base_link.empty())
      throw std::invalid_argument("arm " + arm.name + ": no link named '" + arm.prefix + "...' below the root");
  }
  if (arm.tool_link.empty()) {
    auto link = model.getLink(arm.base_link);
    if (!link) throw std::invalid_argument("arm " + arm.name + ": no link " + arm.base_link);
    while (!link->child_links.empty()) {
      if (link->child_links.size() > 1)
        throw std::invalid_argument("arm " + arm.name + ": link " + link->name +
                                    " branches; name the tool_link in the cell configuration");
      link = link->child_links.front();
    }
    arm.tool_link = link->name;
  }
}

}  // namespace

namespace {

// The pose of a joint's child in its parent's frame at joint value `value` (0 for a fixed joint).
Eigen::Isometry3d jointTransform(const urdf::Joint& joint, double value) {
  Eigen::Isometry3d t = toEigen(joint.parent_to_joint_origin_transform);
  const Eigen::Vector3d axis = Eigen::Vector3d(joint.axis.x, joint.axis.y, joint.axis.z).normalized();
  if (joint.type == urdf::Joint::REVOLUTE || joint.type == urdf::Joint::CONTINUOUS)
    t.rotate(Eigen::AngleAxisd(value, axis));
  if (joint.type == urdf::Joint::PRISMATIC) t.translate(value * axis);
  return t;
}

// Where a joint that no arm moves (a gripper's fingers, a camera mount's tilt) is held: 0, or the nearest limit.
double heldValue(const urdf::Joint& joint) {
  if (!joint.limits || joint.type == urdf::Joint::CONTINUOUS) return 0.0;
  return std::clamp(0.0, joint.limits->lower, joint.limits->upper);
}

struct RigidPart {  // a link carried rigidly by another (its collision elements join that link's)
  urdf::LinkConstSharedPtr link;
  Eigen::Isometry3d in_carrier;
};

// `carrier` and every link hanging from it through joints not in `moving` (held at heldValue).
std::vector<RigidPart> rigidParts(const urdf::LinkConstSharedPtr& carrier, const std::set<std::string>& moving) {
  std::vector<RigidPart> out{{carrier, Eigen::Isometry3d::Identity()}};
  for (std::size_t i = 0; i < out.size(); ++i)
    for (const auto& child : out[i].link->child_links) {
      const auto& joint = child->parent_joint;
      if (moving.count(joint->name)) continue;
      out.push_back({child, out[i].in_carrier * jointTransform(*joint, heldValue(*joint))});
    }
  return out;
}

}  // namespace

std::shared_ptr<const CellModel> CellModel::load(const std::string& urdf_xml, const CellConfig& config,
                                                 const std::string& srdf_xml) {
  urdf::ModelInterfaceSharedPtr urdf = urdf::parseURDF(urdf_xml);
  if (!urdf) throw std::invalid_argument("the robot description is not a valid URDF");
  KDL::Tree tree;
  if (!kdl_parser::treeFromUrdfModel(*urdf, tree))
    throw std::invalid_argument("kdl_parser could not build a tree from the robot description");

  std::shared_ptr<CellModel> cell(new CellModel());
  cell->config_ = config;
  cell->srdf_ = parseSrdf(srdf_xml);
  const std::string root = urdf->getRoot()->name;
  std::vector<KDL::Chain> chains;
  std::set<std::string> chain_joints;  // every joint on an arm's chain: the links beyond one belong to that chain
  for (auto& arm_cfg : cell->config_.arms) {
    findArmLinks(*urdf, arm_cfg);
    chains.emplace_back();
    if (!tree.getChain(root, arm_cfg.tool_link, chains.back()))
      throw std::invalid_argument("arm " + arm_cfg.name + ": no chain from " + root + " to " + arm_cfg.tool_link);
    for (const auto& segment : chains.back().segments) chain_joints.insert(segment.getJoint().getName());
  }
  for (std::size_t a = 0; a < cell->config_.arms.size(); ++a) {
    auto& arm_cfg = cell->config_.arms[a];
    const KDL::Chain& chain = chains[a];
    std::vector<JointLimits> limits;
    for (unsigned s = 0; s < chain.getNrOfSegments(); ++s) {
      const KDL::Joint& kj = chain.getSegment(s).getJoint();
      if (kj.getType() == KDL::Joint::Fixed) continue;
      auto uj = urdf->getJoint(kj.getName());
      JointLimits lim;
      if (uj && uj->limits && uj->type != urdf::Joint::CONTINUOUS) {
        lim.lower = uj->limits->lower;
        lim.upper = uj->limits->upper;
      }
      if (uj && uj->limits && uj->limits->velocity > 0.0) lim.velocity = uj->limits->velocity;
      const std::size_t j = limits.size();
      lim.acceleration = j < arm_cfg.acceleration_limits.size() ? arm_cfg.acceleration_limits[j]
                                                                 : config.default_acceleration_limit;
      lim.jerk = j < arm_cfg.jerk_limits.size() ? arm_cfg.jerk_limits[j] : config.default_jerk_limit;
      limits.push_back(lim);
    }
    for (const auto& [key, values] : {std::pair{"acceleration_limits", &arm_cfg.acceleration_limits},
                                      std::pair{"jerk_limits", &arm_cfg.jerk_limits}})
      if (!values->empty() && values->size() != limits.size())
        throw std::invalid_argument("arm " + arm_cfg.name + ": " + key + " has " + std::to_string(values->size()) +
                                    " values for " + std::to_string(limits.size()) + " joints");
    cell->joint_offsets_.push_back(cell->joint_names_.size());
    cell->arms_->emplace_back(arm_cfg.name, chain, limits);
    const ArmModel& arm = cell->arms_->back();
    if (!arm_cfg.home_state.empty()) {
      const std::string group = arm_cfg.group.empty() ? arm_cfg.name : arm_cfg.group;
      const GroupState* state = cell->srdf_.findState(group, arm_cfg.home_state);
      if (!state)
        throw std::invalid_argument("arm " + arm.name() + ": home '" + arm_cfg.home_state + "' is no group_state of "
                                    "group '" + group + "' in the SRDF");
      arm_cfg.home.clear();
      for (const auto& joint : arm.jointNames()) {
        auto it = state->joints.find(joint);
        if (it == state->joints.end())
          throw std::invalid_argument("arm " + arm.name() + ": group_state '" + state->name + "' has no joint " +
                                      joint);
        arm_cfg.home.push_back(it->second);
      }
    }
    if (arm_cfg.home.size() != arm.numJoints())
      throw std::invalid_argument("arm " + arm.name() + ": home has " + std::to_string(arm_cfg.home.size()) +
                                  " values for " + std::to_string(arm.numJoints()) + " joints");
    if (!arm.withinLimits(arm_cfg.home.data()))
      throw std::invalid_argument("arm " + arm.name() + ": home is outside the joint limits");
    for (const auto& n : arm.jointNames()) cell->joint_names_.push_back(n);

    const int arm_index = static_cast<int>(cell->arms_->size()) - 1;
    for (std::size_t l = 0; l < arm.numLinks(); ++l) {
      auto carrier = urdf->getLink(arm.linkNames()[l]);
      if (!carrier) continue;  // a KDL segment for the root-side mount has no geometry
      // A gripper's links off the chain ride on the chain link they hang from (held joints at heldValue).
      for (const RigidPart& part : rigidParts(carrier, chain_joints)) {
        cell->carriers_[part.link->name] = {arm_index, static_cast<int>(l), part.in_carrier};
        for (const auto& c : part.link->collision_array) {
          const Shape shape = toShape(*c, part.link->name);
          const Eigen::Isometry3d local = part.in_carrier * toEigen(c->origin);
          if (shape.type != Shape::Type::Mesh || config.mesh_approximation == "none") {
            cell->bodies_.push_back(cell->makeBody(arm_index, static_cast<int>(l), part.link->name, shape, local));
            continue;
          }
          for (const Capsule& capsule : boundingCapsules(*shape.mesh))
            cell->bodies_.push_back(cell->makeBody(arm_index, static_cast<int>(l), part.link->name,
                                                   Shape::capsule(capsule.radius, capsule.length),
                                                   local * capsule.pose));
        }
      }
    }
  }
  // What the URDF fixes to its root outside every arm (a pedestal, a table, a camera post) is part of the
  // environment, as the configuration's own objects are.
  if (root != config.frame)
    throw std::invalid_argument("the robot description's root link is '" + root + "' but the cell frame is '" +
                                config.frame + "': set 'frame: " + root + "' in the cell configuration");
  for (const RigidPart& part : rigidParts(urdf->getRoot(), chain_joints)) {
    const auto& elements = part.link->collision_array;
    for (std::size_t k = 0; k < elements.size(); ++k) {
      EnvironmentObject object;
      object.name = elements.size() == 1 ? part.link->name : part.link->name + "/" + std::to_string(k);
      object.shape = toShape(*elements[k], part.link->name);
      object.pose = part.in_carrier * toEigen(elements[k]->origin);
      for (const auto& other : cell->config_.environment)
        if (other.name == object.name)
          throw std::invalid_argument("link " + part.link->name + ": the environment already has an object '" +
                                      object.name + "'");
      cell->config_.environment.push_back(object);
    }
  }
  for (const auto& [first, second] : cell->srdf_.disabled_collisions)
    for (const auto& link : {first, second})
      if (!urdf->getLink(link))
        throw std::invalid_argument("SRDF: disable_collisions names the link '" + link + "', not in the robot");
  cell->robot_link_bodies_ = cell->bodies_.size();
  cell->home_ = Eigen::VectorXd::Zero(cell->joint_names_.size());
  for (std::size_t a = 0; a < cell->arms_->size(); ++a)
    for (std::size_t j = 0; j < cell->config_.arms[a].home.size(); ++j)
      cell->home_[cell->joint_offsets_[a] + j] = cell->config_.arms[a].home[j];
  cell->certifyNeverTouchingPairs();
  return cell;
}

RobotBody CellModel::makeBody(int arm_index, int link_index, const std::string& name, const Shape& shape,
                              const Eigen::Isometry3d& local) const {
  const ArmModel& arm = (*arms_)[arm_index];
  RobotBody body;
  body.link = name;
  body.arm = arm_index;
  body.link_index = link_index;
  body.shape = shape;
  const std::string err = shape.validate();
  if (!err.empty()) throw std::invalid_argument(name + ": " + err);
  body.local = local;
  body.extent = local.translation().norm() + shape.boundingRadius();
  body.own_axis_reach = body.extent;
  if (arm.lastJointBefore(link_index) >= 0) {
    // Distance to the own joint's axis: the bounding capsule's end points (the distance to a line is convex along a
    // segment) plus its radius (a mesh's capsule encloses it); for boxes the bounding sphere.
    const auto [point, dir] = arm.ownAxis(link_index);
    auto from_axis = [&, point = point, dir = dir](const Eigen::Vector3d& p) { return (p - point).cross(dir).norm(); };
    const BoundingCapsule cap = BoundingCapsule::of(shape);
    const Eigen::Isometry3d at = local * cap.pose;
    const Eigen::Vector3d half = at.linear().col(2) * cap.half_length;
    body.own_axis_reach = cap.has_capsule
        ? std::max(from_axis(at.translation() - half), from_axis(at.translation() + half)) + cap.radius
        : from_axis(local.translation()) + shape.boundingRadius();
  }
  return body;
}

std::shared_ptr<const CellModel> CellModel::withAttached(const std::vector<AttachedObject>& objects) const {
  std::shared_ptr<CellModel> cell(new CellModel(*this));
  cell->bodies_.resize(robot_link_bodies_);
  cell->attached_ = objects;
  for (const auto& o : objects) {
    auto it = carriers_.find(o.link);
    if (it == carriers_.end()) throw std::invalid_argument("attached object '" + o.name + "': no arm link " + o.link);
    if (o.name.empty()) throw std::invalid_argument("an attached object needs a name");
    for (const auto& other : objects)
      if (&other != &o && other.name == o.name)
        throw std::invalid_argument("attached object '" + o.name + "' is attached twice");
    if (carriers_.count(o.name))
      throw std::invalid_argument("attached object '" + o.name + "' is named like a robot link");
    for (const auto& object : config_.environment)
      if (object.name == o.name)
        throw std::invalid_argument("attached object '" + o.name + "' is named like an environment object");
    if (!o.pose.matrix().allFinite())
      throw std::invalid_argument("attached object '" + o.name + "': pose is not finite");
    for (const auto& touch : o.touch_links)
      if (!carriers_.count(touch))
        throw std::invalid_argument("attached object '" + o.name + "': touch link " + touch + " is no arm link");
    const Carrier& carrier = it->second;
    RobotBody body = cell->makeBody(carrier.arm, carrier.link_index, o.name, o.shape, carrier.in_carrier * o.pose);
    body.attached = true;
    body.touch_links = o.touch_links;
    body.touch_links.push_back(o.link);
    cell->bodies_.push_back(body);
  }
  return cell;
}

// Coarsest grid step (rad) for certifying that a pair separated by two joints can never touch, and the most
// grid points a refinement may use.
constexpr double kCertifyStep = 0.05;
constexpr double kMaxCertifyPoints = 1.5e6;

void CellModel::certifyNeverTouchingPairs() {
  for (std::size_t a = 0; a < bodies_.size(); ++a) {
    for (std::size_t b = a + 1; b < bodies_.size(); ++b) {
      if (bodies_[a].arm != bodies_[b].arm) continue;
      const ArmModel& arm = (*arms_)[bodies_[a].arm];
      const int ja = arm.lastJointBefore(bodies_[a].link_index), jb = arm.lastJointBefore(bodies_[b].link_index);
      if (std::abs(ja - jb) != 2) continue;
      if (ja < jb ? certifyNeverTouch(a, b) : certifyNeverTouch(b, a)) never_touch_.emplace_back(a, b);
    }
  }
}

// The relative pose of two bodies of one arm separated by two joints depends on those two joints only. Sample
// both on a grid of step h: between grid points any point of the outer body moves at most (R1 + R2) * h / 2
// (R = motion bound per radian), so if the bounding capsules are farther apart than that at every grid point,
// the bodies can never touch. A pair that clears every grid point, but by less than that slack, gets a finer
// grid (housings a few millimetres apart by design). Pure geometry, no backend; the answer depends only on the
// stretch of chain and the two shapes, so identical arms share it (cached for the process).
bool CellModel::certifyNeverTouch(std::size_t inner, std::size_t outer) const {
  const RobotBody& bi = bodies_[inner];
  const RobotBody& bo = bodies_[outer];
  const BoundingCapsule ci = BoundingCapsule::of(bi.shape), co = BoundingCapsule::of(bo.shape);
  if (!ci.has_capsule || !co.has_capsule) return false;
  const ArmModel& arm = (*arms_)[bo.arm];
  const int j2 = arm.lastJointBefore(bo.link_index), j1 = j2 - 1;

  std::ostringstream key;
  key.precision(17);
  const Eigen::Isometry3d inner_capsule = bi.local * ci.pose, outer_capsule = bo.local * co.pose;
  const double reach = arm.motionBound(bo.link_index, j1, bo.extent) + arm.motionBound(bo.link_index, j2, bo.extent);
  const JointLimits& l1 = arm.limits()[j1];
  const JointLimits& l2 = arm.limits()[j2];
  // Everything the answer depends on: the chain, both capsules, how fast the outer body moves, the joints' ranges.
  key << arm.chainSignature(bi.link_index, bo.link_index) << '|' << inner_capsule.matrix() << ci.half_length << ' '
      << ci.radius << '|' << outer_capsule.matrix() << co.half_length << ' ' << co.radius << '|' << reach << ' '
      << l1.lower << ' ' << l1.upper << ' ' << l2.lower << ' ' << l2.upper;
  static std::mutex cache_mutex;
  static std::map<std::string, bool> cache;
  {
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto it = cache.find(key.str());
    if (it != cache.end()) return it->second;
  }

  Eigen::VectorXd q = home_.segment(joint_offsets_[bo.arm], arm.numJoints());
  bool certified = false;
  for (double step = kCertifyStep;;) {
    const double slack = reach * step / 2.0;
    const int n1 = static_cast<int>(std::ceil((l1.upper - l1.lower) / step));
    const int n2 = static_cast<int>(std::ceil((l2.upper - l2.lower) / step));
    double closest = std::numeric_limits<double>::infinity();
    for (int i = 0; i <= n1 && closest > 0.0; ++i) {
      q[j1] = std::min(l1.upper, l1.lower + i * step);
      for (int k = 0; k <= n2; ++k) {
        q[j2] = std::min(l2.upper, l2.lower + k * step);
        const Eigen::Isometry3d po = arm.relativeLinkPose(bi.link_index, bo.link_index, q.data()) * outer_capsule;
        const Eigen::Vector3d zi = inner_capsule.linear().col(2) * ci.half_length;
        const Eigen::Vector3d zo = po.linear().col(2) * co.half_length;
        const Eigen::Vector3d c = inner_capsule.translation();
        closest = std::min(closest, segmentDistance(c - zi, c + zi, po.translation() - zo, po.translation() + zo) -
                                        ci.radius - co.radius);
        if (closest <= 0.0) break;
      }
    }
    if (closest > slack) {
      certified = true;
      break;
    }
    const double finer = 1.8 * closest / reach;  // slack below the closest approach seen
    if (closest <= 0.0 || ((l1.upper - l1.lower) / finer) * ((l2.upper - l2.lower) / finer) > kMaxCertifyPoints) break;
    step = finer;
  }
  std::lock_guard<std::mutex> lock(cache_mutex);
  cache[key.str()] = certified;
  return certified;
}

bool CellModel::neverTouch(std::size_t a, std::size_t b) const {
  if (a > b) std::swap(a, b);
  return std::binary_search(never_touch_.begin(), never_touch_.end(), std::make_pair(a, b));
}

std::shared_ptr<const CellModel> CellModel::loadFiles(const std::string& urdf_path, const std::string& config_path) {
  auto read = [](const std::string& path) {
    std::ifstream in(path);
    if (!in) throw std::invalid_argument("cannot read " + path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  return load(read(urdf_path), parseCellConfig(read(config_path)));
}

int CellModel::armIndex(const std::string& name) const {
  for (std::size_t a = 0; a < arms_->size(); ++a)
    if ((*arms_)[a].name() == name) return static_cast<int>(a);
  return -1;
}

int CellModel::requireArm(const std::string& name) const {
  int a = armIndex(name);
  if (a >= 0) return a;
  std::string known;
  for (const auto& arm : *arms_) known += (known.empty() ? "" : ", ") + arm.name();
  throw std::invalid_argument("unknown arm '" + name + "' (known: " + known + ")");
}

int CellModel::jointIndex(const std::string& name) const {
  auto it = std::find(joint_names_.begin(), joint_names_.end(), name);
  return it == joint_names_.end() ? -1 : static_cast<int>(it - joint_names_.begin());
}

std::string CellModel::validateState(const double* q, std::size_t n) const {
  std::ostringstream err;
  if (n != numJoints()) {
    err << "a cell state has " << numJoints() << " joint values, got " << n;
    return err.str();
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(q[i])) {
      err << "joint " << joint_names_[i] << " is " << q[i] << "; joint values must be finite";
      return err.str();
    }
  }
  return {};
}

bool CellModel::withinLimits(const double* q) const {
  for (std::size_t a = 0; a < arms_->size(); ++a)
    if (!(*arms_)[a].withinLimits(q + joint_offsets_[a])) return false;
  return true;
}

}  // namespace multi_arm_planner::core
