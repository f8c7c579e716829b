#pragma once
/// \file What the cell takes from a MoveIt SRDF: the link pairs whose collisions are disabled, and named joint
/// states (group_state) for use as home poses.

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace multi_arm_planner::core {

/// \brief One <group_state>: joint values by joint name.
struct GroupState {
  std::string name;
  std::string group;
  std::map<std::string, double> joints;
};

struct Srdf {
  std::vector<std::pair<std::string, std::string>> disabled_collisions;  ///< link pairs, as MoveIt's ACM.
  std::vector<GroupState> group_states;
  /// \brief The group_state `name` of `group`, or nullptr.
  const GroupState* findState(const std::string& group, const std::string& name) const;
};

/// \brief Parses SRDF text (empty text = no SRDF). Elements the cell does not use (groups, end effectors, virtual
/// joints, passive joints) are ignored. Throws std::invalid_argument for malformed XML or entries.
Srdf parseSrdf(const std::string& xml);

}  // namespace multi_arm_planner::core
