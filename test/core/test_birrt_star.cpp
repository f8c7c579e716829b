// BiRRTstar in a space-time world: (x, y) in [0,1]^2 plus absolute time in [0, 10]. The motion validator is directed
// (time must increase, speed is limited), so every check here also catches a planner that assumes symmetry.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include <ompl/base/MotionValidator.h>
#include <ompl/base/PlannerData.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/StateValidityChecker.h>
#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include "multi_arm_planner/rework/birrt_star.h"
#include "test_helpers.h"  // OMPL seeded: every solve below plans the same way each run

namespace multi_arm_planner::core {
namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

constexpr double kTimeMax = 10.0;
constexpr double kMaxSpeed = 0.5;     // position units per time unit
constexpr double kCheckStep = 0.005;  // space-time distance between checked samples along a motion
constexpr double kGoalX = 0.9, kGoalY = 0.9;

double x(const ob::State* s) { return s->as<ob::RealVectorStateSpace::StateType>()->values[0]; }
double y(const ob::State* s) { return s->as<ob::RealVectorStateSpace::StateType>()->values[1]; }
double t(const ob::State* s) { return s->as<ob::RealVectorStateSpace::StateType>()->values[2]; }

/// Counts live states, so a test can tell that the planner gives back every state it allocated.
class CountingSpace : public ob::RealVectorStateSpace {
 public:
  CountingSpace() : ob::RealVectorStateSpace(3) {
    ob::RealVectorBounds bounds(3);
    bounds.setLow(0.0);
    bounds.setHigh(1.0);
    bounds.setHigh(2, kTimeMax);
    setBounds(bounds);
  }
  ob::State* allocState() const override {
    ++live_;
    return ob::RealVectorStateSpace::allocState();
  }
  void freeState(ob::State* state) const override {
    --live_;
    ob::RealVectorStateSpace::freeState(state);
  }
  long live() const { return live_; }

 private:
  mutable std::atomic<long> live_{0};
};

struct Wall {  // permanent axis-aligned box
  double x0, y0, x1, y1;
};

struct Disc {  // centre (cx + vx t, cy + vy t), present while t < until
  double cx, cy, vx, vy, radius, until = std::numeric_limits<double>::infinity();
};

struct World {
  std::vector<Wall> walls;
  std::vector<Disc> discs;
  bool free(double px, double py, double pt) const {
    for (const Wall& w : walls)
      if (px >= w.x0 && px <= w.x1 && py >= w.y0 && py <= w.y1) return false;
    for (const Disc& d : discs)
      if (pt < d.until && std::hypot(px - d.cx - d.vx * pt, py - d.cy - d.vy * pt) < d.radius) return false;
    return true;
  }
};

class WorldChecker : public ob::StateValidityChecker {
 public:
  WorldChecker(const ob::SpaceInformationPtr& si, World world)
      : ob::StateValidityChecker(si), world_(std::move(world)) {}
  bool isValid(const ob::State* s) const override { return si_->satisfiesBounds(s) && world_.free(x(s), y(s), t(s)); }

 private:
  World world_;
};

/// Valid only forward in time, under the speed limit, and through free states (samples kCheckStep apart).
class TimedMotionValidator : public ob::MotionValidator {
 public:
  explicit TimedMotionValidator(ob::SpaceInformation* si) : ob::MotionValidator(si) {}
  bool checkMotion(const ob::State* a, const ob::State* b) const override {
    std::pair<ob::State*, double> unused{nullptr, 0.0};
    return checkMotion(a, b, unused);
  }
  bool checkMotion(const ob::State* a, const ob::State* b, std::pair<ob::State*, double>& last_valid) const override {
    const double dt = t(b) - t(a);
    const bool dynamically_feasible = dt > 0.0 && std::hypot(x(b) - x(a), y(b) - y(a)) <= kMaxSpeed * dt;
    const int steps = std::max(1, static_cast<int>(std::ceil(si_->distance(a, b) / kCheckStep)));
    ob::State* s = si_->allocState();
    int first_invalid = dynamically_feasible ? steps + 1 : 0;
    for (int i = 0; i <= steps && first_invalid > steps; ++i) {
      si_->getStateSpace()->interpolate(a, b, static_cast<double>(i) / steps, s);
      if (!si_->isValid(s)) first_invalid = i;
    }
    si_->freeState(s);
    const bool ok = first_invalid > steps;
    if (!ok) {
      last_valid.second = first_invalid == 0 ? 0.0 : static_cast<double>(first_invalid - 1) / steps;
      if (last_valid.first != nullptr) si_->getStateSpace()->interpolate(a, b, last_valid.second, last_valid.first);
    }
    (ok ? valid_ : invalid_)++;
    return ok;
  }
};

/// Position (kGoalX, kGoalY) at any time.
class TimedGoal : public ob::GoalSampleableRegion {
 public:
  explicit TimedGoal(const ob::SpaceInformationPtr& si) : ob::GoalSampleableRegion(si) { setThreshold(1e-6); }
  double distanceGoal(const ob::State* s) const override { return std::hypot(x(s) - kGoalX, y(s) - kGoalY); }
  void sampleGoal(ob::State* s) const override {
    auto* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
    v[0] = kGoalX;
    v[1] = kGoalY;
    v[2] = rng_.uniformReal(0.0, kTimeMax);
  }
  unsigned int maxSampleCount() const override { return std::numeric_limits<unsigned int>::max(); }

 private:
  mutable ompl::RNG rng_;
};

/// Same region, but not sampleable: a goal type BiRRTstar must refuse.
class UnsampleableGoal : public ob::GoalRegion {
 public:
  explicit UnsampleableGoal(const ob::SpaceInformationPtr& si) : ob::GoalRegion(si) { setThreshold(1e-6); }
  double distanceGoal(const ob::State* s) const override { return std::hypot(x(s) - kGoalX, y(s) - kGoalY); }
};

/// Path length that counts its calls, to show the problem's own objective is the one used.
class CountingObjective : public ob::PathLengthOptimizationObjective {
 public:
  using ob::PathLengthOptimizationObjective::PathLengthOptimizationObjective;
  ob::Cost motionCost(const ob::State* a, const ob::State* b) const override {
    ++calls;
    return ob::PathLengthOptimizationObjective::motionCost(a, b);
  }
  mutable long calls = 0;
};

struct Problem {
  std::shared_ptr<CountingSpace> space;
  ob::SpaceInformationPtr si;
  ob::ProblemDefinitionPtr pdef;
};

Problem makeProblem(const World& world, double start_x = 0.1, double start_y = 0.1) {
  Problem p;
  p.space = std::make_shared<CountingSpace>();
  p.si = std::make_shared<ob::SpaceInformation>(p.space);
  p.si->setStateValidityChecker(std::make_shared<WorldChecker>(p.si, world));
  p.si->setMotionValidator(std::make_shared<TimedMotionValidator>(p.si.get()));
  p.si->setup();
  p.pdef = std::make_shared<ob::ProblemDefinition>(p.si);
  ob::ScopedState<> start(p.si);
  start[0] = start_x;
  start[1] = start_y;
  start[2] = 0.0;
  p.pdef->addStartState(start);
  p.pdef->setGoal(std::make_shared<TimedGoal>(p.si));
  return p;
}

// A disc travelling down the diagonal from beyond the goal towards the start: every straight start-goal motion
// meets it head on.
World headOnDisc() { return World{{}, {Disc{1.1, 1.1, -0.1, -0.1, 0.2}}}; }

// A wall across y = 0.5 whose only gap, x in [0.4, 0.6], lies inside a disc that vanishes at t = 5.
World corridorBlockedUntilFive() {
  return World{{Wall{0.0, 0.45, 0.4, 0.55}, Wall{0.6, 0.45, 1.0, 0.55}}, {Disc{0.5, 0.5, 0.0, 0.0, 0.2, 5.0}}};
}

// The goal position inside a closed square ring.
World goalEnclosed() {
  return World{{Wall{0.8, 0.8, 1.0, 0.85}, Wall{0.8, 0.95, 1.0, 1.0}, Wall{0.8, 0.8, 0.85, 1.0},
                Wall{0.95, 0.8, 1.0, 1.0}},
               {}};
}

void expectExecutablePath(const Problem& p, const og::PathGeometric& path) {
  ASSERT_GE(path.getStateCount(), 2u);
  EXPECT_TRUE(p.si->equalStates(path.getState(0), p.pdef->getStartState(0)));
  EXPECT_TRUE(p.pdef->getGoal()->isSatisfied(path.getState(path.getStateCount() - 1)));
  for (std::size_t i = 0; i + 1 < path.getStateCount(); ++i) {
    EXPECT_GT(t(path.getState(i + 1)), t(path.getState(i))) << "edge " << i;
    EXPECT_TRUE(p.si->checkMotion(path.getState(i), path.getState(i + 1))) << "edge " << i;
  }
}

class BiRRTstarTest : public ::testing::Test {
 protected:
  // Invalid goal samples (inside the moving disc) make OMPL warn once per sample.
  void SetUp() override { ompl::msg::setLogLevel(ompl::msg::LOG_ERROR); }
};

TEST_F(BiRRTstarTest, AvoidsAHeadOnMovingDisc) {
  Problem p = makeProblem(headOnDisc());
  for (double arrival : {2.5, 4.0, 6.0, 8.0, 10.0}) {  // earlier arrivals break the speed limit
    ob::ScopedState<> start(p.si), goal(p.si);
    start = std::vector<double>{0.1, 0.1, 0.0};
    goal = std::vector<double>{kGoalX, kGoalY, arrival};
    ASSERT_FALSE(p.si->checkMotion(start.get(), goal.get())) << "straight line arriving at " << arrival;
  }
  for (int run = 0; run < 20; ++run) {  // twenty different (seeded) random sequences, every one must solve
    Problem q = makeProblem(headOnDisc());
    BiRRTstar planner(q.si);
    planner.setProblemDefinition(q.pdef);
    ASSERT_EQ(planner.solve(1.0), ob::PlannerStatus::EXACT_SOLUTION) << "run " << run;
    ASSERT_TRUE(q.pdef->hasExactSolution());
    expectExecutablePath(q, *q.pdef->getSolutionPath()->as<og::PathGeometric>());
  }
}

TEST_F(BiRRTstarTest, WaitsForTheCorridorToOpen) {
  Problem p = makeProblem(corridorBlockedUntilFive());
  ob::ScopedState<> probe(p.si);
  probe = std::vector<double>{0.5, 0.5, 4.9};
  ASSERT_FALSE(p.si->isValid(probe.get()));
  probe[2] = 5.1;
  ASSERT_TRUE(p.si->isValid(probe.get()));

  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  ASSERT_EQ(planner.solve(5.0), ob::PlannerStatus::EXACT_SOLUTION);
  const auto& path = *p.pdef->getSolutionPath()->as<og::PathGeometric>();
  expectExecutablePath(p, path);
  int crossings = 0;
  for (std::size_t i = 0; i + 1 < path.getStateCount(); ++i) {
    const ob::State* a = path.getState(i);
    const ob::State* b = path.getState(i + 1);
    if ((y(a) - 0.5) * (y(b) - 0.5) > 0.0 || y(a) == y(b)) continue;
    const double crossing_time = t(a) + (t(b) - t(a)) * (0.5 - y(a)) / (y(b) - y(a));
    EXPECT_GT(crossing_time, 5.0);
    ++crossings;
  }
  EXPECT_GE(crossings, 1);
}

TEST_F(BiRRTstarTest, ImpossibleProblemTimesOut) {
  Problem p = makeProblem(goalEnclosed());
  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  const auto begin = std::chrono::steady_clock::now();
  const ob::PlannerStatus status = planner.solve(0.2);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  EXPECT_EQ(status, ob::PlannerStatus::TIMEOUT);
  EXPECT_FALSE(p.pdef->hasExactSolution());
  EXPECT_LT(elapsed, 0.5);
}

TEST_F(BiRRTstarTest, ClearThenSolveAgainReleasesEveryState) {
  Problem p = makeProblem(headOnDisc());
  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  const long baseline = p.space->live();  // the problem definition's start state
  for (int round = 0; round < 5; ++round) {
    ASSERT_EQ(planner.solve(2.0), ob::PlannerStatus::EXACT_SOLUTION) << "round " << round;
    expectExecutablePath(p, *p.pdef->getSolutionPath()->as<og::PathGeometric>());
    EXPECT_GT(p.space->live(), baseline);
    planner.clear();
    p.pdef->clearSolutionPaths();
    EXPECT_EQ(p.space->live(), baseline) << "round " << round;
    ob::PlannerData data(p.si);
    planner.getPlannerData(data);
    EXPECT_EQ(data.numVertices(), 0u);
  }
}

TEST_F(BiRRTstarTest, SolveWithoutClearContinuesFromTheTrees) {
  Problem p = makeProblem(headOnDisc());
  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  ASSERT_EQ(planner.solve(2.0), ob::PlannerStatus::EXACT_SOLUTION);
  ob::PlannerData before(p.si);
  planner.getPlannerData(before);
  p.pdef->clearSolutionPaths();
  ASSERT_EQ(planner.solve(2.0), ob::PlannerStatus::EXACT_SOLUTION);
  expectExecutablePath(p, *p.pdef->getSolutionPath()->as<og::PathGeometric>());
  ob::PlannerData after(p.si);
  planner.getPlannerData(after);
  EXPECT_GE(after.numVertices(), before.numVertices());
  EXPECT_EQ(after.numStartVertices(), 1u);  // the start state is not added twice
}

TEST_F(BiRRTstarTest, EveryPlannerDataEdgeIsExecutableInItsDirection) {
  Problem p = makeProblem(corridorBlockedUntilFive());
  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  ASSERT_EQ(planner.solve(5.0), ob::PlannerStatus::EXACT_SOLUTION);
  ob::PlannerData data(p.si);
  planner.getPlannerData(data);
  EXPECT_EQ(data.numStartVertices(), 1u);
  EXPECT_GE(data.numGoalVertices(), 1u);
  // Trees: one edge per non-root vertex, plus the connection.
  EXPECT_EQ(data.numEdges(), data.numVertices() - data.numStartVertices() - data.numGoalVertices() + 1);
  std::vector<unsigned int> out;
  for (unsigned int v = 0; v < data.numVertices(); ++v) {
    data.getEdges(v, out);
    for (unsigned int w : out)
      EXPECT_TRUE(p.si->checkMotion(data.getVertex(v).getState(), data.getVertex(w).getState()));
  }
}

TEST_F(BiRRTstarTest, UsesTheProblemsObjective) {
  Problem p = makeProblem(headOnDisc());
  auto objective = std::make_shared<CountingObjective>(p.si);
  p.pdef->setOptimizationObjective(objective);
  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  ASSERT_EQ(planner.solve(2.0), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_GT(objective->calls, 0);
}

TEST_F(BiRRTstarTest, ReportsBadInputsLikeRRTConnect) {
  {
    Problem p = makeProblem(corridorBlockedUntilFive(), 0.2, 0.5);  // start inside the wall
    BiRRTstar planner(p.si);
    planner.setProblemDefinition(p.pdef);
    EXPECT_EQ(planner.solve(0.1), ob::PlannerStatus::INVALID_START);
  }
  {
    Problem p = makeProblem(headOnDisc());
    p.pdef->setGoal(std::make_shared<UnsampleableGoal>(p.si));
    BiRRTstar planner(p.si);
    planner.setProblemDefinition(p.pdef);
    EXPECT_EQ(planner.solve(0.1), ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE);
  }
  {
    World world = goalEnclosed();
    world.walls.push_back(Wall{0.85, 0.85, 0.95, 0.95});  // fill the ring: every goal sample is in collision
    Problem p = makeProblem(world);
    BiRRTstar planner(p.si);
    planner.setProblemDefinition(p.pdef);
    EXPECT_EQ(planner.solve(0.1), ob::PlannerStatus::INVALID_GOAL);
  }
}

TEST_F(BiRRTstarTest, DeclaresItsParameters) {
  Problem p = makeProblem(headOnDisc());
  BiRRTstar planner(p.si);
  planner.setProblemDefinition(p.pdef);
  ASSERT_TRUE(planner.params().hasParam("range"));
  ASSERT_TRUE(planner.params().hasParam("rewire_factor"));
  EXPECT_EQ(planner.params()["rewire_factor"].getValue(), "1.1");
  planner.setup();
  EXPECT_GT(planner.getRange(), 0.0);  // configured from the space's extent
  EXPECT_TRUE(planner.params().setParam("range", "0.5"));
  EXPECT_TRUE(planner.params().setParam("rewire_factor", "1.5"));
  EXPECT_EQ(planner.getRange(), 0.5);
  EXPECT_EQ(planner.getRewireFactor(), 1.5);
  EXPECT_TRUE(planner.getSpecs().directed);
  EXPECT_EQ(planner.solve(2.0), ob::PlannerStatus::EXACT_SOLUTION);
}

}  // namespace
}  // namespace multi_arm_planner::core
