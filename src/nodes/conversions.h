#pragma once
// Message <-> core conversions for the thin roscpp nodes. Every function validates what it reads and throws
// std::invalid_argument with a message a caller can act on.
#include <ros/node_handle.h>
#include <geometry_msgs/Pose.h>
#include <geometry_msgs/PoseStamped.h>
#include <multi_arm_planner/AttachedObject.h>
#include <multi_arm_planner/Contact.h>
#include <multi_arm_planner/EnvironmentObject.h>
#include <trajectory_msgs/JointTrajectory.h>

#include <string>
#include <vector>

#include "multi_arm_planner/cell_model.h"
#include "multi_arm_planner/collision_scene.h"
#include "multi_arm_planner/trajectory.h"

namespace multi_arm_planner {

// Core types sit in multi_arm_planner::core; the generated messages of the same names in multi_arm_planner.

/// Maps request joint names (any order, every cell joint exactly once) to full-cell state indices.
/// Caches the last name list, since callers send the same one every time.
class JointOrder {
 public:
  explicit JointOrder(const core::CellModel& model) : model_(model) {}
  /// Index into the full-cell state of each request joint; throws on unknown, duplicate or missing names.
  const std::vector<int>& indices(const std::vector<std::string>& names);
  /// Rearranges K states of request order (row-major) into full-cell order.
  void toCellOrder(const std::vector<std::string>& names, const std::vector<double>& positions,
                   std::vector<double>& out);

 private:
  const core::CellModel& model_;
  std::vector<std::string> names_;
  std::vector<int> indices_;
};

/// The cell model from the parameters robot_description and cell_config (the YAML text) in nh's namespace.
/// Throws std::invalid_argument saying what is missing or wrong.
std::shared_ptr<const core::CellModel> loadModelFromParams(const ros::NodeHandle& nh);

/// A pose message in the cell frame; a zero or non-finite quaternion or position is rejected, a near-unit
/// quaternion normalised. frame_id must be empty or the cell frame (with or without a leading '/').
Eigen::Isometry3d poseFromMsg(const geometry_msgs::Pose& pose);
Eigen::Isometry3d poseFromMsg(const geometry_msgs::PoseStamped& pose, const std::string& cell_frame);
geometry_msgs::Pose poseToMsg(const Eigen::Isometry3d& pose);

core::EnvironmentObject objectFromMsg(const EnvironmentObject& msg);
EnvironmentObject objectToMsg(const core::EnvironmentObject& object);
core::AttachedObject attachedFromMsg(const AttachedObject& msg);
AttachedObject attachedToMsg(const core::AttachedObject& attached);
Contact contactToMsg(const core::Contact& contact);

/// A JointTrajectory of exactly one arm of the cell (its joints once each, in any order) as a core trajectory in
/// that arm's joint order; `arm` receives the arm's index. header.stamp is the absolute start time, velocities and
/// accelerations may be empty (zeros). Throws on names that are not exactly one arm's joints, and on everything
/// core::trajectoryFromMessage rejects (with the arm's joint limits).
core::Trajectory trajectoryFromMsg(const trajectory_msgs::JointTrajectory& msg, const core::CellModel& model, int& arm);
/// A core trajectory of `arm` as a JointTrajectory: header.stamp = its start time, the arm's joint names, every
/// point with positions, velocities, accelerations and time_from_start. Throws when the start time cannot be a
/// ros::Time (negative or beyond 2^32 s).
trajectory_msgs::JointTrajectory trajectoryToMsg(const core::Trajectory& trajectory, const core::ArmModel& arm);

}  // namespace multi_arm_planner
