#include "multi_arm_planner/path_quickening.h"

#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>

#include <Eigen/Core>

#include "multi_arm_planner/trajectory.h"

namespace multi_arm_planner::core {
namespace ob = ompl::base;

namespace {

Eigen::Map<Eigen::VectorXd> joints(ob::State* s, std::size_t dof) {
  return Eigen::Map<Eigen::VectorXd>(s->as<ob::RealVectorStateSpace::StateType>()->values, dof);
}

double moveDuration(const Eigen::VectorXd& from, const Eigen::VectorXd& to, const std::vector<JointLimits>& limits) {
  const Eigen::VectorXd dq = to - from;
  return SCurve::minimumDuration(dq.data(), limits);
}

// The duration of the path at rest at every waypoint, each move the SCurve.
double restToRestDuration(ompl::geometric::PathGeometric& path, const std::vector<JointLimits>& limits) {
  double duration = 0.0;
  for (std::size_t i = 1; i < path.getStateCount(); ++i)
    duration += moveDuration(joints(path.getState(i - 1), limits.size()), joints(path.getState(i), limits.size()),
                             limits);
  return duration;
}

}  // namespace

double quickenPath(ompl::geometric::PathGeometric& path, const std::vector<JointLimits>& limits, int rounds) {
  const ob::SpaceInformationPtr& si = path.getSpaceInformation();
  const std::size_t dof = limits.size();
  ob::ScopedState<> candidate(si->getStateSpace());
  for (int round = 0; round < rounds; ++round) {
    bool moved = false;
    for (std::size_t i = 1; i + 1 < path.getStateCount(); ++i) {
      ob::State *before = path.getState(i - 1), *here = path.getState(i), *after = path.getState(i + 1);
      const Eigen::VectorXd prev = joints(before, dof), now = joints(here, dof), next = joints(after, dof);
      const double current = moveDuration(prev, now, limits) + moveDuration(now, next, limits);
      const Eigen::VectorXd towards = 0.5 * (prev + next) - now;
      for (double step = 0.5; step >= 0.125; step *= 0.5) {
        const Eigen::VectorXd q = now + step * towards;
        if (moveDuration(prev, q, limits) + moveDuration(q, next, limits) >= current - 1e-6) continue;
        joints(candidate.get(), dof) = q;
        if (si->isValid(candidate.get()) && si->checkMotion(before, candidate.get()) &&
            si->checkMotion(candidate.get(), after)) {
          si->copyState(here, candidate.get());
          moved = true;
          break;
        }
      }
    }
    if (!moved) break;
  }
  return restToRestDuration(path, limits);
}

}  // namespace multi_arm_planner::core
