#pragma once
/// \file The GroupCommander's naive trajectory (paper, section II-A): from the arm's current state to a tool pose,
/// free of self-collision and of the static environment, within the joint limits. The other arms are ignored, as
/// in the paper: they are the Planner's business.

#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "multi_arm_planner/collision_scene.h"
#include "multi_arm_planner/trajectory.h"

namespace multi_arm_planner::core {

/// \brief One naive planning request.
struct NaivePlanRequest {
  int arm = 0;
  Eigen::VectorXd start;       ///< the arm's current joints
  Eigen::Isometry3d goal = Eigen::Isometry3d::Identity();  ///< tool link pose in the world frame
  Eigen::VectorXd goal_joints;  ///< when set, the goal configuration itself (one IK solution of a pose): no IK
  double start_time = 0.0;     ///< absolute start time of the trajectory
  double budget = 1.0;         ///< seconds for the OMPL fallback
};

/// \brief Why a naive plan failed, so callers can tell the user which.
enum class NaivePlanError { None, Unreachable, OutsideLimits, GoalInCollision, StartInvalid, NoPath };

/// \brief The naive trajectory, or why there is none.
struct NaivePlanResult {
  bool success = false;
  NaivePlanError error = NaivePlanError::None;
  std::string reason;
  Eigen::VectorXd goal;        ///< chosen IK solution
  std::vector<Eigen::VectorXd> waypoints;  ///< the joint-space path (rest points of the trajectory)
  bool straight = false;       ///< the straight joint-space path was certified free
  Trajectory trajectory;
  double planning_time = 0.0;
};

/// \brief Of the IK solutions within limits and free of self and environment collision (or `goal_joints` when
/// given), goes to the nearest (by the time the slowest joint needs): straight if certified free, else by a path
/// OMPL's RRT-Connect plus shortcutting finds within a quarter of the budget; failing that, to the nearest other
/// one a straight move reaches, else by a path to any of them. Then time-parameterises it. `scene` is copied and
/// focused on the arm.
NaivePlanResult naivePlan(const CollisionScene& scene, const NaivePlanRequest& request);

}  // namespace multi_arm_planner::core
