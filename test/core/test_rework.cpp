// Rework with each planner: around a moving arm (with each sampler), by waiting, and failing cleanly when nothing
// can work. Every result is re-checked independently: sampled every millisecond and checked state by state (no
// certification machinery involved). OMPL is seeded once for the test binary (test_helpers.h), so each call plans
// the same way every run instead of being retried.
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "multi_arm_planner/rework/rework.h"
#include "test_helpers.h"

namespace multi_arm_planner::core {
namespace {

constexpr int kLeft = 0, kRight = 1;
// Seconds per rework. OMPL is seeded, but rework restarts its planner in wall-clock time slices, so on a loaded
// machine a solution can move to a later planner run; an unloaded solve takes 0.02-0.5 s.
constexpr double kBudget = 6.0;

// Every millisecond of the result, with the other arms where the checker puts them.
::testing::AssertionResult denseRecheck(const StateChecker& checker, const Trajectory& traj) {
  const CellModel& m = checker.model();
  const CollisionScene& scene = checker.scene();
  Eigen::VectorXd full(m.numJoints());
  for (double t = traj.startTime(); t <= traj.endTime() + 1e-9; t += 1e-3) {
    for (int a = 0; a < static_cast<int>(m.arms().size()); ++a) {
      if (a == kRight) traj.sample(t, full.data() + m.jointOffset(a));
      else checker.armState(a, t, full.data() + m.jointOffset(a));
    }
    if (!scene.isValid(full.data())) return ::testing::AssertionFailure() << "collision at t = " << t;
  }
  return ::testing::AssertionSuccess();
}

class ReworkTest : public ::testing::TestWithParam<std::string> {
 protected:
  ReworkTest() : scene(test::defaultCell(), makeFclBackend()), checker(scene) {}
  ReworkRequest request(double t_from, const Eigen::VectorXd& to) const {
    ReworkRequest r;
    r.arm = kRight;
    r.from = test::armHome();
    r.t_from = t_from;
    r.to = to;
    r.planner = parseReworkPlanner(GetParam());
    r.budget = kBudget;
    return r;
  }
  CollisionScene scene;
  StateChecker checker;
};

// The left arm travels to its place in front while the right arm goes for the goal near it: the straight,
// fastest move collides with the moving arm.
TEST_P(ReworkTest, SolvesAroundAMovingArm) {
  const auto limits = test::defaultCell()->arms()[0].limits();
  checker.setTrajectory(kLeft, timeParameterize({test::armHome(), test::leftInFront()}, limits, 0.0));
  const ReworkRequest req = request(0.3, test::rightNearLeft());
  const Eigen::VectorXd dq = req.to - req.from;
  ASSERT_FALSE(checker.isEdgeValid(kRight, req.from.data(), req.t_from, req.to.data(),
                                   req.t_from + minimumDuration(dq.data(), limits)));
  const ReworkResult r = rework(checker, req);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_NEAR(r.trajectory.startTime(), req.t_from, 1e-12);
  for (int j = 0; j < 6; ++j) {
    EXPECT_NEAR(r.trajectory.position(0)[j], req.from[j], 1e-12);
    EXPECT_NEAR(r.trajectory.position(r.trajectory.size() - 1)[j], req.to[j], 1e-12);
  }
  EXPECT_TRUE(r.trajectory.checkLimits(limits, 1e-6).empty()) << r.trajectory.checkLimits(limits, 1e-6);
  EXPECT_TRUE(denseRecheck(checker, r.trajectory));
  EXPECT_TRUE(r.reason.empty());
  EXPECT_LE(r.planning_time, req.budget + 0.05);
  EXPECT_EQ(r.search, ReworkSearch::PathThenTiming) << "a path around the left arm's rest, after it has passed";
}

// The left arm is on its way to where the right arm starts: a path around where it will rest cannot start there,
// so the right arm must leave first, which only the space-time search can find.
TEST_P(ReworkTest, LeavesBeforeTheOtherArmArrives) {
  const auto limits = test::defaultCell()->arms()[0].limits();
  Eigen::VectorXd block(6);
  block << 0.809, -1.543, 1.529, 0.014, 0.809, -1.57;
  Trajectory left(6, 0.0);
  left.addPoint(0.0, test::armHome().data());
  appendRestToRest(left, test::armHome().data(), test::armHome().data(), 1.5, 1.0);
  appendRestToRest(left, test::armHome().data(), block.data(),
                   minimumDuration((block - test::armHome()).eval().data(), limits));
  checker.setTrajectory(kLeft, left);
  ReworkRequest req = request(0.0, test::armHome());
  req.from = test::rightNearLeft();
  ASSERT_TRUE(checker.isValid(kRight, req.from.data(), 0.0));
  ASSERT_FALSE(checker.isValid(kRight, req.from.data(), left.endTime() + 1.0)) << "the left arm rests where it starts";
  const ReworkResult r = rework(checker, req);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_EQ(r.search, ReworkSearch::SpaceTime);
  EXPECT_TRUE(r.trajectory.checkLimits(limits, 1e-6).empty()) << r.trajectory.checkLimits(limits, 1e-6);
  EXPECT_TRUE(denseRecheck(checker, r.trajectory));
}

// The left arm stands where the right arm's goal is until t = 3, then goes home: the goal can only be reached
// after it has left, so the arm must wait (or dawdle).
TEST_P(ReworkTest, SolvesByWaiting) {
  const auto limits = test::defaultCell()->arms()[0].limits();
  Eigen::VectorXd block(6);
  block << 0.809, -1.543, 1.529, 0.014, 0.809, -1.57;
  Eigen::VectorXd full = test::defaultCell()->home();
  full.head(6) = block;
  full.tail(6) = test::rightNearLeft();
  ASSERT_FALSE(scene.isValid(full.data())) << "the blocker must occupy the goal";
  Trajectory left(6, 0.0);
  left.addPoint(0.0, block.data());
  appendRestToRest(left, block.data(), block.data(), 3.0, 1.0);
  appendRestToRest(left, block.data(), test::armHome().data(), minimumDuration((test::armHome() - block).eval().data(), limits));
  checker.setTrajectory(kLeft, left);
  const ReworkRequest req = request(0.0, test::rightNearLeft());
  ASSERT_TRUE(checker.isValid(kRight, req.from.data(), 0.0));
  const ReworkResult r = rework(checker, req);
  ASSERT_TRUE(r.success) << r.reason;
  EXPECT_GT(r.trajectory.endTime(), 3.0);
  EXPECT_TRUE(denseRecheck(checker, r.trajectory));
  EXPECT_EQ(r.search, ReworkSearch::PathThenTiming);
}

// A goal inside an obstacle can never be reached: the rework gives up within its budget and says why.
TEST_P(ReworkTest, ImpossibleProblemFailsWithinItsBudget) {
  Eigen::VectorXd full = test::defaultCell()->home();
  full.tail(6) = test::rightNearLeft();
  Eigen::Isometry3d at_tool = Eigen::Isometry3d::Identity();
  at_tool.translation() = test::defaultCell()->arms()[1].toolPose(full.data() + 6).translation();
  checker.scene().addObject({"melon", Shape::sphere(0.08), at_tool});
  ReworkRequest req = request(0.0, test::rightNearLeft());
  req.budget = 0.3;
  const ReworkResult r = rework(checker, req);
  EXPECT_FALSE(r.success);
  EXPECT_FALSE(r.reason.empty());
  EXPECT_LT(r.planning_time, 0.6);
}

// The paper's influential-joints sampler: only the first three joints are drawn, the wrists are the goal's. Every
// search honours it (the path around the others' rest and the space-time search alike); the observation is the
// result's waypoints, whose wrists then only move along the straight line to the goal's, and do not with the
// uniform sampler, which shows the observation can tell the two apart.
TEST_P(ReworkTest, InfluentialSamplerAroundAMovingArm) {
  const auto limits = test::defaultCell()->arms()[0].limits();
  checker.setTrajectory(kLeft, timeParameterize({test::armHome(), test::leftInFront()}, limits, 0.0));
  ReworkRequest req = request(0.3, test::rightNearLeft());
  ASSERT_GT(checker.latestEndTime(), req.t_from) << "the left arm must still be moving at t_from";
  const Eigen::VectorXd dq = req.to - req.from;
  const double fastest = minimumDuration(dq.data(), limits);
  for (const double slower : {1.0, 2.0, 4.0, 8.0})
    ASSERT_FALSE(checker.isEdgeValid(kRight, req.from.data(), req.t_from, req.to.data(),
                                     req.t_from + slower * fastest))
        << "the straight move must collide at any pace (here " << slower << "x its fastest time), so the result "
           "has waypoints";
  constexpr int kFirstWrist = 3;
  ASSERT_EQ(req.influential_joints, kFirstWrist);
  for (const ReworkSampler sampler : {ReworkSampler::InfluentialJoints, ReworkSampler::Uniform}) {
    req.sampler = sampler;
    const char* name = sampler == ReworkSampler::Uniform ? "uniform" : "influential";
    const ReworkResult r = rework(checker, req);
    ASSERT_TRUE(r.success) << name << ": " << r.reason;
    const std::string exceeded = r.trajectory.checkLimits(limits, 1e-6);
    EXPECT_TRUE(exceeded.empty()) << name << ": " << exceeded;
    EXPECT_TRUE(denseRecheck(checker, r.trajectory)) << name;
    const std::vector<std::size_t> rest = r.trajectory.restPoints();
    ASSERT_GE(rest.size(), 3u) << name << ": a detour has a waypoint between the start and the goal";
    // Samples with the goal's wrists, and straight edges between them (shortcuts included), keep the wrists on
    // the straight line from the start's to the goal's, moving one way along it.
    const Eigen::Vector3d from_wrists = req.from.tail<3>(), along = req.to.tail<3>() - from_wrists;
    ASSERT_GT(along.norm(), 0.1);
    std::size_t on_line = 0;
    double progress = 0.0;
    for (std::size_t k = 1; k < rest.size(); ++k) {
      const Eigen::Vector3d wrists = Eigen::Map<const Eigen::VectorXd>(r.trajectory.position(rest[k]), 6).tail<3>();
      const double lambda = (wrists - from_wrists).dot(along) / along.squaredNorm();
      const bool on = (wrists - from_wrists - lambda * along).norm() < 1e-9 && lambda >= progress - 1e-9 &&
                      lambda <= 1.0 + 1e-9;
      on_line += on;
      if (on) progress = lambda;
    }
    if (sampler == ReworkSampler::InfluentialJoints) {
      EXPECT_EQ(on_line, rest.size() - 1) << "every waypoint keeps the wrists on their way to the goal's";
    } else {
      EXPECT_LT(on_line, rest.size() - 1) << "uniform samples draw the wrists too";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Planners, ReworkTest, ::testing::Values("rrt", "rrt_star", "birrt", "birrt_star"));

// The first planner run samples within half a radian of the box the start and the goal span, and each run after it
// twice as far. Behind a wall from the arm's base to above its reach the arm must fold back past the wall's end or
// lift over it: every detour leaves that first box by radians, so only the growing box finds one.
TEST(Rework, FindsADetourFarOutsideTheBoxOfTheStartAndTheGoal) {
  CollisionScene scene(test::defaultCell(), makeFclBackend());
  Eigen::Isometry3d wall_pose = Eigen::Isometry3d::Identity();
  wall_pose.translation() = Eigen::Vector3d(0.72, 0.0, 0.35);
  scene.addObject({"wall", Shape::box(0.5, 0.02, 0.7), wall_pose});
  StateChecker checker(scene);
  ReworkRequest req;
  req.arm = kRight;
  req.from.resize(6);
  req.from << 0.352, 0.131, -1.651, 1.261, 1.635, 1.621;  // the tool low on one side of the wall
  req.to.resize(6);
  req.to << -1.265, 0.012, -1.911, 1.733, 0.32, -0.705;  // and on the other
  req.budget = kBudget;
  const Eigen::ArrayXd low = req.from.cwiseMin(req.to).array(), high = req.from.cwiseMax(req.to).array();
  for (const char* planner : {"birrt", "birrt_star"}) {
    req.planner = parseReworkPlanner(planner);
    const ReworkResult r = rework(checker, req);
    ASSERT_TRUE(r.success) << planner << ": " << r.reason;
    EXPECT_TRUE(r.trajectory.checkLimits(test::defaultCell()->arms()[kRight].limits(), 1e-6).empty()) << planner;
    EXPECT_TRUE(denseRecheck(checker, r.trajectory)) << planner;
    double beyond = 0.0;
    for (std::size_t i = 0; i < r.trajectory.size(); ++i) {
      const Eigen::ArrayXd q = Eigen::Map<const Eigen::VectorXd>(r.trajectory.position(i), 6).array();
      beyond = std::max(beyond, std::max((low - q).maxCoeff(), (q - high).maxCoeff()));
    }
    EXPECT_GT(beyond, 1.0) << planner << ": the detour goes this far beyond the box of the start and the goal";
  }
}

// Refining: planner runs go on for `refine` seconds after the first solution and the trajectory that arrives first
// is kept. Every one is certified as the first is; the answer says when the first was found. The oracle for "first
// arrives sooner" is the same problem solved without refining: a path's duration varies by a third between runs.
TEST(Rework, RefiningKeepsTheQuickestOfItsRunsAndSaysWhenTheFirstWasFound) {
  CollisionScene scene(test::defaultCell(), makeFclBackend());
  StateChecker checker(scene);
  checker.setParked(kLeft, test::leftInFront().data());
  ReworkRequest req;
  req.arm = kRight;
  req.from = test::armHome();
  req.to = test::rightNearLeft();
  req.budget = kBudget;
  std::vector<double> first, refined;
  for (int run = 0; run < 12; ++run) {
    req.refine = 0.0;
    const ReworkResult once = rework(checker, req);
    ASSERT_TRUE(once.success) << once.reason;
    EXPECT_NEAR(once.solution_time, once.planning_time, 1e-3) << "no refining: done once a solution is found";
    first.push_back(once.trajectory.duration());
    req.refine = 0.1;
    const ReworkResult r = rework(checker, req);
    ASSERT_TRUE(r.success) << r.reason;
    EXPECT_GE(r.planning_time, r.solution_time + req.refine);
    EXPECT_LT(r.solution_time, r.planning_time);
    EXPECT_GT(r.attempts, 1u) << "refining runs the planner again";
    EXPECT_TRUE(r.trajectory.checkLimits(test::defaultCell()->arms()[kRight].limits(), 1e-6).empty());
    EXPECT_TRUE(denseRecheck(checker, r.trajectory));
    refined.push_back(r.trajectory.duration());
  }
  std::sort(first.begin(), first.end());
  std::sort(refined.begin(), refined.end());
  EXPECT_LT(refined[refined.size() / 2], first[first.size() / 2])
      << "median duration refined " << refined[refined.size() / 2] << " s, first solutions " << first[first.size() / 2];
  EXPECT_LE(refined.back(), first.back());
}

TEST(Rework, RejectsMalformedRequests) {
  CollisionScene scene(test::defaultCell(), makeFclBackend());
  StateChecker checker(scene);
  ReworkRequest r;
  r.arm = kRight;
  r.from = test::armHome();
  r.to = test::rightNearLeft();
  EXPECT_THROW(parseReworkPlanner("prm"), std::invalid_argument);
  EXPECT_THROW(parseReworkSampler("gaussian"), std::invalid_argument);
  ReworkRequest bad = r;
  bad.budget = -1.0;
  EXPECT_THROW(rework(checker, bad), std::invalid_argument);
  bad = r;
  bad.refine = -0.1;
  EXPECT_THROW(rework(checker, bad), std::invalid_argument);
  bad.refine = std::nan("");
  EXPECT_THROW(rework(checker, bad), std::invalid_argument);
  bad = r;
  bad.to = Eigen::VectorXd::Zero(5);
  EXPECT_THROW(rework(checker, bad), std::invalid_argument);
  bad = r;
  bad.from[0] = std::nan("");
  EXPECT_THROW(rework(checker, bad), std::invalid_argument);
  bad = r;
  bad.arm = 7;
  EXPECT_THROW(rework(checker, bad), std::invalid_argument);
  bad = r;
  bad.to[1] = 4.0;
  EXPECT_FALSE(rework(checker, bad).success);  // outside the limits: a clean failure with a reason
}

}  // namespace
}  // namespace multi_arm_planner::core
