#pragma once
/// \file Environment objects: static obstacles that can be added, moved and removed at run time.

#include <string>

#include "multi_arm_planner/shape.h"

namespace multi_arm_planner::core {

/// \brief A named obstacle in the cell's world frame.
struct EnvironmentObject {
  std::string name;
  Shape shape;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

}  // namespace multi_arm_planner::core
