// Rework in space-time on OMPL 1.5 (which has no SpaceTimeStateSpace): a compound (joints, time) space whose
// motions are directed in time, a validity checker and a motion validator over the StateChecker, a goal region
// "this configuration at any time", and the paper's influential-joints sampler.
#include "multi_arm_planner/rework/rework.h"

#include <ompl/base/MotionValidator.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateSampler.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <chrono>
#include <cmath>
#include <functional>
#include <optional>
#include <stdexcept>
#include <utility>

#include "multi_arm_planner/rework/birrt_star.h"
#include "multi_arm_planner/whole_motion_validator.h"

namespace multi_arm_planner::core {
namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

// Seconds of the first planner run; each restart gets a tenth longer. Short slices win: a stalled space-time
// tree rarely recovers, and a fresh one solves about half the time within the first slice. Among parked arms
// nothing stalls a tree: once the sampling box holds the joint limits, that run goes on to the end of the budget
// (restarting it only threw away what a hard detour's search had grown).
constexpr double kFirstSlice = 0.025;
constexpr double kSliceGrowth = 1.1;
// Of the budget, what the path around the others' final rest may take (among parked arms it takes milliseconds,
// or fails at once when the start or goal is where another arm will rest), and of what is left then, what the
// search for the wait before that path may take; the rest is the space-time search's. Three quarters of a budget
// of at least kLongBudget: the e2e runs' Reworks that failed with the whole second were found, when at all, by
// this path (docs/motion.md). A quarter of a shorter one (a deadline set by another motion's end): the
// space-time search, for passing before the other arm arrives, needs tenths of a second of its own.
constexpr double kRestingPathShare = 0.75;
constexpr double kShortBudgetPathShare = 0.25;
constexpr double kLongBudget = 0.5;
constexpr double kWaitShare = 0.5;
// Radians the first planner run samples beyond the box spanned by the start and the goal, doubled with every run
// after it until the box holds the joint limits: a rework is almost always a local detour, and samples all over
// joint space mostly grow the tree where no solution goes (Table I's unidirectional medians: 13 ms over the
// limits, 4 ms in the box); the growing box keeps the search complete.
constexpr double kSamplingMargin = 0.5;

// Joints first, time last; one second weighs as much as one radian in the metric.
class SpaceTimeSpace : public ob::CompoundStateSpace {
 public:
  SpaceTimeSpace(const std::vector<JointLimits>& limits, double t_min, double t_max) : dof_(limits.size()) {
    auto joints = std::make_shared<ob::RealVectorStateSpace>(dof_);
    ob::RealVectorBounds jb(dof_);
    for (std::size_t j = 0; j < dof_; ++j) {
      jb.setLow(j, limits[j].lower);
      jb.setHigh(j, limits[j].upper);
    }
    joints->setBounds(jb);
    auto time = std::make_shared<ob::RealVectorStateSpace>(1);
    time->setBounds(t_min, t_max);
    addSubspace(joints, 1.0);
    addSubspace(time, 1.0);
    setName("SpaceTime");
    lock();
  }
  // Motions are directed (time only moves forward): planners must not reuse a check for the reverse motion.
  bool hasSymmetricInterpolate() const override { return false; }

  // Time runs as cbrt(fraction) along an edge. A rest-to-rest move is acceleration- or jerk-limited for short
  // moves: its minimum duration grows like sqrt or cbrt of the distance, so with linear time any part of a
  // feasible edge would be too fast. With cbrt time every part of a feasible edge is feasible too.
  void interpolate(const ob::State* from, const ob::State* to, double t, ob::State* state) const override {
    const double *a = joints(from), *b = joints(to);
    double* q = joints(state);
    for (std::size_t j = 0; j < dof_; ++j) q[j] = a[j] + t * (b[j] - a[j]);
    time(state) = time(from) + std::cbrt(std::clamp(t, 0.0, 1.0)) * (time(to) - time(from));
  }

  static double* joints(ob::State* s) {
    return s->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(0)->values;
  }
  static const double* joints(const ob::State* s) {
    return s->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(0)->values;
  }
  static double& time(ob::State* s) {
    return s->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(1)->values[0];
  }
  static double time(const ob::State* s) {
    return s->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(1)->values[0];
  }

 private:
  std::size_t dof_;
};

struct Problem {
  const StateChecker& checker;
  int arm;
  std::vector<JointLimits> limits;
  Eigen::VectorXd from, to;
  // The space's time is seconds after t_from: absolute times (ROS time, ~1.8e9 s) would leave durations only
  // ~2e-7 s of precision, enough to push a move at its minimum duration past a velocity limit.
  double t_from, horizon;

  double earliestArrival(const double* q) const {
    Eigen::VectorXd dq = Eigen::Map<const Eigen::VectorXd>(q, from.size()) - from;
    return minimumDuration(dq.data(), limits);
  }
  // Between the earliest arrival and the horizon, denser early: most solutions wait little.
  double sampleTime(const double* q, ompl::RNG& rng) const {
    const double lo = std::min(earliestArrival(q), horizon), u = rng.uniform01();
    return lo + (horizon - lo) * u * u;
  }
};

class SpaceTimeValidity : public ob::StateValidityChecker {
 public:
  SpaceTimeValidity(const ob::SpaceInformationPtr& si, const Problem& p) : ob::StateValidityChecker(si), p_(p) {}
  bool isValid(const ob::State* s) const override {
    const double t = SpaceTimeSpace::time(s);
    return t >= 0.0 && t <= p_.horizon && p_.checker.isValid(p_.arm, SpaceTimeSpace::joints(s), p_.t_from + t);
  }

 private:
  const Problem& p_;
};

// An edge is feasible when it moves forward in time, slowly enough for a rest-to-rest move within the velocity
// and acceleration limits, and that move is certified free against the other arms at the times it happens.
class SpaceTimeMotion : public WholeMotionValidator {
 public:
  SpaceTimeMotion(const ob::SpaceInformationPtr& si, const Problem& p) : WholeMotionValidator(si), p_(p) {}

  bool feasible(const ob::State* a, const ob::State* b) const {
    const double ta = SpaceTimeSpace::time(a), tb = SpaceTimeSpace::time(b);
    if (!(tb > ta)) return false;
    const double *qa = SpaceTimeSpace::joints(a), *qb = SpaceTimeSpace::joints(b);
    dq_.resize(p_.limits.size());
    for (std::size_t j = 0; j < dq_.size(); ++j) dq_[j] = qb[j] - qa[j];
    return tb - ta >= minimumDuration(dq_.data(), p_.limits);
  }

  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    if (!feasible(a, b)) {
      ++invalid_;
      return false;
    }
    const bool ok = p_.checker.isEdgeValid(p_.arm, SpaceTimeSpace::joints(a), p_.t_from + SpaceTimeSpace::time(a),
                                           SpaceTimeSpace::joints(b), p_.t_from + SpaceTimeSpace::time(b));
    ++(ok ? valid_ : invalid_);
    return ok;
  }


 private:
  const Problem& p_;
  mutable std::vector<double> dq_;
};

// "This configuration, at any time from the earliest arrival on."
class ConfigurationGoal : public ob::GoalSampleableRegion {
 public:
  ConfigurationGoal(const ob::SpaceInformationPtr& si, const Problem& p) : ob::GoalSampleableRegion(si), p_(p) {
    setThreshold(1e-9);
  }
  double distanceGoal(const ob::State* s) const override {
    const double* q = SpaceTimeSpace::joints(s);
    double d = 0.0;
    for (int j = 0; j < p_.to.size(); ++j) d += (q[j] - p_.to[j]) * (q[j] - p_.to[j]);
    return std::sqrt(d);
  }
  void sampleGoal(ob::State* s) const override {
    double* q = SpaceTimeSpace::joints(s);
    for (int j = 0; j < p_.to.size(); ++j) q[j] = p_.to[j];
    SpaceTimeSpace::time(s) = p_.sampleTime(p_.to.data(), rng_);
  }
  unsigned int maxSampleCount() const override { return std::numeric_limits<unsigned int>::max(); }

 private:
  const Problem& p_;
  mutable ompl::RNG rng_;
};

// Configurations uniform within the limits and within `margin` of the box the start and the goal span; with the
// paper's sampler only the influential joints are drawn so, the others are the goal's.
struct ConfigurationSampling {
  std::vector<JointLimits> limits;
  Eigen::VectorXd from, to;
  int influential;
  double margin;

  void uniform(double* q, ompl::RNG& rng) const {
    for (std::size_t j = 0; j < limits.size(); ++j) {
      if (static_cast<int>(j) >= influential) {
        q[j] = to[j];
        continue;
      }
      q[j] = rng.uniformReal(std::max(limits[j].lower, std::min(from[j], to[j]) - margin),
                             std::min(limits[j].upper, std::max(from[j], to[j]) + margin));
    }
  }
  void near(double* q, const double* c, double distance, ompl::RNG& rng) const {
    for (std::size_t j = 0; j < limits.size(); ++j)
      q[j] = std::clamp(rng.uniformReal(c[j] - distance, c[j] + distance), limits[j].lower, limits[j].upper);
  }
};

// The request's sampler for `arm`, at the margin of the planner run: how many joints it draws (from the first on);
// the others are the goal's.
ConfigurationSampling samplingFor(const ReworkRequest& req, const ArmModel& arm, double margin) {
  const int drawn = req.sampler == ReworkSampler::Uniform ? static_cast<int>(arm.numJoints()) : req.influential_joints;
  return {arm.limits(), req.from, req.to, drawn, margin};
}

// Joint space alone, among parked arms.
class JointSampler : public ob::StateSampler {
 public:
  JointSampler(const ob::StateSpace* space, ConfigurationSampling configurations)
      : ob::StateSampler(space), configurations_(std::move(configurations)) {}
  void sampleUniform(ob::State* s) override { configurations_.uniform(values(s), rng_); }
  void sampleUniformNear(ob::State* s, const ob::State* near, double distance) override {
    configurations_.near(values(s), near->as<ob::RealVectorStateSpace::StateType>()->values, distance, rng_);
  }
  void sampleGaussian(ob::State* s, const ob::State* mean, double stddev) override {
    sampleUniformNear(s, mean, stddev);
  }

 private:
  static double* values(ob::State* s) { return s->as<ob::RealVectorStateSpace::StateType>()->values; }
  ConfigurationSampling configurations_;
};

// The configuration as ConfigurationSampling draws it; the time uniform between the earliest moment the arm could
// be there and the horizon, so no sample lies where it cannot be reached in time.
class SpaceTimeSampler : public ob::StateSampler {
 public:
  SpaceTimeSampler(const ob::StateSpace* space, const Problem& p, ConfigurationSampling configurations)
      : ob::StateSampler(space), p_(p), configurations_(std::move(configurations)) {}

  void sampleUniform(ob::State* s) override {
    double* q = SpaceTimeSpace::joints(s);
    configurations_.uniform(q, rng_);
    SpaceTimeSpace::time(s) = p_.sampleTime(q, rng_);
  }
  void sampleUniformNear(ob::State* s, const ob::State* near, double distance) override {
    configurations_.near(SpaceTimeSpace::joints(s), SpaceTimeSpace::joints(near), distance, rng_);
    SpaceTimeSpace::time(s) = std::clamp(rng_.uniformReal(SpaceTimeSpace::time(near) - distance,
                                                          SpaceTimeSpace::time(near) + distance),
                                         0.0, p_.horizon);
  }
  void sampleGaussian(ob::State* s, const ob::State* mean, double stddev) override {
    sampleUniformNear(s, mean, stddev);
  }

 private:
  const Problem& p_;
  ConfigurationSampling configurations_;
};

// A straight joint-space move among parked arms: its timing does not matter, any duration certifies it.
class ParkedWorldMotion : public WholeMotionValidator {
 public:
  ParkedWorldMotion(const ob::SpaceInformationPtr& si, const StateChecker& checker, int arm, double t)
      : WholeMotionValidator(si), checker_(checker), arm_(arm), t_(t) {}
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    return checker_.isEdgeValid(arm_, a->as<ob::RealVectorStateSpace::StateType>()->values, t_,
                                b->as<ob::RealVectorStateSpace::StateType>()->values, t_ + 1.0);
  }

 private:
  const StateChecker& checker_;
  int arm_;
  double t_;
};

ob::PlannerPtr makePlanner(ReworkPlanner kind, const ob::SpaceInformationPtr& si) {
  switch (kind) {
    case ReworkPlanner::Rrt:
      return std::make_shared<og::RRT>(si);
    case ReworkPlanner::RrtStar:
      return std::make_shared<og::RRTstar>(si);
    case ReworkPlanner::BiRrt:
      return std::make_shared<og::RRTConnect>(si);
    case ReworkPlanner::BiRrtStar:
      return std::make_shared<BiRRTstar>(si);
  }
  throw std::invalid_argument("unknown planner");
}

// Planned times include the random waiting of the time samples. Pull each waypoint to the earliest arrival its
// edges allow when both stay valid: arrivals come much sooner.
void compressTime(og::PathGeometric& path, const ob::SpaceInformation& si, const std::vector<JointLimits>& limits) {
  for (std::size_t i = 1; i < path.getStateCount(); ++i) {
    ob::State* prev = path.getState(i - 1);
    ob::State* cur = path.getState(i);
    ob::State* next = i + 1 < path.getStateCount() ? path.getState(i + 1) : nullptr;
    const double planned = SpaceTimeSpace::time(cur);
    const double* a = SpaceTimeSpace::joints(prev);
    const double* b = SpaceTimeSpace::joints(cur);
    std::vector<double> dq(si.getStateSpace()->as<SpaceTimeSpace>()->getSubspace(0)->getDimension());
    for (std::size_t j = 0; j < dq.size(); ++j) dq[j] = b[j] - a[j];
    const double earliest = SpaceTimeSpace::time(prev) + std::max(minimumDuration(dq.data(), limits), 1e-6);
    if (!(earliest < planned)) continue;
    SpaceTimeSpace::time(cur) = earliest;
    if (!si.checkMotion(prev, cur) || (next && !si.checkMotion(cur, next))) SpaceTimeSpace::time(cur) = planned;
  }
}

Trajectory toTrajectory(const og::PathGeometric& path, double t_from) {
  const std::size_t dof = path.getSpaceInformation()->getStateSpace()->as<SpaceTimeSpace>()->getSubspace(0)->getDimension();
  Trajectory traj(dof, t_from);
  traj.addPoint(0.0, SpaceTimeSpace::joints(path.getState(0)));
  for (std::size_t i = 1; i < path.getStateCount(); ++i) {
    const double t = SpaceTimeSpace::time(path.getState(i));  // seconds after t_from
    appendRestToRest(traj, SpaceTimeSpace::joints(path.getState(i - 1)), SpaceTimeSpace::joints(path.getState(i)),
                     t - traj.duration());
  }
  return traj;
}

// When no other arm moves any more, time does not matter: the same planner searches joint space alone, against
// the parked arms, and the path is time-parameterised afterwards (every motion still certified).
template <typename Solve>
ReworkResult reworkAmongParkedArms(const StateChecker& checker, const ReworkRequest& req, const double& margin,
                                   Solve& solve) {
  const ArmModel& arm = checker.model().arms()[req.arm];
  const std::size_t dof = arm.numJoints();
  auto space = std::make_shared<ob::RealVectorStateSpace>(dof);
  ob::RealVectorBounds bounds(dof);
  for (std::size_t j = 0; j < dof; ++j) {
    bounds.setLow(j, arm.limits()[j].lower);
    bounds.setHigh(j, arm.limits()[j].upper);
  }
  space->setBounds(bounds);
  space->setStateSamplerAllocator([&req, &arm, &margin](const ob::StateSpace* s) {
    return std::make_shared<JointSampler>(s, samplingFor(req, arm, margin));
  });
  auto si = std::make_shared<ob::SpaceInformation>(space);
  const double t = req.t_from;
  si->setStateValidityChecker([&checker, &req, t](const ob::State* s) {
    return checker.isValid(req.arm, s->as<ob::RealVectorStateSpace::StateType>()->values, t);
  });
  si->setMotionValidator(std::make_shared<ParkedWorldMotion>(si, checker, req.arm, t));
  si->setup();
  ob::ScopedState<> start(space), goal(space);
  for (std::size_t j = 0; j < dof; ++j) {
    start[j] = req.from[j];
    goal[j] = req.to[j];
  }
  return solve(
      si,
      [&] {
        auto pdef = std::make_shared<ob::ProblemDefinition>(si);
        pdef->setStartAndGoalStates(start, goal);
        return pdef;
      },
      0.0,
      [&](og::PathGeometric& path) {
        if (req.simplify) {  // straight joint-space segments: shortcuts that split them are safe here
          og::PathSimplifier simplifier(si);
          simplifier.reduceVertices(path);
          simplifier.shortcutPath(path);
        }
        std::vector<Eigen::VectorXd> waypoints;
        for (std::size_t i = 0; i < path.getStateCount(); ++i)
          waypoints.emplace_back(
              Eigen::Map<const Eigen::VectorXd>(path.getState(i)->as<ob::RealVectorStateSpace::StateType>()->values, dof));
        return timeParameterize(waypoints, arm.limits(), req.t_from);
      },
      true);
}

}  // namespace

ReworkPlanner parseReworkPlanner(const std::string& name) {
  if (name == "rrt") return ReworkPlanner::Rrt;
  if (name == "rrt_star") return ReworkPlanner::RrtStar;
  if (name == "birrt") return ReworkPlanner::BiRrt;
  if (name == "birrt_star") return ReworkPlanner::BiRrtStar;
  throw std::invalid_argument("unknown planner '" + name + "' (expected rrt, rrt_star, birrt or birrt_star)");
}

const char* reworkPlannerName(ReworkPlanner planner) {
  switch (planner) {
    case ReworkPlanner::Rrt:
      return "rrt";
    case ReworkPlanner::RrtStar:
      return "rrt_star";
    case ReworkPlanner::BiRrt:
      return "birrt";
    case ReworkPlanner::BiRrtStar:
      return "birrt_star";
  }
  return "?";
}

const char* reworkSearchName(ReworkSearch search) {
  switch (search) {
    case ReworkSearch::None:
      return "none";
    case ReworkSearch::AmongParkedArms:
      return "among_parked_arms";
    case ReworkSearch::PathThenTiming:
      return "path_then_timing";
    case ReworkSearch::SpaceTime:
      return "space_time";
  }
  return "?";
}

ReworkSampler parseReworkSampler(const std::string& name) {
  if (name == "uniform") return ReworkSampler::Uniform;
  if (name == "influential") return ReworkSampler::InfluentialJoints;
  throw std::invalid_argument("unknown sampler '" + name + "' (expected uniform or influential)");
}

ReworkResult rework(const StateChecker& checker, const ReworkRequest& req) {
  const auto wall_start = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count(); };
  ReworkResult result;
  const CellModel& model = checker.model();
  if (req.arm < 0 || req.arm >= static_cast<int>(model.arms().size()))
    throw std::invalid_argument("rework: arm index out of range");
  const ArmModel& arm = model.arms()[req.arm];
  const std::size_t dof = arm.numJoints();
  if (static_cast<std::size_t>(req.from.size()) != dof || static_cast<std::size_t>(req.to.size()) != dof)
    throw std::invalid_argument("rework: from and to need " + std::to_string(dof) + " joint values");
  if (!req.from.allFinite() || !req.to.allFinite() || !std::isfinite(req.t_from))
    throw std::invalid_argument("rework: from, to and t_from must be finite");
  if (!std::isfinite(req.budget) || req.budget <= 0.0) throw std::invalid_argument("rework: budget must be > 0");
  if (!std::isfinite(req.horizon) || req.horizon < 0.0) throw std::invalid_argument("rework: horizon must be >= 0");
  if (!std::isfinite(req.refine) || req.refine < 0.0) throw std::invalid_argument("rework: refine must be >= 0");
  if (req.influential_joints < 1 || req.influential_joints > static_cast<int>(dof))
    throw std::invalid_argument("rework: influential_joints must be between 1 and " + std::to_string(dof));

  auto fail = [&](const std::string& why) {
    result.success = false;
    result.reason = why;
    result.planning_time = result.solution_time = elapsed();
    return result;
  };
  if (!arm.withinLimits(req.from.data())) return fail("start configuration is outside the joint limits");
  if (!arm.withinLimits(req.to.data())) return fail("goal configuration is outside the joint limits");
  if (!checker.isValid(req.arm, req.from.data(), req.t_from)) return fail("start configuration is in collision at t_from");

  // Long enough to wait for every committed motion to finish and then detour around what is left: a detour of
  // two or three rest-to-rest moves takes two to three times the direct one.
  const Eigen::VectorXd dq = req.to - req.from;
  const double t_move = minimumDuration(dq.data(), arm.limits());
  const double others_left = std::max(0.0, checker.latestEndTime() - req.t_from);
  const double horizon = req.horizon > 0.0 ? req.horizon : others_left + 3.0 * t_move + 3.0;
  if (horizon < t_move) return fail("horizon is shorter than the fastest move to the goal");
  Problem problem{checker, req.arm, arm.limits(), req.from, req.to, req.t_from, horizon};

  // RRT* warns that it wants symmetric motions; ours are directed on purpose and it checks both ways.
  ompl::msg::setLogLevel(ompl::msg::LOG_ERROR);
  // One planner run after another, each in a slowly growing time slice: a space-time tree that grew late in time
  // cannot reach earlier samples and stalls, while a fresh tree usually solves the problem in milliseconds. Each
  // solution is turned into the trajectory that will be executed and re-checked whole, in time, before it counts.
  // The sampling margin of the planner run under way; the samplers are allocated when it starts.
  double margin = kSamplingMargin;
  // A box this much wider than the start and the goal holds the joint limits.
  double whole_box = 0.0;
  for (const JointLimits& l : arm.limits()) whole_box = std::max(whole_box, l.upper - l.lower);
  auto solve = [&](const ob::SpaceInformationPtr& si, const std::function<ob::ProblemDefinitionPtr()>& problem_def,
                   double range, const std::function<Trajectory(og::PathGeometric&)>& to_trajectory,
                   bool parked_world) {
    // After the first solution, runs go on until `refine_until`, and the trajectory that arrives first is kept.
    std::optional<Trajectory> best;
    double refine_until = std::numeric_limits<double>::infinity();
    auto left = [&] { return std::min(req.budget, refine_until) - elapsed(); };
    for (int run = 0; left() > 0.0 && !(req.stop && req.stop->load());) {
      ++result.attempts;
      if (!best) margin = std::ldexp(kSamplingMargin, std::min(run++, 8));  // refining runs sample where it was found
      ob::ProblemDefinitionPtr pdef = problem_def();
      // RRT* is anytime; any solution satisfies this objective, so it returns its first (rewired) one.
      auto objective = std::make_shared<ob::PathLengthOptimizationObjective>(si);
      objective->setCostThreshold(ob::Cost(std::numeric_limits<double>::infinity()));
      pdef->setOptimizationObjective(objective);
      ob::PlannerPtr planner = makePlanner(req.planner, si);
      if (range > 0.0) planner->params().setParam("range", std::to_string(range));
      // The unidirectional planners head for the goal more often than OMPL's twentieth of the time: the goal
      // region is one configuration, and most cells leave a direct approach open. RRT* twice as often as RRT: it
      // checks several neighbours of each new state, so a step that explores costs it more (Table I's static
      // medians: RRT* 5.5 ms at a fifth, 4.7 ms at two fifths; RRT 4.5 ms either way).
      if (planner->params().hasParam("goal_bias"))
        planner->params().setParam("goal_bias", req.planner == ReworkPlanner::RrtStar ? "0.4" : "0.2");
      planner->setProblemDefinition(pdef);
      planner->setup();
      const double slice = parked_world && margin >= whole_box
                               ? left()
                               : std::min(left(), kFirstSlice * std::pow(kSliceGrowth, result.attempts - 1));
      const std::atomic<bool>* stop = req.stop;
      const ob::PlannerStatus status = planner->solve(ob::plannerOrTerminationCondition(
          ob::timedPlannerTerminationCondition(slice),
          ob::PlannerTerminationCondition([stop] { return stop && stop->load(); })));
      if (status == ob::PlannerStatus::TIMEOUT || status == ob::PlannerStatus::APPROXIMATE_SOLUTION) continue;
      if (status != ob::PlannerStatus::EXACT_SOLUTION) {
        if (best) break;
        return fail(std::string("planner: ") + status.asString());
      }
      og::PathGeometric path = *pdef->getSolutionPath()->as<og::PathGeometric>();
      Trajectory traj = to_trajectory(path);
      if (!checker.isTrajectoryValid(req.arm, traj) || !traj.checkLimits(arm.limits(), 1e-6).empty()) continue;
      if (!best) {
        result.solution_time = elapsed();
        refine_until = result.solution_time + req.refine;
      }
      if (!best || traj.endTime() < best->endTime()) best = std::move(traj);
    }
    if (best) {
      result.success = true;
      result.trajectory = std::move(*best);
      result.planning_time = elapsed();
      return result;
    }
    return fail("no collision-free timed path found within the " + std::to_string(req.budget) + " s budget (" +
                std::to_string(result.attempts) + " planner runs, horizon " + std::to_string(horizon) + " s)");
  };

  if (checker.latestEndTime() <= req.t_from) {
    ReworkResult parked = reworkAmongParkedArms(checker, req, margin, solve);
    if (parked.success) parked.search = ReworkSearch::AmongParkedArms;
    return parked;
  }

  // Path first, timing second (path-velocity decomposition): a path around where the others will rest, planned
  // among them parked there, then followed at full speed after the shortest certified wait where it starts. Most
  // often the other arm only has to pass, and this takes milliseconds; the space-time search is for the rest.
  {
    StateChecker resting(checker);
    for (int a = 0; a < static_cast<int>(model.arms().size()); ++a)
      if (const Trajectory* motion = checker.trajectory(a); motion && a != req.arm)
        resting.setParked(a, motion->position(motion->size() - 1));
    ReworkRequest path_request = req;
    path_request.budget = (req.budget >= kLongBudget ? kRestingPathShare : kShortBudgetPathShare) * req.budget;
    path_request.horizon = 0.0;
    const ReworkResult path = rework(resting, path_request);
    result.attempts += path.attempts;
    if (path.success && elapsed() < req.budget) {
      // After the others' last motion, and the time margin, the world is the one the path was planned in.
      const double settle = checker.latestEndTime() + checker.scene().timeMargin() - req.t_from;
      std::optional<Trajectory> waited =
          checker.waitThenGo(req.arm, path.trajectory, settle, kWaitShare * (req.budget - elapsed()));
      if (waited && waited->duration() <= horizon) {
        result.success = true;
        result.trajectory = std::move(*waited);
        result.search = ReworkSearch::PathThenTiming;
        result.planning_time = elapsed();
        result.solution_time = result.planning_time - (path.planning_time - path.solution_time);
        return result;
      }
    }
  }

  auto space = std::make_shared<SpaceTimeSpace>(arm.limits(), 0.0, problem.horizon);
  space->setStateSamplerAllocator([&problem, &req, &arm, &margin](const ob::StateSpace* s) {
    return std::make_shared<SpaceTimeSampler>(s, problem, samplingFor(req, arm, margin));
  });
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(std::make_shared<SpaceTimeValidity>(si, problem));
  si->setMotionValidator(std::make_shared<SpaceTimeMotion>(si, problem));
  si->setup();
  ob::ScopedState<> start(space);
  for (std::size_t j = 0; j < dof; ++j) SpaceTimeSpace::joints(start.get())[j] = req.from[j];
  SpaceTimeSpace::time(start.get()) = 0.0;
  ReworkResult spacetime = solve(
      si,
      [&] {
        auto pdef = std::make_shared<ob::ProblemDefinition>(si);
        pdef->addStartState(start);
        pdef->setGoal(std::make_shared<ConfigurationGoal>(si, problem));
        return pdef;
      },
      // Extend all the way to each sample: a partial step toward a reachable sample is often not reachable itself.
      space->getMaximumExtent(),
      [&](og::PathGeometric& path) {
        if (req.simplify && elapsed() < req.budget) {
          // Only whole-vertex shortcuts: OMPL's shortcutPath splits edges and leaves the remainders unchecked,
          // and the remainder of a rest-to-rest edge is not feasible in its share of the time.
          og::PathSimplifier simplifier(si);
          simplifier.reduceVertices(path, 5, 3);  // a few tries: each is a full motion check
          if (elapsed() < req.budget) compressTime(path, *si, problem.limits);
        }
        Trajectory timed = toTrajectory(path, req.t_from);
        // The same path re-timed without waiting, each edge the time-optimal SCurve: taken when it arrives sooner
        // and is still certified against the others.
        std::vector<Eigen::VectorXd> waypoints;
        for (std::size_t i = 0; i < path.getStateCount(); ++i)
          waypoints.emplace_back(Eigen::Map<const Eigen::VectorXd>(SpaceTimeSpace::joints(path.getState(i)), dof));
        Trajectory fast = timeParameterize(waypoints, problem.limits, req.t_from);
        if (fast.duration() < timed.duration() && checker.isTrajectoryValid(req.arm, fast)) return fast;
        return timed;
      },
      false);
  if (spacetime.success) spacetime.search = ReworkSearch::SpaceTime;
  return spacetime;
}

Trajectory spliceRework(const Trajectory& naive, std::size_t from_index, std::size_t to_index, const Trajectory& segment) {
  if (from_index >= to_index || to_index >= naive.size()) throw std::invalid_argument("splice: bad indices");
  auto at_rest = [&](std::size_t i) {
    for (std::size_t j = 0; j < naive.dof(); ++j)
      if (naive.velocity(i)[j] != 0.0 || naive.acceleration(i)[j] != 0.0) return false;
    return true;
  };
  if (!at_rest(from_index) || !at_rest(to_index)) throw std::invalid_argument("splice: ends must be rest points");
  if (segment.empty() || std::abs(segment.startTime() + segment.timeFromStart(0) - naive.time(from_index)) > 1e-9)
    throw std::invalid_argument("splice: the segment must start where and when the naive trajectory is at from");
  for (std::size_t j = 0; j < naive.dof(); ++j)
    if (std::abs(segment.position(segment.size() - 1)[j] - naive.position(to_index)[j]) > 1e-9)
      throw std::invalid_argument("splice: the segment must end at the naive trajectory's point to_index");
  Trajectory out(naive.dof(), naive.startTime());
  for (std::size_t i = 0; i <= from_index; ++i)
    out.addPoint(naive.timeFromStart(i), naive.position(i), naive.velocity(i), naive.acceleration(i));
  out.append(segment);
  const double delta = segment.endTime() - naive.time(to_index);
  for (std::size_t i = to_index + 1; i < naive.size(); ++i)
    out.addPoint(naive.timeFromStart(i) + delta, naive.position(i), naive.velocity(i), naive.acceleration(i));
  return out;
}

}  // namespace multi_arm_planner::core
