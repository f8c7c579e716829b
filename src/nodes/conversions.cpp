#include "conversions.h"

#include <cmath>
#include <stdexcept>

namespace multi_arm_planner {

const std::vector<int>& JointOrder::indices(const std::vector<std::string>& names) {
  if (names == names_) return indices_;
  const std::size_t n = model_.numJoints();
  if (names.size() != n)
    throw std::invalid_argument("expected the cell's " + std::to_string(n) + " joint names, got " +
                                std::to_string(names.size()));
  std::vector<int> idx(n);
  std::vector<bool> seen(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    const int j = model_.jointIndex(names[i]);
    if (j < 0) throw std::invalid_argument("unknown joint name '" + names[i] + "'");
    if (seen[j]) throw std::invalid_argument("joint '" + names[i] + "' appears twice");
    seen[j] = true;
    idx[i] = j;
  }
  names_ = names;
  indices_ = idx;
  return indices_;
}

void JointOrder::toCellOrder(const std::vector<std::string>& names, const std::vector<double>& positions,
                             std::vector<double>& out) {
  const auto& idx = indices(names);
  const std::size_t n = idx.size();
  if (positions.size() % n != 0)
    throw std::invalid_argument("positions has " + std::to_string(positions.size()) +
                                " values, not a multiple of the " + std::to_string(n) + " joint names");
  out.resize(positions.size());
  for (std::size_t k = 0; k < positions.size(); k += n) {
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(positions[k + i]))
        throw std::invalid_argument("state " + std::to_string(k / n) + ": joint " + names[i] + " is not finite");
      out[k + idx[i]] = positions[k + i];
    }
  }
}

Eigen::Isometry3d poseFromMsg(const geometry_msgs::Pose& p) {
  const Eigen::Vector3d t(p.position.x, p.position.y, p.position.z);
  Eigen::Quaterniond q(p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z);
  if (!t.allFinite() || !q.coeffs().allFinite()) throw std::invalid_argument("pose has non-finite values");
  const double norm = q.norm();
  if (norm < 1e-9) throw std::invalid_argument("pose orientation is a zero quaternion");
  if (std::abs(norm - 1.0) > 1e-3)
    throw std::invalid_argument("pose orientation quaternion has norm " + std::to_string(norm) + ", expected 1");
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.translation() = t;
  out.linear() = q.normalized().toRotationMatrix();
  return out;
}

Eigen::Isometry3d poseFromMsg(const geometry_msgs::PoseStamped& pose, const std::string& cell_frame) {
  const std::string& f = pose.header.frame_id;
  if (!f.empty() && f != cell_frame && f != "/" + cell_frame)
    throw std::invalid_argument("pose frame '" + f + "' is not the cell frame '" + cell_frame + "'");
  return poseFromMsg(pose.pose);
}

geometry_msgs::Pose poseToMsg(const Eigen::Isometry3d& pose) {
  geometry_msgs::Pose p;
  p.position.x = pose.translation().x();
  p.position.y = pose.translation().y();
  p.position.z = pose.translation().z();
  const Eigen::Quaterniond q(pose.linear());
  p.orientation.w = q.w();
  p.orientation.x = q.x();
  p.orientation.y = q.y();
  p.orientation.z = q.z();
  return p;
}

core::EnvironmentObject objectFromMsg(const EnvironmentObject& msg) {
  core::EnvironmentObject obj;
  obj.name = msg.name;
  obj.shape = core::Shape::fromDimensions(msg.type, msg.dimensions);
  obj.pose = poseFromMsg(msg.pose);
  return obj;
}

EnvironmentObject objectToMsg(const core::EnvironmentObject& object) {
  EnvironmentObject msg;
  msg.name = object.name;
  msg.type = object.shape.typeName();
  msg.dimensions = object.shape.dimensions();
  msg.pose = poseToMsg(object.pose);
  return msg;
}

Contact contactToMsg(const core::Contact& c) {
  Contact msg;
  msg.body_a = c.body_a;
  msg.body_b = c.body_b;
  msg.depth = c.depth;
  msg.position.x = c.point.x();
  msg.position.y = c.point.y();
  msg.position.z = c.point.z();
  return msg;
}

}  // namespace multi_arm_planner
