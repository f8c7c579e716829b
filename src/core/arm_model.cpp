#include "multi_arm_planner/arm_model.h"

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainiksolverpos_lma.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

Eigen::Isometry3d toEigen(const KDL::Frame& f) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = f.M(r, c);
    t.translation()(r) = f.p(r);
  }
  return t;
}

KDL::Frame toKdl(const Eigen::Isometry3d& t) {
  KDL::Frame f;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) f.M(r, c) = t.linear()(r, c);
    f.p(r) = t.translation()(r);
  }
  return f;
}

// Rodrigues' formula: KDL builds the same matrix through Rotation::Rot2, with more overhead.
Eigen::Matrix3d rotationAbout(const Eigen::Vector3d& a, double q) {
  const double c = std::cos(q), s = std::sin(q), v = 1.0 - c;
  Eigen::Matrix3d r;
  r << c + a.x() * a.x() * v, a.x() * a.y() * v - a.z() * s, a.x() * a.z() * v + a.y() * s,
      a.y() * a.x() * v + a.z() * s, c + a.y() * a.y() * v, a.y() * a.z() * v - a.x() * s,
      a.z() * a.x() * v - a.y() * s, a.z() * a.y() * v + a.x() * s, c + a.z() * a.z() * v;
  return r;
}

double poseError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return std::max((a.translation() - b.translation()).norm(), (a.linear() - b.linear()).norm());
}

}  // namespace

ArmModel::ArmModel(std::string name, const KDL::Chain& chain, std::vector<JointLimits> limits)
    : name_(std::move(name)), chain_(chain), limits_(std::move(limits)) {
  for (unsigned i = 0; i < chain_.getNrOfSegments(); ++i) {
    const KDL::Segment& seg = chain_.getSegment(i);
    const KDL::Joint& joint = seg.getJoint();
    Segment s;
    const Eigen::Isometry3d tip = toEigen(seg.getFrameToTip());
    if (joint.getType() == KDL::Joint::Fixed) {
      s.pre = Eigen::Isometry3d::Identity();
      s.post = tip;
    } else if (joint.getType() == KDL::Joint::RotAxis || joint.getType() == KDL::Joint::RotX ||
               joint.getType() == KDL::Joint::RotY || joint.getType() == KDL::Joint::RotZ) {
      // KDL: pose(q) = Trans(origin) * Rot(axis, q) * Trans(-origin) * tip, axis in the parent frame.
      const Eigen::Vector3d origin(joint.JointOrigin().x(), joint.JointOrigin().y(), joint.JointOrigin().z());
      s.pre = Eigen::Translation3d(origin) * Eigen::Isometry3d::Identity();
      s.post = Eigen::Translation3d(-origin) * tip;
      s.axis = Eigen::Vector3d(joint.JointAxis().x(), joint.JointAxis().y(), joint.JointAxis().z()).normalized();
      for (int k = 0; k < 3; ++k)
        if ((s.axis - Eigen::Vector3d::Unit(k)).norm() < 1e-15) s.unit_axis = k;
      s.joint = static_cast<int>(joint_names_.size());
      joint_names_.push_back(joint.getName());
    } else {
      throw std::invalid_argument("arm " + name_ + ": joint " + joint.getName() + " is not revolute or fixed");
    }
    segments_.push_back(s);
    link_names_.push_back(seg.getName());
    last_joint_before_.push_back(joint_names_.empty() ? -1 : static_cast<int>(joint_names_.size()) - 1);
  }
  if (limits_.size() != joint_names_.size())
    throw std::invalid_argument("arm " + name_ + ": " + std::to_string(limits_.size()) + " joint limits for " +
                                std::to_string(joint_names_.size()) + " joints");

  // reach(link, joint): how far the link origin can be from a point on the joint's axis, whatever the
  // configuration: the sum of the lengths of the fixed offsets between them (triangle inequality).
  const std::size_t nj = joint_names_.size();
  joint_reach_.assign(link_names_.size() * nj, 0.0);
  for (std::size_t link = 0; link < link_names_.size(); ++link) {
    double along = 0.0;  // accumulated offset length from the link back towards the root
    for (int s = static_cast<int>(link); s >= 0; --s) {
      along += segments_[s].post.translation().norm();
      if (segments_[s].joint >= 0) joint_reach_[link * nj + segments_[s].joint] = along;
      along += segments_[s].pre.translation().norm();
    }
  }
  computeWorkspaceBounds();
  detectUrKinematics();
}

int ArmModel::linkIndex(const std::string& link) const {
  auto it = std::find(link_names_.begin(), link_names_.end(), link);
  return it == link_names_.end() ? -1 : static_cast<int>(it - link_names_.begin());
}

void ArmModel::advance(Eigen::Isometry3d& f, const Segment& s, const double* q) const {
  if (s.joint >= 0) {
    f.translation() += f.linear() * s.pre.translation();
    const double c = std::cos(q[s.joint]), sn = std::sin(q[s.joint]);
    auto m = f.linear();  // a view into f
    if (s.unit_axis >= 0) {
      // Rotating about a frame axis mixes the other two columns.
      const int a = (s.unit_axis + 1) % 3, b = (s.unit_axis + 2) % 3;
      const Eigen::Vector3d ca = m.col(a), cb = m.col(b);
      m.col(a) = c * ca + sn * cb;
      m.col(b) = c * cb - sn * ca;
    } else {
      m = m * rotationAbout(s.axis, q[s.joint]);
    }
  }
  f.translation() += f.linear() * s.post.translation();
  f.linear() = f.linear() * s.post.linear();
}

void ArmModel::linkPoses(const double* q, Eigen::Isometry3d* out) const {
  Eigen::Isometry3d f = Eigen::Isometry3d::Identity();
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    advance(f, segments_[i], q);
    out[i] = f;
  }
}

Eigen::Isometry3d ArmModel::relativeLinkPose(int from, int to, const double* q) const {
  Eigen::Isometry3d f = Eigen::Isometry3d::Identity();
  for (int i = from + 1; i <= to; ++i) advance(f, segments_[i], q);
  return f;
}

std::string ArmModel::chainSignature(int from, int to) const {
  std::ostringstream out;
  out.precision(17);
  for (int i = from + 1; i <= to; ++i) {
    const Segment& s = segments_[i];
    out << s.pre.matrix().format(Eigen::IOFormat(17)) << s.post.matrix().format(Eigen::IOFormat(17))
        << s.axis.transpose().format(Eigen::IOFormat(17));
    if (s.joint >= 0) out << limits_[s.joint].lower << ' ' << limits_[s.joint].upper;
    out << ';';
  }
  return out.str();
}

Eigen::Isometry3d ArmModel::toolPose(const double* q) const {
  std::vector<Eigen::Isometry3d> poses(segments_.size());
  linkPoses(q, poses.data());
  return poses.back();
}

bool ArmModel::withinLimits(const double* q) const {
  for (std::size_t j = 0; j < limits_.size(); ++j)
    if (!std::isfinite(q[j]) || q[j] < limits_[j].lower || q[j] > limits_[j].upper) return false;
  return true;
}

double ArmModel::motionBound(int link, int joint, double extent) const {
  if (joint > last_joint_before_[link]) return 0.0;
  return joint_reach_[link * joint_names_.size() + joint] + extent;
}

double ArmModel::workspaceBound(int link, double extent) const { return origin_bound_[link] + extent; }

// How far each link origin can be from the workspace centre c, by walking the chain at q = 0 (world frame). No joint
// changes that distance by turning the first joint (c is on its axis). Then, while the joints' axes stay parallel
// to one direction u (a UR's shoulder, elbow and first wrist joint), each joint turns everything after it about u:
// the offsets between two such joints turn together, their components along u never change and the rest keeps its
// length, so the origin lies within sqrt(A^2 + P^2) of c (A: the sum of those components along u, P: the sum of
// the lengths of the rest, one per stretch between two joints). After the first joint not parallel to u, each
// further offset adds its length (the triangle inequality). Tighter than adding every offset's length (for a UR5's
// tool, 1.13 m instead of 1.24 m), and certified for every configuration, within the limits or not.
void ArmModel::computeWorkspaceBounds() {
  origin_bound_.assign(link_names_.size(), 0.0);
  Eigen::Isometry3d f = Eigen::Isometry3d::Identity();
  std::size_t s = 0;
  for (; s < segments_.size() && segments_[s].joint < 0; ++s) {  // fixed links before the first joint
    advance(f, segments_[s], nullptr);
  }
  workspace_centre_ = s < segments_.size() ? Eigen::Vector3d(f * segments_[s].pre.translation()) : f.translation();
  for (std::size_t link = 0; link < s; ++link) {
    Eigen::Isometry3d g = Eigen::Isometry3d::Identity();
    for (std::size_t i = 0; i <= link; ++i) advance(g, segments_[i], nullptr);
    origin_bound_[link] = (g.translation() - workspace_centre_).norm();
  }
  const std::vector<double> zero(joint_names_.size(), 0.0);
  Eigen::Vector3d u = Eigen::Vector3d::Zero();  // the parallel axes' direction, once the second joint sets it
  Eigen::Vector3d stretch = Eigen::Vector3d::Zero();  // offsets since the last joint (they turn together)
  double along = 0.0, across = 0.0;  // A and P over the closed stretches
  double run_end = -1.0, beyond = 0.0;  // once the parallel joints end: the bound there, and the lengths added since
  auto bound = [&]() {
    if (run_end >= 0.0) return run_end + beyond;
    const double a = along + u.dot(stretch);
    return std::sqrt(a * a + std::pow(across + (stretch - u.dot(stretch) * u).norm(), 2));
  };
  auto offset = [&](const Eigen::Vector3d& v) {
    if (run_end >= 0.0) {
      beyond += v.norm();
    } else {
      stretch += v;
    }
  };
  for (std::size_t i = s; i < segments_.size(); ++i) {
    const Segment& seg = segments_[i];
    if (i != s) offset(f.linear() * seg.pre.translation());  // the first joint's origin is c itself
    f.translation() += f.linear() * seg.pre.translation();
    if (seg.joint >= 0 && i != s && run_end < 0.0) {
      const Eigen::Vector3d w = f.linear() * seg.axis;  // this joint's axis at q = 0 (turns with the ones before)
      if (u.isZero()) u = w.normalized();
      if (w.normalized().cross(u).norm() > 1e-12) {
        run_end = bound();
      } else {
        along += u.dot(stretch);
        across += (stretch - u.dot(stretch) * u).norm();
        stretch.setZero();
      }
    }
    offset(f.linear() * seg.post.translation());
    f.translation() += f.linear() * seg.post.translation();
    f.linear() = f.linear() * seg.post.linear();
    // Before the second joint nothing but the first turns: the offsets add up exactly (u is still zero).
    origin_bound_[i] = u.isZero() && run_end < 0.0 ? stretch.norm() : bound();
  }
}

std::pair<Eigen::Vector3d, Eigen::Vector3d> ArmModel::ownAxis(int link) const {
  const int joint = last_joint_before_.at(link);
  if (joint < 0) throw std::invalid_argument("link " + link_names_[link] + " is moved by no joint");
  int s = link;
  while (segments_[s].joint != joint) --s;
  // In the joint's child frame the axis passes through post^-1 * 0 along post^T * axis; fixed segments after it
  // carry it on into the link's frame.
  Eigen::Vector3d point = segments_[s].post.inverse() * Eigen::Vector3d::Zero();
  Eigen::Vector3d dir = segments_[s].post.linear().transpose() * segments_[s].axis;
  for (int k = s + 1; k <= link; ++k) {
    point = segments_[k].post.inverse() * point;
    dir = segments_[k].post.linear().transpose() * dir;
  }
  return {point, dir.normalized()};
}

// The classic UR chain: world..base (fixed), pan, lift, elbow, wrist 1-3 (revolute), then fixed tool frames.
// DH lengths are read off the joint offsets; the frames relating URDF and DH (base rotation, joint directions,
// tool offset) are identified and then verified against the chain's own FK on random configurations.
void ArmModel::detectUrKinematics() {
  if (joint_names_.size() != 6) return;
  std::vector<int> seg_of_joint;
  for (std::size_t i = 0; i < segments_.size(); ++i)
    if (segments_[i].joint >= 0) seg_of_joint.push_back(static_cast<int>(i));
  auto offset = [&](int joint) { return (segments_[seg_of_joint[joint]].pre.translation()); };
  UrParameters p;
  p.d1 = offset(0).z();
  p.a2 = -offset(2).z();
  p.a3 = -offset(3).z();
  p.d4 = offset(1).y() + offset(2).y() + offset(4).y();
  p.d5 = offset(5).z();
  p.d6 = 0.0;  // absorbed into the tool offset
  auto ur = std::make_unique<UrKinematics>(p);

  // Base of the chain up to (not including) the pan joint.
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  for (int s = 0; s < seg_of_joint[0]; ++s) base = base * segments_[s].post;

  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  std::vector<std::array<double, 6>> probes(8);
  for (auto& q : probes)
    for (double& v : q) v = angle(rng);
  const double zero[6] = {0, 0, 0, 0, 0, 0};
  for (double base_yaw : {M_PI, 0.0}) {
    const Eigen::Isometry3d b = base * Eigen::AngleAxisd(base_yaw, Eigen::Vector3d::UnitZ());
    for (int signs = 0; signs < 64; ++signs) {
      double dir[6];
      for (int j = 0; j < 6; ++j) dir[j] = (signs >> j) & 1 ? -1.0 : 1.0;
      const Eigen::Isometry3d tool = ur->forward(zero).inverse() * b.inverse() * toolPose(zero);
      bool ok = true;
      for (const auto& q : probes) {
        double qd[6];
        for (int j = 0; j < 6; ++j) qd[j] = dir[j] * q[j];
        if (poseError(b * ur->forward(qd) * tool, toolPose(q.data())) > 1e-9) {
          ok = false;
          break;
        }
      }
      if (!ok) continue;
      ur_ = std::move(ur);
      ur_base_offset_ = b;
      ur_tool_offset_ = tool;
      for (int j = 0; j < 6; ++j) ur_joint_sign_[j] = dir[j];
      return;
    }
  }
}

std::vector<Eigen::VectorXd> ArmModel::inverseKinematics(const Eigen::Isometry3d& pose, const double* seed,
                                                         std::size_t* outside_limits) const {
  std::vector<Eigen::VectorXd> raw;
  if (ur_) {
    const Eigen::Isometry3d target = ur_base_offset_.inverse() * pose * ur_tool_offset_.inverse();
    for (const auto& s : ur_->inverse(target)) {
      Eigen::VectorXd q(6);
      for (int j = 0; j < 6; ++j) q[j] = ur_joint_sign_[j] * s[j];
      raw.push_back(q);
    }
  } else {
    raw = numericIk(pose, seed);
  }
  // Every representation within limits (q + 2*pi*k), then keep the ones whose FK really is the pose.
  std::vector<Eigen::VectorXd> out;
  if (outside_limits) *outside_limits = 0;
  for (const auto& q0 : raw) {
    std::vector<Eigen::VectorXd> variants{q0};
    for (std::size_t j = 0; j < numJoints(); ++j) {
      std::vector<Eigen::VectorXd> next;
      for (const auto& v : variants) {
        for (int k = -2; k <= 2; ++k) {
          Eigen::VectorXd w = v;
          w[j] = v[j] + 2.0 * M_PI * k;
          if (w[j] >= limits_[j].lower - 1e-12 && w[j] <= limits_[j].upper + 1e-12) {
            w[j] = std::min(std::max(w[j], limits_[j].lower), limits_[j].upper);
            next.push_back(w);
          }
        }
      }
      variants.swap(next);
    }
    if (variants.empty() && outside_limits && poseError(toolPose(q0.data()), pose) < 1e-8) ++*outside_limits;
    for (const auto& v : variants)
      if (poseError(toolPose(v.data()), pose) < 1e-8) out.push_back(v);
  }
  if (seed) {
    // Nearest first by the time the slowest joint needs to get there.
    auto cost = [&](const Eigen::VectorXd& q) {
      double t = 0.0;
      for (std::size_t j = 0; j < numJoints(); ++j) t = std::max(t, std::abs(q[j] - seed[j]) / limits_[j].velocity);
      return t;
    };
    std::stable_sort(out.begin(), out.end(),
                     [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) { return cost(a) < cost(b); });
  }
  return out;
}

std::vector<Eigen::VectorXd> ArmModel::numericIk(const Eigen::Isometry3d& pose, const double* seed) const {
  // KDL's solvers keep mutable state: one per call keeps this method thread safe.
  KDL::ChainIkSolverPos_LMA solver(chain_, 1e-12, 500, 1e-15);
  const unsigned n = chain_.getNrOfJoints();
  const KDL::Frame target = toKdl(pose);
  std::mt19937 rng(1);
  std::vector<Eigen::VectorXd> found;
  for (int attempt = 0; attempt < 32; ++attempt) {
    KDL::JntArray init(n), result(n);
    for (unsigned j = 0; j < n; ++j) {
      std::uniform_real_distribution<double> u(limits_[j].lower, limits_[j].upper);
      init(j) = (attempt == 0 && seed) ? seed[j] : u(rng);
    }
    if (solver.CartToJnt(init, target, result) < 0) continue;
    Eigen::VectorXd q(n);
    for (unsigned j = 0; j < n; ++j) q[j] = std::remainder(result(j), 2.0 * M_PI);
    bool duplicate = false;
    for (const auto& f : found) duplicate |= (f - q).cwiseAbs().maxCoeff() < 1e-6;
    if (!duplicate) found.push_back(q);
  }
  return found;
}

}  // namespace multi_arm_planner::core
