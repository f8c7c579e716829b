// The time-aware StateChecker: collisions that exist only at certain times, and only between samples.
#include <gtest/gtest.h>

#include "multi_arm_planner/state_checker.h"
#include "test_helpers.h"

namespace multi_arm_planner::core {
namespace {

constexpr int kLeft = 0, kRight = 1;

// The left arm swings from home down to horizontal, straight through the upright right arm, and back:
// it is inside the right arm's space only for about a second around t = 2.3.
Trajectory intrusion(double start) {
  Eigen::VectorXd cross(6);
  cross << 0, -0.2, 0, 0, 0, 0;
  return timeParameterize({test::armHome(), cross, test::armHome()}, test::defaultCell()->arms()[0].limits(), start);
}

class StateCheckerTest : public ::testing::Test {
 protected:
  StateCheckerTest() : scene(test::defaultCell(), makeFclBackend()), checker(scene) {
    checker.setTrajectory(kLeft, intrusion(1.0));
  }
  CollisionScene scene;
  StateChecker checker;
  const Eigen::VectorXd home = test::armHome();
};

TEST_F(StateCheckerTest, ValidityDependsOnTime) {
  const Trajectory& left = *checker.trajectory(kLeft);
  EXPECT_TRUE(checker.isValid(kRight, home.data(), 0.0));
  EXPECT_FALSE(checker.isValid(kRight, home.data(), left.time(left.restPoints()[1])));
  EXPECT_TRUE(checker.isValid(kRight, home.data(), left.endTime() + 1.0));
  const StateCheck c = checker.check(kRight, home.data(), left.time(left.restPoints()[1]));
  ASSERT_FALSE(c.contacts.empty());
}

// Waiting at home from before the intrusion until after it: both ends are free, the middle is not.
TEST_F(StateCheckerTest, FindsACollisionOnlyMidSegmentAndOnlyAtACertainTime) {
  const double end = checker.trajectory(kLeft)->endTime();
  EXPECT_TRUE(checker.isValid(kRight, home.data(), 0.5));
  EXPECT_TRUE(checker.isValid(kRight, home.data(), end + 0.5));
  EXPECT_FALSE(checker.isEdgeValid(kRight, home.data(), 0.5, home.data(), end + 0.5));
  // The same wait once the left arm is back home is free.
  EXPECT_TRUE(checker.isEdgeValid(kRight, home.data(), end + 0.5, home.data(), end + 3.0));
  // And a move of the right arm is judged at the time it happens.
  Eigen::VectorXd aside = home;
  aside[0] = 0.5;
  EXPECT_FALSE(checker.isEdgeValid(kRight, home.data(), 1.5, aside.data(), 3.0));
  EXPECT_TRUE(checker.isEdgeValid(kRight, home.data(), end + 0.1, aside.data(), end + 1.6));
}

// Samples taken whenever the left arm is at home — before, between its two moves, after — all pass; the
// certified check of the wait does not.
TEST_F(StateCheckerTest, CertifiedInTimeNotJustAtSamples) {
  const Trajectory& left = *checker.trajectory(kLeft);
  const double t1 = left.startTime() - 0.1, t2 = left.endTime() + 0.1;
  for (double t : {t1, left.startTime(), left.endTime(), t2}) EXPECT_TRUE(checker.isValid(kRight, home.data(), t));
  EXPECT_FALSE(checker.isEdgeValid(kRight, home.data(), t1, home.data(), t2));
}

TEST_F(StateCheckerTest, FindCollisionsAndFirstValidPoint) {
  const double end = checker.trajectory(kLeft)->endTime();
  Eigen::VectorXd aside = home;
  aside[0] = 0.5;
  // Right arm: wait at home through the intrusion, then move aside.
  Trajectory right(6, 0.0);
  right.addPoint(0.0, home.data());
  appendRestToRest(right, home.data(), home.data(), end + 1.0, 0.5);
  appendRestToRest(right, home.data(), aside.data(), 2.0, 0.5);
  const CollisionSpan span = checker.findCollisions(kRight, right);
  ASSERT_TRUE(span.collides);
  EXPECT_GT(span.first_time, 1.0);
  EXPECT_LT(span.last_time, end);
  EXPECT_LE(span.first_point, span.last_point);
  EXPECT_GT(right.time(span.first_point), span.first_time - 1e-9);
  const auto next = checker.firstValidPoint(kRight, right, span.last_point);
  ASSERT_TRUE(next.has_value());
  EXPECT_GT(*next, span.last_point);
  EXPECT_FALSE(checker.isTrajectoryValid(kRight, right));
  // Starting after the intrusion, the same motion is free.
  right.setStartTime(end);
  EXPECT_FALSE(checker.findCollisions(kRight, right).collides);
  EXPECT_TRUE(checker.isTrajectoryValid(kRight, right));
}

TEST_F(StateCheckerTest, ParkedArmsAndBadInput) {
  checker.setParked(kLeft, test::leftInFront().data());
  EXPECT_EQ(checker.trajectory(kLeft), nullptr);
  double q[6];
  checker.armState(kLeft, 123.0, q);
  EXPECT_EQ(q[0], test::leftInFront()[0]);
  EXPECT_THROW(checker.setTrajectory(kLeft, Trajectory(5)), std::invalid_argument);
  EXPECT_THROW(checker.setTrajectory(kLeft, Trajectory(6)), std::invalid_argument);
  Eigen::VectorXd bad = home;
  bad[0] = 4.0;
  EXPECT_THROW(checker.setParked(kLeft, bad.data()), std::invalid_argument);
}

}  // namespace
}  // namespace multi_arm_planner::core
