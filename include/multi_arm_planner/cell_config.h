#pragma once
/// \file The cell configuration (config/two_arms.yaml) as the core reads it: arms, environment, collision settings.

#include <string>
#include <vector>

#include "multi_arm_planner/environment.h"

namespace multi_arm_planner::core {

/// \brief One arm entry of the cell configuration.
struct ArmConfig {
  std::string name;            ///< e.g. "left_arm".
  std::string prefix;          ///< prepended to the model's (or the arm's own URDF's) link and joint names.
  std::string base_link;       ///< optional; empty = the prefixed link mounted on the world frame.
  std::string tool_link;       ///< optional; empty = the one leaf link below base_link (e.g. "left_tool0").
  std::vector<double> home;    ///< home configuration (all zeros is rarely a valid state), or:
  std::string home_state;      ///< the name of an SRDF group_state of this arm's group.
  std::string group;           ///< the arm's SRDF group (for group_state); empty = the arm's name.
  std::vector<double> acceleration_limits;  ///< per joint (rad/s^2); empty = the default for every joint.
  std::vector<double> jerk_limits;          ///< per joint (rad/s^3); empty = the default for every joint.
};

/// \brief What the core needs from the cell configuration file. The URDF supplies kinematics and link shapes.
struct CellConfig {
  std::string name = "cell";
  std::string frame = "world";
  std::vector<ArmConfig> arms;
  std::vector<EnvironmentObject> environment;
  double padding = 0.0;              ///< clearance margin added around every robot shape (m).
  double motion_clearance = 0.001;   ///< certified motions keep this much (m) beyond the padding at every instant.
  /// s: the StateChecker certifies each state of the planned arm at t free of the other arms over [t - m, t + m].
  double time_margin = 0.05;
  double default_acceleration_limit = 5.0;  ///< rad/s^2, for joints without an explicit limit.
  double default_jerk_limit = 50.0;         ///< rad/s^3, for joints without an explicit limit.
  /// "none": robot meshes are checked as meshes; "capsules": each is replaced by a few capsules whose union holds
  /// its every triangle (conservative for the mesh checks, and much cheaper, as VAMP's spherized models).
  std::string mesh_approximation = "none";
};

/// \brief Parses the YAML text of a cell configuration (the arm model files are the URDF generator's business).
/// Throws std::invalid_argument with a message naming the offending entry.
CellConfig parseCellConfig(const std::string& yaml_text);

}  // namespace multi_arm_planner::core
