#include "conversions.h"

#include <cmath>
#include <cstdint>
#include <limits>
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

std::shared_ptr<const core::CellModel> loadModelFromParams(const ros::NodeHandle& nh) {
  std::string urdf, config;
  if (!nh.getParam("robot_description", urdf) || !nh.getParam("cell_config", config))
    throw std::invalid_argument("the parameters " + nh.resolveName("robot_description") + " and " +
                                nh.resolveName("cell_config") + " (the cell configuration's YAML text) are needed");
  std::string srdf;  // optional, MoveIt's name for it
  nh.getParam("robot_description_semantic", srdf);
  return core::CellModel::load(urdf, core::parseCellConfig(config), srdf);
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
  std::vector<Eigen::Vector3d> vertices;
  for (const auto& v : msg.vertices) vertices.emplace_back(v.x, v.y, v.z);
  obj.shape = core::Shape::fromDescription(msg.type, msg.dimensions, msg.mesh, vertices, msg.triangles);
  obj.pose = poseFromMsg(msg.pose);
  return obj;
}

EnvironmentObject objectToMsg(const core::EnvironmentObject& object) {
  EnvironmentObject msg;
  msg.name = object.name;
  msg.type = object.shape.typeName();
  msg.dimensions = object.shape.dimensions();
  msg.pose = poseToMsg(object.pose);
  if (object.shape.type == core::Shape::Type::Mesh) {  // inline (scaled already), so no reader needs the file
    const core::Mesh& mesh = *object.shape.mesh;
    msg.mesh = mesh.resource;
    msg.vertices.resize(mesh.vertices.size());
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      msg.vertices[i].x = mesh.vertices[i].x();
      msg.vertices[i].y = mesh.vertices[i].y();
      msg.vertices[i].z = mesh.vertices[i].z();
    }
    for (const auto& t : mesh.triangles) msg.triangles.insert(msg.triangles.end(), t.begin(), t.end());
  }
  return msg;
}

core::AttachedObject attachedFromMsg(const AttachedObject& msg) {
  const core::EnvironmentObject object = objectFromMsg(msg.object);
  return {object.name, msg.link, object.shape, object.pose, msg.touch_links};
}

AttachedObject attachedToMsg(const core::AttachedObject& attached) {
  AttachedObject msg;
  msg.link = attached.link;
  msg.object = objectToMsg({attached.name, attached.shape, attached.pose});
  msg.touch_links = attached.touch_links;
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

core::Trajectory trajectoryFromMsg(const trajectory_msgs::JointTrajectory& msg, const core::CellModel& model, int& arm) {
  // The arm is the one owning the first name; every other name must be one of its joints. The rest (distinct
  // names, points, lengths, finite values, times, limits) is the core's one validator.
  auto arm_of = [&](const std::string& name) {
    const int j = model.jointIndex(name);
    if (j < 0) throw std::invalid_argument("trajectory: unknown joint name '" + name + "'");
    for (std::size_t a = 0; a < model.arms().size(); ++a) {
      const std::size_t off = model.jointOffset(static_cast<int>(a));
      if (static_cast<std::size_t>(j) >= off && static_cast<std::size_t>(j) < off + model.arms()[a].numJoints())
        return std::make_pair(static_cast<int>(a), static_cast<std::size_t>(j) - off);
    }
    throw std::invalid_argument("trajectory: joint '" + name + "' belongs to no arm");
  };
  int a = -1;
  std::vector<std::size_t> local;        // each message column's index in the arm's joint order
  std::vector<core::JointLimits> limits;  // in the message's joint order
  for (const std::string& name : msg.joint_names) {
    const auto [ai, li] = arm_of(name);
    if (a < 0) a = ai;
    if (ai != a)
      throw std::invalid_argument("trajectory mixes the joints of " + model.arms()[a].name() + " and " +
                                  model.arms()[ai].name() + ": one trajectory holds one arm");
    local.push_back(li);
    limits.push_back(model.arms()[a].limits()[li]);
  }
  std::vector<core::TrajectoryMsgPoint> points(msg.points.size());
  for (std::size_t k = 0; k < msg.points.size(); ++k) {
    const auto& p = msg.points[k];
    points[k] = {p.time_from_start.toSec(), p.positions, p.velocities, p.accelerations};
  }
  const std::string what = a < 0 ? "trajectory" : "trajectory of " + model.arms()[a].name();
  const core::Trajectory named =
      core::trajectoryFromMessage(msg.joint_names, points, msg.header.stamp.toSec(), limits, what);
  const core::ArmModel& model_arm = model.arms()[a];
  const std::size_t dof = model_arm.numJoints();
  if (msg.joint_names.size() != dof)
    throw std::invalid_argument(what + " names " + std::to_string(msg.joint_names.size()) + " of its " +
                                std::to_string(dof) + " joints");
  // Distinct names of the arm, as many as its joints: a permutation of them.
  core::Trajectory traj(dof, named.startTime());
  std::vector<double> q(dof), qd(dof), qdd(dof);
  for (std::size_t k = 0; k < named.size(); ++k) {
    for (std::size_t i = 0; i < dof; ++i) {
      q[local[i]] = named.position(k)[i];
      qd[local[i]] = named.velocity(k)[i];
      qdd[local[i]] = named.acceleration(k)[i];
    }
    traj.addPoint(named.timeFromStart(k), q.data(), qd.data(), qdd.data());
  }
  arm = a;
  return traj;
}

trajectory_msgs::JointTrajectory trajectoryToMsg(const core::Trajectory& traj, const core::ArmModel& arm) {
  if (traj.dof() != arm.numJoints())
    throw std::invalid_argument("trajectory has " + std::to_string(traj.dof()) + " joints, arm " + arm.name() + " " +
                                std::to_string(arm.numJoints()));
  const double start = traj.startTime();
  if (!(start >= 0.0) || start > static_cast<double>(std::numeric_limits<std::uint32_t>::max()))
    throw std::invalid_argument("trajectory start time " + std::to_string(start) + " s is not a valid ros::Time");
  trajectory_msgs::JointTrajectory msg;
  msg.header.stamp = ros::Time(start);
  msg.joint_names = arm.jointNames();
  const std::size_t dof = traj.dof();
  msg.points.resize(traj.size());
  for (std::size_t k = 0; k < traj.size(); ++k) {
    auto& p = msg.points[k];
    p.positions.assign(traj.position(k), traj.position(k) + dof);
    p.velocities.assign(traj.velocity(k), traj.velocity(k) + dof);
    p.accelerations.assign(traj.acceleration(k), traj.acceleration(k) + dof);
    p.time_from_start = ros::Duration(traj.timeFromStart(k));
  }
  return msg;
}

}  // namespace multi_arm_planner
