#pragma once
/// \file The paper's Rework (section III): a collision-free timed path for one arm from a timed start to a goal
/// configuration, around the other arms as they move. Planned with OMPL in space-time: a state is (joints, absolute
/// time), every edge moves forward in time no faster than the joints' limits allow (a rest-to-rest minimum-jerk
/// move), and waiting in place is a legal edge — often the best fix is to let the other arm pass.

#include <atomic>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "multi_arm_planner/state_checker.h"
#include "multi_arm_planner/trajectory.h"

namespace multi_arm_planner::core {

/// \brief Which RRT variant reworks the stretch (the paper's four).
enum class ReworkPlanner {
  Rrt,        ///< "rrt": OMPL's RRT.
  RrtStar,    ///< "rrt_star": OMPL's RRT*, returning its first solution.
  BiRrt,      ///< "birrt": OMPL's RRT-Connect (bidirectional RRT).
  BiRrtStar,  ///< "birrt_star": bidirectional RRT* (BiRRTstar, on OMPL's planner interface).
};
/// \brief Parses "rrt", "rrt_star", "birrt", "birrt_star"; throws std::invalid_argument otherwise.
ReworkPlanner parseReworkPlanner(const std::string& name);
const char* reworkPlannerName(ReworkPlanner planner);

/// \brief How random configurations are drawn.
enum class ReworkSampler {
  Uniform,            ///< "uniform": every joint uniform within its limits.
  InfluentialJoints,  ///< "influential": the first joints uniform, the rest taken from the goal (paper, section III).
};
ReworkSampler parseReworkSampler(const std::string& name);

/// \brief One rework problem. Times are absolute (the checker's clock).
struct ReworkRequest {
  int arm = 0;
  Eigen::VectorXd from;      ///< start configuration, at rest
  double t_from = 0.0;       ///< when the arm is at `from`
  Eigen::VectorXd to;        ///< goal configuration, reached at rest at any later time
  ReworkPlanner planner = ReworkPlanner::BiRrt;
  ReworkSampler sampler = ReworkSampler::Uniform;
  int influential_joints = 3;  ///< for ReworkSampler::InfluentialJoints
  double budget = 1.0;         ///< planning time budget (s)
  double horizon = 0.0;        ///< latest arrival, seconds after t_from; 0 = derived from the others' trajectories
  bool simplify = true;        ///< shortcut the path (only with budget left)
  /// Seconds of further planner runs after the first solution, within the budget, keeping the certified trajectory
  /// that arrives first: a path's duration varies by a third from run to run. 0 = the first solution (Table I).
  double refine = 0.0;
  const std::atomic<bool>* stop = nullptr;  ///< optional: planning gives up as soon as this becomes true
};

/// \brief Which search found a Rework's answer.
enum class ReworkSearch {
  None,             ///< nothing found
  AmongParkedArms,  ///< no other arm moves after t_from: a joint-space path, timed afterwards
  PathThenTiming,   ///< a path around where the others will rest, followed after the shortest certified wait
  SpaceTime,        ///< the space-time search, with the others moving
};
const char* reworkSearchName(ReworkSearch search);

/// \brief The answer: a time-parameterised segment starting at t_from, or a reason.
struct ReworkResult {
  bool success = false;
  Trajectory trajectory;      ///< starts at `from` at t_from (startTime() == t_from), ends at rest at `to`
  double planning_time = 0.0; ///< seconds of wall clock spent
  double solution_time = 0.0; ///< of those, the seconds until the first solution (the rest refined it)
  std::string reason;         ///< why it failed (empty on success)
  std::size_t attempts = 0;   ///< planner runs: restarted with a growing time slice, or when a result fails the re-check
  ReworkSearch search = ReworkSearch::None;  ///< which search found it
};

/// \brief Reworks the stretch. The checker holds the other arms' committed trajectories; the result is re-checked
/// whole, densely and in time, before it is returned. Thread safe as long as each thread has its own checker.
ReworkResult rework(const StateChecker& checker, const ReworkRequest& request);

/// \brief The paper's Extend with the re-timing of what follows: the naive trajectory up to rest point `from_index`,
/// then `segment` (which must start there at that time), then the naive points after rest point `to_index`
/// shifted to follow the segment's arrival.
Trajectory spliceRework(const Trajectory& naive, std::size_t from_index, std::size_t to_index, const Trajectory& segment);

}  // namespace multi_arm_planner::core
