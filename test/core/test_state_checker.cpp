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
  // Exact in time (no time margin): these tests are about when things touch; TimeMarginTest widens it.
  StateCheckerTest() : scene(exactInTime()), checker(scene) { checker.setTrajectory(kLeft, intrusion(1.0)); }
  static CollisionScene exactInTime() {
    CollisionScene s(test::defaultCell(), makeFclBackend());
    s.setTimeMargin(0.0);
    return s;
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

// The right arm in waypoint segments: a short wait at home before the intrusion, a wait at home through it (split
// at t = 2.0 into two waypoint segments), then a move aside once the left arm is back. Only the middle waits
// collide.
class WaypointSegmentsTest : public StateCheckerTest {
 protected:
  WaypointSegmentsTest() : end(checker.trajectory(kLeft)->endTime()), aside(home), right(6, 0.0) {
    aside[0] = 0.5;
    right.addPoint(0.0, home.data());
    // (A wait is at rest at every point: one point per wait, so each is one waypoint segment.)
    appendRestToRest(right, home.data(), home.data(), 0.5, 10.0);        // [0, 0.5]: the left arm has not left
    appendRestToRest(right, home.data(), home.data(), 1.5, 10.0);        // [0.5, 2.0]: it comes in
    appendRestToRest(right, home.data(), home.data(), end - 1.5, 10.0);  // [2.0, end + 0.5]: it leaves
    appendRestToRest(right, home.data(), aside.data(), 2.0, 0.25);       // [end + 0.5, end + 2.5]: free
    rest = right.restPoints();
  }
  // Independently of the certified checks: the times, every 1 ms, at which the right arm's state is invalid.
  std::vector<double> invalidSamples(const Trajectory& traj) const {
    std::vector<double> bad;
    double q[6];
    for (double t = traj.startTime(); t <= traj.endTime(); t += 1e-3) {
      traj.sample(t, q);
      if (!checker.isValid(kRight, q, t)) bad.push_back(t);
    }
    return bad;
  }
  const double end;
  Eigen::VectorXd aside;
  Trajectory right;
  std::vector<std::size_t> rest;
};

TEST_F(WaypointSegmentsTest, FindCollisionsReportsTheCollidingWaypointSegments) {
  ASSERT_EQ(rest.size(), 5u);
  const std::vector<double> bad = invalidSamples(right);
  ASSERT_FALSE(bad.empty());
  ASSERT_GT(bad.front(), 0.5);
  ASSERT_GT(bad.back(), 2.0);  // the intrusion lasts into the third waypoint segment
  const CollisionSpan span = checker.findCollisions(kRight, right);
  ASSERT_TRUE(span.collides);
  EXPECT_EQ(span.first_point, rest[2]);  // the waypoint segments [rest[1], rest[2]] and [rest[2], rest[3]]
  EXPECT_EQ(span.last_point, rest[3]);
  // The certified contact times enclose every sampled contact, within one sample.
  EXPECT_LE(span.first_time, bad.front());
  EXPECT_GT(span.first_time, bad.front() - 2e-3);
  EXPECT_GE(span.last_time, bad.back());
  EXPECT_LT(span.last_time, bad.back() + 2e-3);
  // The run ends at rest[3]: the next waypoint segment is free and its end valid. From there, the same.
  EXPECT_EQ(checker.firstValidPoint(kRight, right, rest[2]), rest[3]);
  EXPECT_EQ(checker.firstValidPoint(kRight, right, rest[3]), rest[3]);
  EXPECT_FALSE(checker.isTrajectoryValid(kRight, right));
  // Starting after the intrusion, the same motion is free.
  right.setStartTime(end);
  EXPECT_TRUE(invalidSamples(right).empty());
  EXPECT_FALSE(checker.findCollisions(kRight, right).collides);
  EXPECT_TRUE(checker.isTrajectoryValid(kRight, right));
}

// With a time margin m the right arm's wait collides wherever the left arm is in its way within m of the same
// instant: the span grows by m at both ends (and by no more than another m: the certification is conservative).
TEST_F(WaypointSegmentsTest, TheTimeMarginWidensTheCollisionByTheMargin) {
  const std::vector<double> bad = invalidSamples(right);  // exact in time
  ASSERT_FALSE(bad.empty());
  const double m = 0.05;
  CollisionScene widened(test::defaultCell(), makeFclBackend());
  widened.setTimeMargin(m);
  StateChecker with_margin(widened);
  with_margin.setTrajectory(kLeft, *checker.trajectory(kLeft));
  const CollisionSpan span = with_margin.findCollisions(kRight, right);
  ASSERT_TRUE(span.collides);
  EXPECT_LE(span.first_time, bad.front() - m + 1e-3);
  EXPECT_GT(span.first_time, bad.front() - 2 * m);
  EXPECT_GE(span.last_time, bad.back() + m - 1e-3);
  EXPECT_LT(span.last_time, bad.back() + 2 * m);
  // A configuration: valid only once the left arm has been out of its way for m.
  double q[6];
  right.sample(bad.back() + 2e-3, q);
  EXPECT_TRUE(checker.isValid(kRight, q, bad.back() + 2e-3));
  EXPECT_FALSE(with_margin.isValid(kRight, q, bad.back() + 2e-3));
  EXPECT_FALSE(with_margin.isValid(kRight, q, bad.back() + m - 2e-3));
  EXPECT_TRUE(with_margin.isValid(kRight, q, bad.back() + m + 0.02));
}

TEST_F(WaypointSegmentsTest, FirstValidPointIsTheGoalWhenTheRunLastsToIt) {
  Trajectory waits(6, 0.0);  // only waiting, ending in the intrusion: no free waypoint segment follows
  waits.addPoint(0.0, home.data());
  appendRestToRest(waits, home.data(), home.data(), 0.5, 10.0);
  appendRestToRest(waits, home.data(), home.data(), 1.5, 10.0);
  appendRestToRest(waits, home.data(), home.data(), 0.5, 10.0);
  const auto r = waits.restPoints();
  ASSERT_EQ(r.size(), 4u);
  const CollisionSpan span = checker.findCollisions(kRight, waits);
  ASSERT_TRUE(span.collides);
  EXPECT_EQ(span.last_point, r.back());
  EXPECT_EQ(checker.firstValidPoint(kRight, waits, span.first_point), r.back());
}

TEST_F(WaypointSegmentsTest, BadInput) {
  EXPECT_THROW(checker.firstValidPoint(kRight, right, rest[3] + 1), std::invalid_argument);  // mid-move
  Trajectory moving(6, 0.0);  // ends in motion
  const double qd[6] = {0.1, 0, 0, 0, 0, 0};
  moving.addPoint(0.0, home.data());
  moving.addPoint(1.0, aside.data(), qd);
  EXPECT_THROW(checker.findCollisions(kRight, moving), std::invalid_argument);
  EXPECT_THROW(checker.firstValidPoint(kRight, moving, 0), std::invalid_argument);
}

// What isEdgeValid certifies is the move appendRestToRest writes: the two agree for every start time, through
// and around the intrusion.
TEST_F(StateCheckerTest, AnEdgeIsValidExactlyWhenItsAppendedTrajectoryIs) {
  Eigen::VectorXd aside = home;
  aside[0] = 0.8;
  aside[1] = -1.2;
  int valid = 0, invalid = 0;
  for (double t1 = 0.0; t1 < 6.0; t1 += 0.25) {
    Trajectory move(6, t1);
    appendRestToRest(move, home.data(), aside.data(), 1.5);
    const bool edge = checker.isEdgeValid(kRight, home.data(), t1, aside.data(), t1 + 1.5);
    EXPECT_EQ(edge, checker.isTrajectoryValid(kRight, move)) << "t1 = " << t1;
    (edge ? valid : invalid)++;
  }
  EXPECT_GT(valid, 0);
  EXPECT_GT(invalid, 0);
}

TEST_F(StateCheckerTest, SetWorldReplacesTheWholeWorld) {
  const CellModel& m = *test::defaultCell();
  StateChecker world_checker(scene);
  // The left arm along the intrusion: as setTrajectory does it.
  world_checker.setWorld({{kLeft, intrusion(1.0)}});
  for (double t = 0.0; t < 5.0; t += 0.1) EXPECT_EQ(world_checker.isValid(kRight, home.data(), t),
                                                    checker.isValid(kRight, home.data(), t));
  // A new world: the left arm parked in front, and the planned arm's own entry ignored.
  world_checker.setWorld({{kLeft, Eigen::VectorXd(test::leftInFront())}, {kRight, intrusion(0.0)}}, kRight);
  EXPECT_EQ(world_checker.trajectory(kLeft), nullptr);
  EXPECT_EQ(world_checker.trajectory(kRight), nullptr);
  double q[6];
  world_checker.armState(kLeft, 2.3, q);
  EXPECT_EQ(Eigen::Map<Eigen::VectorXd>(q, 6), test::leftInFront());
  world_checker.armState(kRight, 2.3, q);
  EXPECT_EQ(Eigen::Map<Eigen::VectorXd>(q, 6), home);
  // An empty world: every arm at home, the left's trajectory gone.
  world_checker.setWorld({});
  world_checker.armState(kLeft, 2.3, q);
  EXPECT_EQ(Eigen::Map<Eigen::VectorXd>(q, 6), m.home().head(6));
  // Bad worlds are refused whole, leaving the checker as it was.
  world_checker.setWorld({{kLeft, intrusion(1.0)}});
  Eigen::VectorXd beyond = home;
  beyond[0] = 4.0;
  EXPECT_THROW(world_checker.setWorld({{kRight, Eigen::VectorXd(beyond)}}), std::invalid_argument);
  EXPECT_THROW(world_checker.setWorld({{kRight, Eigen::VectorXd(home.head(5))}}), std::invalid_argument);
  EXPECT_THROW(world_checker.setWorld({{kRight, Trajectory(6)}}), std::invalid_argument);
  EXPECT_THROW(world_checker.setWorld({{kRight, Trajectory(5, 0.0)}}), std::invalid_argument);
  EXPECT_THROW(world_checker.setWorld({{2, Eigen::VectorXd(home)}}), std::invalid_argument);
  EXPECT_THROW(world_checker.setWorld({}, 2), std::invalid_argument);
  ASSERT_NE(world_checker.trajectory(kLeft), nullptr);
  EXPECT_EQ(world_checker.trajectory(kLeft)->endTime(), intrusion(1.0).endTime());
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

// The left arm stands on the right arm's goal for 3 s and then goes home. The right arm's straight move there
// must wait; the oracle is every millisecond of the answer, state by state, and the shortest wait tried. At t = 0
// and at ROS times (~1.8e9 s, where absolute times keep only ~2e-7 s of precision).
TEST(WaitThenGo, WaitsUntilTheWayIsFreeAndNoLonger) {
  CollisionScene scene(test::defaultCell(), makeFclBackend());
  const auto limits = test::defaultCell()->arms()[0].limits();
  Eigen::VectorXd block(6);
  block << 0.809, -1.543, 1.529, 0.014, 0.809, -1.57;
  for (const double t0 : {0.0, 1797566140.4204278}) {
    SCOPED_TRACE("t0 = " + std::to_string(t0));
    StateChecker checker(scene);
    Trajectory left(6, t0);
    left.addPoint(0.0, block.data());
    appendRestToRest(left, block.data(), block.data(), 3.0, 1.0);
    appendRestToRest(left, block.data(), test::armHome().data(),
                     minimumDuration((test::armHome() - block).eval().data(), limits));
    checker.setTrajectory(kLeft, left);
    const Trajectory straight = timeParameterize({test::armHome(), test::rightNearLeft()}, limits, t0);
    ASSERT_FALSE(checker.isTrajectoryValid(kRight, straight));
    const double settle = left.duration() + scene.timeMargin();

    const std::optional<Trajectory> waited = checker.waitThenGo(kRight, straight, settle, 10.0, 16, 0.05);
    ASSERT_TRUE(waited.has_value());
    EXPECT_EQ(waited->startTime(), t0);
    const double wait = waited->duration() - straight.duration();
    EXPECT_GT(wait, 0.0);
    EXPECT_LE(wait, settle + 1e-9);
    EXPECT_TRUE(waited->checkLimits(limits, 1e-6).empty());
    const CellModel& m = *test::defaultCell();
    Eigen::VectorXd full(m.numJoints());
    for (double dt = 0.0; dt <= waited->duration(); dt += 1e-3) {
      checker.armState(kLeft, t0 + dt, full.data());
      waited->sample(t0 + dt, full.data() + 6);
      ASSERT_TRUE(scene.isValid(full.data())) << "collision at t0 + " << dt;
      if (dt < wait) EXPECT_TRUE(full.tail(6).isApprox(test::armHome(), 1e-12)) << "waiting at the start, t0 + " << dt;
    }
    // Going a step of the search earlier is not certified free.
    Trajectory earlier = straight;
    earlier.setStartTime(t0 + wait - 0.05 - 1e-6);
    EXPECT_FALSE(checker.isTrajectoryValid(kRight, earlier));
    // No wait when none is needed; nothing when the longest wait allowed is too short or there is no time.
    Trajectory later = straight;
    later.setStartTime(t0 + settle);
    const std::optional<Trajectory> at_once = checker.waitThenGo(kRight, later, 1.0, 10.0);
    ASSERT_TRUE(at_once.has_value());
    EXPECT_EQ(at_once->size(), later.size());
    EXPECT_FALSE(checker.waitThenGo(kRight, straight, 1.0, 10.0).has_value());
    EXPECT_FALSE(checker.waitThenGo(kRight, straight, settle, 0.0).has_value());
  }
}

}  // namespace
}  // namespace multi_arm_planner::core
