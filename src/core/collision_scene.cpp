#include "multi_arm_planner/collision_scene.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

bool finitePose(const Eigen::Isometry3d& t) { return t.matrix().allFinite(); }

// Is the world point p strictly inside the shape at `pose`? Cylinders and capsules lie along their local z.
bool strictlyInside(const Shape& shape, const Eigen::Isometry3d& pose, const Eigen::Vector3d& p) {
  const Eigen::Vector3d l = pose.linear().transpose() * (p - pose.translation());
  const double r2 = shape.radius * shape.radius, half = shape.length / 2;
  switch (shape.type) {
    case Shape::Type::Box:
      return (l.cwiseAbs().array() < shape.box_size.array() / 2).all();
    case Shape::Type::Sphere:
      return l.squaredNorm() < r2;
    case Shape::Type::Cylinder:
      return l.x() * l.x() + l.y() * l.y() < r2 && std::abs(l.z()) < half;
    case Shape::Type::Capsule: {
      const double along = std::max(std::abs(l.z()) - half, 0.0);  // beyond the straight part: the caps
      return l.x() * l.x() + l.y() * l.y() + along * along < r2;
    }
    case Shape::Type::Mesh:
      return shape.mesh->contains(l);
  }
  return false;
}

// The largest world z of the shape at `pose` (its support in +z).
double highestZ(const Shape& shape, const Eigen::Isometry3d& pose) {
  const Eigen::Vector3d up = pose.linear().row(2).transpose();  // world z in the shape's frame
  const double z = pose.translation().z(), half = shape.length / 2;
  switch (shape.type) {
    case Shape::Type::Box:
      return z + up.cwiseAbs().dot(shape.box_size / 2);
    case Shape::Type::Sphere:
      return z + shape.radius;
    case Shape::Type::Cylinder:
      return z + std::abs(up.z()) * half + shape.radius * std::sqrt(std::max(0.0, 1.0 - up.z() * up.z()));
    case Shape::Type::Capsule:
      return z + std::abs(up.z()) * half + shape.radius;
    case Shape::Type::Mesh: {
      double highest = -std::numeric_limits<double>::infinity();
      for (const auto& v : shape.mesh->vertices) highest = std::max(highest, up.dot(v));
      return z + highest;
    }
  }
  return z;
}

}  // namespace

CollisionScene::CollisionScene(std::shared_ptr<const CellModel> model, std::unique_ptr<CollisionBackend> backend)
    : model_(std::move(model)), backend_(std::move(backend)) {
  if (!model_ || !backend_) throw std::invalid_argument("CollisionScene needs a model and a backend");
  const auto& bodies = model_->bodies();
  robot_count_ = bodies.size();
  pose_.resize(robot_count_);
  seg0_.resize(robot_count_);
  seg1_.resize(robot_count_);
  link_pose_.resize(model_->arms().size());
  for (std::size_t a = 0; a < model_->arms().size(); ++a) link_pose_[a].resize(model_->arms()[a].numLinks());
  sample_.resize(model_->numJoints());
  for (std::size_t i = 0; i < robot_count_; ++i) {
    setBodyGeometry(i, bodies[i].shape);
    const ArmModel& arm = model_->arms()[bodies[i].arm];
    std::vector<JointMotion> m;
    for (std::size_t j = 0; j < arm.numJoints(); ++j) {
      const bool own = static_cast<int>(j) == arm.lastJointBefore(bodies[i].link_index);
      double bound = own ? bodies[i].own_axis_reach : arm.motionBound(bodies[i].link_index, static_cast<int>(j), bodies[i].extent);
      if (bound > 0.0) m.push_back({static_cast<std::uint32_t>(model_->jointOffset(bodies[i].arm) + j), bound});
    }
    motion_.push_back(m);
  }
  setPadding(model_->config().padding);
  setMotionClearance(model_->config().motion_clearance);
  setTimeMargin(model_->config().time_margin);
  others_reach_.assign(robot_count_, 0.0);
  buildRobotPairs();
  for (const auto& obj : model_->config().environment) {
    addObject(obj);
    mounted_.back() = true;
  }
  rebuildEnvironmentPairs();
}

CollisionScene::CollisionScene(const CollisionScene& o)
    : model_(o.model_),
      backend_(o.backend_->clone()),
      robot_count_(o.robot_count_),
      objects_(o.objects_),
      mounted_(o.mounted_),
      robot_pairs_(o.robot_pairs_),
      pairs_(o.pairs_),
      robot_allowed_(o.robot_allowed_),
      allowed_(o.allowed_),
      motion_(o.motion_),
      body_radius_(o.body_radius_),
      capsule_(o.capsule_),
      box_half_(o.box_half_),
      padding_(o.padding_),
      motion_clearance_(o.motion_clearance_),
      time_margin_(o.time_margin_),
      travel_arm_(o.travel_arm_),
      others_reach_(o.others_reach_),
      focus_arm_(o.focus_arm_),
      planned_arm_(o.planned_arm_),
      arm_pairs_(o.arm_pairs_),
      arm_needs_(o.arm_needs_),
      version_(o.version_),
      pose_(o.pose_),
      seg0_(o.seg0_),
      seg1_(o.seg1_),
      link_pose_(o.link_pose_),
      placed_q_(o.placed_q_),
      sample_(o.sample_) {}

const std::string& CollisionScene::bodyName(std::uint32_t id) const {
  return id < robot_count_ ? model_->bodies()[id].link : objects_[id - robot_count_].name;
}

// An attached object may touch its touch links (its own link and what rides on it are "same link" already).
bool CollisionScene::touches(const RobotBody& attached, const RobotBody& other) const {
  return attached.attached &&
         std::find(attached.touch_links.begin(), attached.touch_links.end(), other.link) != attached.touch_links.end();
}

bool CollisionScene::disabledInSrdf(const std::string& a, const std::string& b) const {
  for (const auto& [first, second] : model_->srdf().disabled_collisions)
    if ((first == a && second == b) || (first == b && second == a)) return true;
  return false;
}

const Shape& CollisionScene::shapeOf(std::uint32_t id) const {
  return id < robot_count_ ? model_->bodies()[id].shape : objects_[id - robot_count_].shape;
}

void CollisionScene::placeBodies(const double* q) const {
  const auto& arms = model_->arms();
  placed_q_.resize(arms.size());
  moved_.assign(arms.size(), false);
  for (std::size_t a = 0; a < arms.size(); ++a) {
    if (planned_arm_ >= 0 && !arm_needs_[planned_arm_][a]) continue;  // no pair checked reads its bodies
    const double* qa = q + model_->jointOffset(a);
    std::vector<double>& placed = placed_q_[a];
    if (placed.size() == arms[a].numJoints() && std::equal(placed.begin(), placed.end(), qa)) continue;
    placed.assign(qa, qa + arms[a].numJoints());
    arms[a].linkPoses(qa, link_pose_[a].data());
    moved_[a] = true;
  }
  const auto& bodies = model_->bodies();
  for (std::size_t i = 0; i < robot_count_; ++i) {
    if (!moved_[bodies[i].arm]) continue;
    const Eigen::Isometry3d& link = link_pose_[bodies[i].arm][bodies[i].link_index];
    pose_[i].linear() = link.linear() * bodies[i].local.linear();
    pose_[i].translation() = link.translation() + link.linear() * bodies[i].local.translation();
    placeCapsule(i);
  }
}

void CollisionScene::placeCapsule(std::size_t id) const {
  const BoundingCapsule& capsule = capsule_[id];
  if (!capsule.has_capsule) return;
  Eigen::Vector3d centre = pose_[id].translation(), axis = pose_[id].linear().col(2);
  if (capsule.offset) {  // a mesh's capsule sits where its vertices are
    centre = pose_[id] * capsule.pose.translation();
    axis = pose_[id].linear() * capsule.pose.linear().col(2);
  }
  seg0_[id] = centre - axis * capsule.half_length;
  seg1_[id] = centre + axis * capsule.half_length;
}

void CollisionScene::setBodyGeometry(std::size_t id, const Shape& shape) {
  backend_->setShape(id, shape);
  placed_q_.clear();  // the bounding capsules are placed again with the bodies
  if (id >= body_radius_.size()) {
    body_radius_.resize(id + 1);
    capsule_.resize(id + 1);
    box_half_.resize(id + 1);
  }
  body_radius_[id] = shape.boundingRadius();
  capsule_[id] = BoundingCapsule::of(shape);
  box_half_[id] = 0.5 * shape.box_size;
}

double CollisionScene::lowerBound(const Pair& p, double enough) const {
  const BoundingCapsule &ca = capsule_[p.a], &cb = capsule_[p.b];
  if (ca.has_capsule && cb.has_capsule)
    return segmentDistance(seg0_[p.a], seg1_[p.a], seg0_[p.b], seg1_[p.b]) - ca.radius - cb.radius;
  // A box against a capsule (or a mesh's capsule): the capsule's segment against the box, less its radius; box
  // against box: the other's centre, less its bounding radius.
  const bool a_is_box = !ca.has_capsule;
  const std::uint32_t box = a_is_box ? p.a : p.b, other = a_is_box ? p.b : p.a;
  const Eigen::Isometry3d to_box = pose_[box].inverse();
  const double coarse = pointBoxDistance(to_box * pose_[other].translation(), box_half_[box]) - body_radius_[other];
  if (coarse >= enough || !capsule_[other].has_capsule) return coarse;  // the exact segment only when it matters
  return segmentBoxDistance(to_box * seg0_[other], to_box * seg1_[other], box_half_[box]) - capsule_[other].radius;
}

double CollisionScene::roundCylinderDistance(const Pair& p) const {
  const BoundingCapsule& ca = capsule_[p.a];
  const std::uint32_t cylinder = ca.is_cylinder ? p.a : p.b, round = ca.is_cylinder ? p.b : p.a;
  const Eigen::Isometry3d to_cylinder = pose_[cylinder].inverse();
  return segmentCylinderDistance(to_cylinder * seg0_[round], to_cylinder * seg1_[round], capsule_[cylinder].radius,
                                 capsule_[cylinder].half_length) -
         capsule_[round].radius;
}

// Two bodies whose relative pose no joint changes either always touch or never do: decide once.
bool CollisionScene::fixedTouching(std::size_t a, std::size_t b) const {
  placeBodies(model_->home().data());
  return backend_->collide(a, pose_[a], b, pose_[b]);
}

// Relative motion of a pair: within one arm only the joints between the two bodies move one against the other
// (the serial-chain bound from the inner body's frame); across arms, or against the environment, every joint
// that moves either body in the world.
CollisionScene::Pair CollisionScene::makePair(std::size_t a, std::size_t b, PairKind kind) const {
  Pair p{static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b), kind, body_radius_[a] + body_radius_[b], {}};
  // A capsule or sphere (a segment swept by a radius) against a primitive: lowerBound measures that shape itself
  // (a mesh only by its bounding capsule).
  auto round = [&](std::size_t id) { return capsule_[id].has_capsule && !capsule_[id].is_cylinder; };
  auto mesh = [&](std::size_t id) { return shapeOf(id).type == Shape::Type::Mesh; };
  p.exact_bound = (round(a) || round(b)) && !mesh(a) && !mesh(b);
  p.cylinder = capsule_[a].is_cylinder || capsule_[b].is_cylinder;
  if (kind == PairKind::Self) {
    const auto& bodies = model_->bodies();
    const ArmModel& arm = model_->arms()[bodies[a].arm];
    std::size_t inner = a, outer = b;
    if (arm.lastJointBefore(bodies[a].link_index) > arm.lastJointBefore(bodies[b].link_index)) std::swap(inner, outer);
    const int first = arm.lastJointBefore(bodies[inner].link_index) + 1;
    for (const JointMotion& m : motion_[outer])
      if (static_cast<int>(m.joint - model_->jointOffset(bodies[outer].arm)) >= first) p.relative.push_back(m);
  } else {
    p.relative = motion_[a];
    if (kind == PairKind::ArmArm) p.relative.insert(p.relative.end(), motion_[b].begin(), motion_[b].end());
  }
  return p;
}

void CollisionScene::buildRobotPairs() {
  const auto& bodies = model_->bodies();
  auto allow = [&](std::size_t a, std::size_t b, const char* why) {
    robot_allowed_.push_back({bodies[a].link, bodies[b].link, why});
  };
  for (std::size_t a = 0; a < robot_count_; ++a) {
    for (std::size_t b = a + 1; b < robot_count_; ++b) {
      const ArmModel& arm_a = model_->arms()[bodies[a].arm];
      const ArmModel& arm_b = model_->arms()[bodies[b].arm];
      const int ja = arm_a.lastJointBefore(bodies[a].link_index);
      const int jb = arm_b.lastJointBefore(bodies[b].link_index);
      const bool same_arm = bodies[a].arm == bodies[b].arm;
      if (same_arm && bodies[a].link_index == bodies[b].link_index) {
        allow(a, b, "same link");
        continue;
      }
      if (disabledInSrdf(bodies[a].link, bodies[b].link)) {
        allow(a, b, "disabled in the SRDF");
        continue;
      }
      if (touches(bodies[a], bodies[b]) || touches(bodies[b], bodies[a])) {
        allow(a, b, "attached, may touch");
        continue;
      }
      // An attached object is no housing designed around its neighbours: beyond its touch links it is checked.
      const bool carried = bodies[a].attached || bodies[b].attached;
      const int joints_between = same_arm ? std::abs(ja - jb) : (ja < 0 && jb < 0 ? 0 : -1);
      if (joints_between == 0) {  // rigid together (an attached object too): touching is the grip itself
        allow(a, b, fixedTouching(a, b) ? "fixed, touching" : "fixed, apart");
        continue;
      }
      if (joints_between == 1 && !carried) {  // parent and child around one joint: their housings meet by design
        allow(a, b, "adjacent");
        continue;
      }
      if (joints_between == 2 && !carried && model_->neverTouch(a, b)) {
        allow(a, b, "never touch (certified)");
        continue;
      }
      robot_pairs_.push_back(makePair(a, b, same_arm ? PairKind::Self : PairKind::ArmArm));
      if (!same_arm) {
        const auto bound = [&](const ArmModel& arm, std::size_t id) {
          return arm.workspaceBound(bodies[id].link_index, bodies[id].extent);
        };
        robot_pairs_.back().workspace_gap = (arm_a.workspaceCentre() - arm_b.workspaceCentre()).norm() -
                                            bound(arm_a, a) - bound(arm_b, b);
      }
    }
  }
  std::stable_partition(robot_pairs_.begin(), robot_pairs_.end(),
                        [](const Pair& p) { return p.kind == PairKind::ArmArm; });
}

// Environment pairs first, then arm-arm, then self: in random and planning states the ground and the other
// arm are hit most often, so an invalid state is usually rejected after a few pairs.
void CollisionScene::rebuildEnvironmentPairs() {
  pairs_.clear();
  allowed_ = robot_allowed_;
  const auto& bodies = model_->bodies();
  for (std::size_t slot = 0; slot < objects_.size(); ++slot) {
    const std::size_t e = envId(slot);
    for (std::size_t a = 0; a < robot_count_; ++a) {
      const bool fixed = model_->arms()[bodies[a].arm].lastJointBefore(bodies[a].link_index) < 0;
      if (fixed) {
        // An object added at run time that cuts into an arm's base stays checked: every state is then invalid.
        const bool touching = fixedTouching(a, e);
        if (!touching || mounted_[slot]) {
          allowed_.push_back({bodies[a].link, objects_[slot].name, touching ? "fixed, touching" : "fixed, apart"});
          continue;
        }
      }
      pairs_.push_back(makePair(a, e, PairKind::Environment));
    }
  }
  for (const Pair& p : robot_pairs_) {
    // Bodies that cannot come within the clearance in any configuration (e.g. arms along a row beyond their
    // neighbours) are never checked, nor placed for each other.
    if (p.workspace_gap > padding_ + motion_clearance_) {
      allowed_.push_back({bodies[p.a].link, bodies[p.b].link, "workspaces apart"});
      continue;
    }
    pairs_.push_back(p);
  }
  if (focus_arm_ >= 0) {
    auto outside = [&](const Pair& p) {
      return p.kind == PairKind::ArmArm || bodies[p.a].arm != focus_arm_;
    };
    pairs_.erase(std::remove_if(pairs_.begin(), pairs_.end(), outside), pairs_.end());
  }
  const std::size_t arms = model_->arms().size();
  arm_pairs_.assign(arms, {});
  arm_needs_.assign(arms, std::vector<bool>(arms, false));
  for (const Pair& p : pairs_) {
    const int a = bodies[p.a].arm, b = p.kind == PairKind::ArmArm ? bodies[p.b].arm : a;
    arm_pairs_[a].push_back(p);
    arm_needs_[a][a] = arm_needs_[a][b] = true;
    if (b != a) {
      arm_pairs_[b].push_back(p);
      arm_needs_[b][a] = arm_needs_[b][b] = true;
    }
  }
}

void CollisionScene::setPlannedArm(int arm) {
  if (arm < -1 || arm >= static_cast<int>(model_->arms().size()))
    throw std::invalid_argument("planned arm index out of range");
  planned_arm_ = arm;
}

void CollisionScene::setFocusArm(int arm) {
  if (arm < -1 || arm >= static_cast<int>(model_->arms().size()))
    throw std::invalid_argument("focus arm index out of range");
  focus_arm_ = arm;
  rebuildEnvironmentPairs();
}

void CollisionScene::addObject(const EnvironmentObject& object) {
  if (object.name.empty()) throw std::invalid_argument("environment object needs a name");
  std::string err = object.shape.validate();
  if (!err.empty()) throw std::invalid_argument("environment object '" + object.name + "': " + err);
  if (!finitePose(object.pose)) throw std::invalid_argument("environment object '" + object.name + "': pose is not finite");
  for (const auto& o : objects_)
    if (o.name == object.name) throw std::invalid_argument("environment object '" + object.name + "' already exists");
  objects_.push_back(object);
  mounted_.push_back(false);
  const std::size_t id = envId(objects_.size() - 1);
  setBodyGeometry(id, object.shape);
  pose_.resize(id + 1);
  seg0_.resize(id + 1);
  seg1_.resize(id + 1);
  pose_[id] = object.pose;
  placeCapsule(id);
  ++version_;
  rebuildEnvironmentPairs();
}

void CollisionScene::moveObject(const std::string& name, const Eigen::Isometry3d& pose) {
  if (!finitePose(pose)) throw std::invalid_argument("environment object '" + name + "': pose is not finite");
  for (std::size_t slot = 0; slot < objects_.size(); ++slot) {
    if (objects_[slot].name != name) continue;
    objects_[slot].pose = pose;
    pose_[envId(slot)] = pose;
    placeCapsule(envId(slot));
    ++version_;
    rebuildEnvironmentPairs();
    return;
  }
  throw std::invalid_argument("no environment object named '" + name + "'");
}

void CollisionScene::removeObject(const std::string& name) {
  for (std::size_t slot = 0; slot < objects_.size(); ++slot) {
    if (objects_[slot].name != name) continue;
    objects_.erase(objects_.begin() + slot);
    mounted_.erase(mounted_.begin() + slot);
    // Later objects shift down one id: re-register their shapes and poses.
    for (std::size_t s = slot; s < objects_.size(); ++s) {
      setBodyGeometry(envId(s), objects_[s].shape);
      pose_[envId(s)] = objects_[s].pose;
      placeCapsule(envId(s));
    }
    backend_->removeShape(envId(objects_.size()));
    for (auto* v : {&seg0_, &seg1_}) v->pop_back();
    body_radius_.pop_back();
    capsule_.pop_back();
    box_half_.pop_back();
    pose_.pop_back();
    ++version_;
    rebuildEnvironmentPairs();
    return;
  }
  throw std::invalid_argument("no environment object named '" + name + "'");
}

std::vector<EnvironmentObject> CollisionScene::objects() const { return objects_; }

void CollisionScene::setObjects(const std::vector<EnvironmentObject>& wanted) {
  std::vector<std::string> drop;
  for (const auto& have : objects_) {
    bool keep = false;
    for (const auto& w : wanted) keep = keep || (w.name == have.name && w.shape.sameGeometry(have.shape));
    if (!keep) drop.push_back(have.name);
  }
  for (const auto& name : drop) removeObject(name);
  for (const auto& w : wanted) {
    bool present = false;
    for (const auto& have : objects_) {
      if (have.name != w.name) continue;
      present = true;
      if (!have.pose.isApprox(w.pose, 1e-12)) moveObject(w.name, w.pose);
      break;
    }
    if (!present) addObject(w);
  }
}

std::string CollisionScene::placementError(const Eigen::Vector3d& p) const {
  const auto why = [&](const std::string& what) {  // formatted only for a rejection: most goals pass
    char where[96];
    std::snprintf(where, sizeof where, "the tool point [%.3f, %.3f, %.3f] ", p.x(), p.y(), p.z());
    return where + what;
  };
  for (const auto& o : objects_)
    if (strictlyInside(o.shape, o.pose, p)) return why("lies inside the environment object '" + o.name + "'");
  for (const auto& o : objects_) {
    if (o.name != kGroundName) continue;
    const double ground = highestZ(o.shape, o.pose);
    if (p.z() < ground) {
      char below[64];
      std::snprintf(below, sizeof below, "is below the ground (z < %g)", ground);
      return why(below);
    }
  }
  return {};
}

void CollisionScene::setPadding(double padding) {
  if (!std::isfinite(padding) || padding < 0.0) throw std::invalid_argument("padding must be finite and >= 0");
  if (padding == padding_) return;
  padding_ = padding;
  rebuildEnvironmentPairs();  // which arm-arm pairs are out of reach depends on it
}

void CollisionScene::setMotionClearance(double clearance) {
  if (!std::isfinite(clearance) || clearance <= 0.0) throw std::invalid_argument("motion clearance must be finite and > 0");
  if (clearance == motion_clearance_) return;
  motion_clearance_ = clearance;
  rebuildEnvironmentPairs();
}

void CollisionScene::setTimeMargin(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0.0) throw std::invalid_argument("time margin must be finite and >= 0");
  time_margin_ = seconds;
}

void CollisionScene::setOthersTravel(int arm, const double* travel) {
  if (arm < 0 || arm >= static_cast<int>(model_->arms().size()))
    throw std::invalid_argument("setOthersTravel: arm " + std::to_string(arm) + " is not an arm of the cell");
  const auto& bodies = model_->bodies();
  for (std::size_t i = 0; i < robot_count_; ++i) {
    double reach = 0.0;
    if (bodies[i].arm != arm)
      for (const JointMotion& m : motion_[i]) reach += travel[m.joint] * m.bound;
    others_reach_[i] = reach;
  }
  travel_arm_ = arm;
}

void CollisionScene::clearOthersTravel() {
  travel_arm_ = -1;
  std::fill(others_reach_.begin(), others_reach_.end(), 0.0);
}

bool CollisionScene::isValid(const double* q) const {
  if (!model_->withinLimits(q)) return false;
  placeBodies(q);
  for (const Pair& p : activePairs())
    if (tooClose(p)) return false;
  return true;
}

// Spheres, then capsule or box bounds, then the backend: only pairs the bounds cannot separate reach it.
bool CollisionScene::tooClose(const Pair& p) const {
  const double pad = padFor(p);
  const double reach = p.reach + pad;
  if ((pose_[p.a].translation() - pose_[p.b].translation()).squaredNorm() > reach * reach) return false;
  if (lowerBound(p, pad) > pad) return false;
  return pad > 0.0 ? backend_->distance(p.a, pose_[p.a], p.b, pose_[p.b]) < pad
                   : backend_->collide(p.a, pose_[p.a], p.b, pose_[p.b]);
}

StateCheck CollisionScene::check(const double* q, std::size_t max_contacts) const {
  StateCheck out;
  out.within_limits = model_->withinLimits(q);
  out.valid = out.within_limits;
  placeBodies(q);
  for (const Pair& p : activePairs()) {
    if (!tooClose(p)) continue;  // the cheap test first: contact data only for pairs that really are too close
    out.valid = false;
    if (out.contacts.size() >= max_contacts) continue;
    const PairContact c = backend_->contact(p.a, pose_[p.a], p.b, pose_[p.b]);
    out.contacts.push_back({bodyName(p.a), bodyName(p.b), padFor(p) - c.distance, c.point});
  }
  return out;
}

Clearance CollisionScene::clearance(const double* q) const {
  Clearance out;
  placeBodies(q);
  for (const Pair& p : activePairs()) {
    double& best = p.kind == PairKind::ArmArm ? out.arm_arm : p.kind == PairKind::Environment ? out.arm_environment
                                                                                              : out.self;
    // The spheres, then the capsules, may already prove this pair farther than the best so far.
    if ((pose_[p.a].translation() - pose_[p.b].translation()).norm() - p.reach >= best || lowerBound(p, best) >= best)
      continue;
    best = std::min(best, backend_->distance(p.a, pose_[p.a], p.b, pose_[p.b]));
  }
  return out;
}

void CollisionScene::checkMany(const double* states, std::size_t count, std::uint8_t* out) const {
  const std::size_t n = model_->numJoints();
  for (std::size_t i = 0; i < count; ++i) out[i] = isValid(states + i * n) ? 1 : 0;
}

// Near contact the bounds give way to the backend's exact distance, so steps stay as long as they can be. A bound
// that is exact itself (Pair::exact_bound) is trusted down to this slack above the clearance.
constexpr double kExactBelow = 0.02;
constexpr double kExactBoundSlack = 1e-6;
// A motion that needs more steps than this is crawling along a contact: treated as touching.
constexpr std::size_t kMaxMotionSteps = 200000;

// Event-driven: a pair found d apart, closing at most r per unit s, cannot touch before s + (d - pad) / r, so it
// is looked at again only then. Far pairs are evaluated a few times per motion, near ones often, and each step
// costs the kinematics plus the pairs that are due.
double CollisionScene::firstContact(const Motion& at, const double* rate, double from, double to) const {
  const std::vector<Pair>& pairs = activePairs();
  const std::size_t n = pairs.size();
  const double dir = to >= from ? 1.0 : -1.0;
  pair_rate_.resize(n);
  pair_due_.assign(n, from);
  for (std::size_t i = 0; i < n; ++i) {
    double r = 0.0;
    for (const JointMotion& m : pairs[i].relative) r += rate[m.joint] * m.bound;
    pair_rate_[i] = r;
  }
  double s = from, horizon = from;
  for (last_steps_ = 1; last_steps_ <= kMaxMotionSteps; ++last_steps_) {
    at(s, sample_.data());
    if (!model_->withinLimits(sample_.data())) return s;
    placeBodies(sample_.data());
    double next = std::numeric_limits<double>::infinity();  // in units of progress from `from`
    for (std::size_t i = 0; i < n; ++i) {
      if ((pair_due_[i] - horizon) * dir > 0.0) {
        next = std::min(next, (pair_due_[i] - from) * dir);
        continue;
      }
      const Pair& p = pairs[i];
      const double pad = padFor(p), r = pair_rate_[i];
      double d = std::max((pose_[p.a].translation() - pose_[p.b].translation()).norm() - p.reach,
                          lowerBound(p, std::numeric_limits<double>::infinity()));  // tight bounds, long steps
      if (d - pad < motion_clearance_ + kExactBelow) {
        // A pair with a capsule or sphere is measured here as exactly as the backend would and steps as far; the
        // backend still confirms a contact.
        if (p.exact_bound && p.cylinder) d = std::max(d, roundCylinderDistance(p));
        if (!p.exact_bound || d - pad < motion_clearance_ + kExactBoundSlack)
          d = backend_->distance(p.a, pose_[p.a], p.b, pose_[p.b]);
      }
      // Within the clearance of a contact the steps would shrink without end: rejected, not certified.
      if (d - pad <= motion_clearance_) return s;
      if (r == 0.0) {
        pair_due_[i] = dir * std::numeric_limits<double>::infinity();
        continue;
      }
      pair_due_[i] = s + dir * (d - pad) / r;
      next = std::min(next, (pair_due_[i] - from) * dir);
    }
    if (next >= std::abs(to - from)) return std::numeric_limits<double>::quiet_NaN();
    // Pairs due soon after the next one are looked at together with it (early is always safe): fewer steps.
    const double progress = (s - from) * dir;
    s = from + dir * next;
    horizon = from + dir * (next + 0.5 * (next - progress));
  }
  return s;
}

bool CollisionScene::isSegmentValid(const double* q1, const double* q2) const {
  const std::size_t dof = model_->numJoints();
  std::vector<double> rate(dof);
  for (std::size_t j = 0; j < dof; ++j) rate[j] = std::abs(q2[j] - q1[j]);
  const Motion lerp = [&](double s, double* q) {
    for (std::size_t j = 0; j < dof; ++j) q[j] = q1[j] + s * (q2[j] - q1[j]);
  };
  // The end first (a rejected motion usually fails there), then advance from the start.
  return std::isnan(firstContact(lerp, rate.data(), 1.0, 1.0)) && std::isnan(firstContact(lerp, rate.data(), 0.0, 1.0));
}

}  // namespace multi_arm_planner::core
