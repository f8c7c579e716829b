#pragma once
/// \file Joint-space paths made quicker to execute at rest at every waypoint (timeParameterize's timing).

#include <vector>

#include <ompl/geometric/PathGeometric.h>

#include "multi_arm_planner/arm_model.h"

namespace multi_arm_planner::core {

/// \brief Of a path in a RealVectorStateSpace, pulls each inner waypoint towards the middle of its neighbours
/// (half, a quarter, an eighth of the way) while it stays valid, both its moves stay valid (the path's
/// SpaceInformation answers both) and the motion gets quicker, for at most `rounds` passes. OMPL's shortcuts
/// shorten a path in joint space, not its duration. Returns the duration of the path at rest at every waypoint.
double quickenPath(ompl::geometric::PathGeometric& path, const std::vector<JointLimits>& limits, int rounds = 4);

}  // namespace multi_arm_planner::core
