#include "multi_arm_planner/naive_planner.h"
#include "multi_arm_planner/path_quickening.h"
#include "multi_arm_planner/whole_motion_validator.h"

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

namespace multi_arm_planner::core {
namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

// Joint-space validity and certified motions for one arm; the rest of the cell state is fixed (and ignored by
// the focused scene).
struct ArmSpace {
  const CollisionScene& scene;
  std::size_t offset, dof;
  mutable Eigen::VectorXd full_a, full_b;

  bool valid(const double* q) const {
    full_a.segment(offset, dof) = Eigen::Map<const Eigen::VectorXd>(q, dof);
    return scene.isValid(full_a.data());
  }
  bool motion(const double* q1, const double* q2) const {
    full_a.segment(offset, dof) = Eigen::Map<const Eigen::VectorXd>(q1, dof);
    full_b.segment(offset, dof) = Eigen::Map<const Eigen::VectorXd>(q2, dof);
    return scene.isSegmentValid(full_a.data(), full_b.data());
  }
};

constexpr int kDetourRuns = 8;             // path searches for one detour at most
constexpr double kDetourRefineTime = 0.05;  // s for the searches after the first

class ArmMotionValidator : public WholeMotionValidator {
 public:
  ArmMotionValidator(const ob::SpaceInformationPtr& si, const ArmSpace& arm) : WholeMotionValidator(si), arm_(arm) {}
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    return arm_.motion(a->as<ob::RealVectorStateSpace::StateType>()->values,
                       b->as<ob::RealVectorStateSpace::StateType>()->values);
  }

 private:
  const ArmSpace& arm_;
};

}  // namespace

NaivePlanResult naivePlan(const CollisionScene& scene_in, const NaivePlanRequest& req) {
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  NaivePlanResult out;
  auto fail = [&](NaivePlanError e, const std::string& why) {
    out.error = e;
    out.reason = why;
    out.planning_time = elapsed();
    return out;
  };
  const CellModel& model = scene_in.model();
  if (req.arm < 0 || req.arm >= static_cast<int>(model.arms().size()))
    throw std::invalid_argument("naive plan: arm index out of range");
  const ArmModel& arm = model.arms()[req.arm];
  if (static_cast<std::size_t>(req.start.size()) != arm.numJoints() || !req.start.allFinite())
    throw std::invalid_argument("naive plan: start needs " + std::to_string(arm.numJoints()) + " finite values");
  if (!req.goal.matrix().allFinite()) throw std::invalid_argument("naive plan: goal pose is not finite");

  auto scene = scene_in.clone();
  scene->setFocusArm(req.arm);
  ArmSpace space{*scene, model.jointOffset(req.arm), arm.numJoints(), model.home(), model.home()};
  if (!arm.withinLimits(req.start.data())) return fail(NaivePlanError::StartInvalid, "start is outside the joint limits");
  if (!space.valid(req.start.data()))
    return fail(NaivePlanError::StartInvalid, "start is in collision with the arm itself or the environment");

  std::size_t outside = 0;
  std::vector<Eigen::VectorXd> solutions;
  if (req.goal_joints.size()) {
    if (static_cast<std::size_t>(req.goal_joints.size()) != arm.numJoints() || !req.goal_joints.allFinite())
      throw std::invalid_argument("naive plan: goal joints need " + std::to_string(arm.numJoints()) + " finite values");
    if (arm.withinLimits(req.goal_joints.data()))
      solutions.push_back(req.goal_joints);
    else
      outside = 1;
  } else {
    solutions = arm.inverseKinematics(req.goal, req.start.data(), &outside);
  }
  if (solutions.empty()) {
    return outside ? fail(NaivePlanError::OutsideLimits, std::to_string(outside) +
                                                             " IK solutions reach the pose, all outside the joint limits")
                   : fail(NaivePlanError::Unreachable, "the pose is out of reach of " + arm.name());
  }
  std::vector<Eigen::VectorXd> valid_goals;  // the valid solutions, nearest first
  for (const auto& q : solutions)
    if (space.valid(q.data())) valid_goals.push_back(q);
  if (valid_goals.empty()) {
    space.full_a.segment(space.offset, space.dof) = solutions.front();
    std::ostringstream why;
    why << "all " << solutions.size() << " IK solutions collide";
    const StateCheck c = scene->check(space.full_a.data(), 1);
    if (!c.contacts.empty()) why << " (nearest: " << c.contacts[0].body_a << " with " << c.contacts[0].body_b << ")";
    return fail(NaivePlanError::GoalInCollision, why.str());
  }

  auto straight = [&](const Eigen::VectorXd& q) {
    if (!space.motion(req.start.data(), q.data())) return false;
    out.goal = q;
    out.straight = true;
    out.waypoints = {req.start, q};
    return true;
  };
  // RRT-Connect plus shortcutting to any of `targets` within `seconds`.
  std::shared_ptr<ob::SpaceInformation> si;  // set up for the first path search only: a straight move needs none
  auto path_to = [&](const std::vector<Eigen::VectorXd>& targets, double seconds) {
    if (!si) {
      ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
      auto space_rv = std::make_shared<ob::RealVectorStateSpace>(arm.numJoints());
      ob::RealVectorBounds bounds(arm.numJoints());
      for (std::size_t j = 0; j < arm.numJoints(); ++j) {
        bounds.setLow(j, arm.limits()[j].lower);
        bounds.setHigh(j, arm.limits()[j].upper);
      }
      space_rv->setBounds(bounds);
      si = std::make_shared<ob::SpaceInformation>(space_rv);
      si->setStateValidityChecker(
          [&space](const ob::State* s) { return space.valid(s->as<ob::RealVectorStateSpace::StateType>()->values); });
      si->setMotionValidator(std::make_shared<ArmMotionValidator>(si, space));
      si->setup();
    }
    const ob::StateSpacePtr& rv = si->getStateSpace();
    ob::ScopedState<> start(rv);
    for (std::size_t j = 0; j < arm.numJoints(); ++j) start[j] = req.start[j];
    auto goals = std::make_shared<ob::GoalStates>(si);
    for (const auto& q : targets) {
      ob::ScopedState<> goal(rv);
      for (std::size_t j = 0; j < arm.numJoints(); ++j) goal[j] = q[j];
      goals->addState(goal);
    }
    // Several runs, each path shortcut and pulled taut, the one whose motion is quickest kept: from run to run a
    // detour's duration varies by a third (the harvest canopy: 2.4-3.4 s), and a run takes milliseconds. The
    // first run may take all of `seconds`.
    const double searched = elapsed();
    double quickest = std::numeric_limits<double>::infinity();
    for (int run = 0; run < kDetourRuns; ++run) {
      const double slice = (run == 0 ? seconds : std::min(seconds, kDetourRefineTime)) - (elapsed() - searched);
      if (slice <= 0.0) break;
      auto pdef = std::make_shared<ob::ProblemDefinition>(si);
      pdef->addStartState(start);
      pdef->setGoal(goals);
      auto planner = std::make_shared<og::RRTConnect>(si);
      planner->setProblemDefinition(pdef);
      planner->setup();
      if (planner->solve(ob::timedPlannerTerminationCondition(slice)) != ob::PlannerStatus::EXACT_SOLUTION) break;
      og::PathGeometric path = *pdef->getSolutionPath()->as<og::PathGeometric>();
      og::PathSimplifier simplifier(si);
      simplifier.reduceVertices(path);
      simplifier.shortcutPath(path);
      const double duration = quickenPath(path, arm.limits());
      if (duration < quickest) {
        quickest = duration;
        out.waypoints.clear();
        for (std::size_t i = 0; i < path.getStateCount(); ++i)
          out.waypoints.emplace_back(
              Eigen::Map<const Eigen::VectorXd>(path.getState(i)->as<ob::RealVectorStateSpace::StateType>()->values,
                                                arm.numJoints()));
      }
    }
    if (!std::isfinite(quickest)) return false;
    out.goal = out.waypoints.back();
    return true;
  };
  // The nearest solution, straight or by a path found within a quarter of the budget; else, as the nearest may
  // lie beyond what the arm can pass from where it is, the nearest other one a straight move reaches, else a path
  // to any of them with the rest of the budget.
  bool found = straight(valid_goals.front()) || path_to({valid_goals.front()}, req.budget / 4 - elapsed());
  for (std::size_t i = 1; i < valid_goals.size() && !found; ++i) found = straight(valid_goals[i]);
  if (!found && !path_to(valid_goals, req.budget - elapsed()))
    return fail(NaivePlanError::NoPath, "no collision-free path to the goal found within " +
                                            std::to_string(req.budget) + " s");
  out.trajectory = timeParameterize(out.waypoints, arm.limits(), req.start_time);
  out.success = true;
  out.planning_time = elapsed();
  return out;
}

}  // namespace multi_arm_planner::core
