// The one trajectory type: time parameterisation within limits, the quintic interpolation, speed bounds, splicing.
#include <gtest/gtest.h>

#include <random>

#include "multi_arm_planner/rework/rework.h"
#include "multi_arm_planner/trajectory.h"
#include "test_helpers.h"

namespace multi_arm_planner::core {
namespace {

std::vector<JointLimits> ur5Limits() { return test::defaultCell()->arms()[0].limits(); }

std::vector<Eigen::VectorXd> randomPath(std::mt19937& rng, int n) {
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::vector<Eigen::VectorXd> path;
  for (int i = 0; i < n; ++i) {
    Eigen::VectorXd q(6);
    for (int j = 0; j < 6; ++j) q[j] = u(rng);
    path.push_back(q);
  }
  return path;
}

TEST(Trajectory, TimeParameterizationNeverExceedsAnyLimit) {
  std::mt19937 rng(1);
  const auto limits = ur5Limits();
  for (int trial = 0; trial < 30; ++trial) {
    const Trajectory traj = timeParameterize(randomPath(rng, 2 + trial % 5), limits, 10.0);
    EXPECT_TRUE(traj.checkLimits(limits).empty()) << traj.checkLimits(limits);
    double qd[6], qdd[6];
    double peak = 0.0;
    for (double t = traj.startTime(); t <= traj.endTime(); t += 1e-3) {
      traj.sample(t, nullptr, qd, qdd);
      for (int j = 0; j < 6; ++j) {
        EXPECT_LE(std::abs(qd[j]), limits[j].velocity * (1 + 1e-9));
        EXPECT_LE(std::abs(qdd[j]), limits[j].acceleration * (1 + 1e-9));
        peak = std::max(peak, std::abs(qd[j]) / limits[j].velocity);
      }
    }
    EXPECT_GT(peak, 0.5);  // and it is not uselessly slow: some joint gets near its limit
  }
}

TEST(Trajectory, RestsAtBothEnds) {
  std::mt19937 rng(2);
  const Trajectory traj = timeParameterize(randomPath(rng, 3), ur5Limits(), 0.0);
  for (std::size_t i : {std::size_t(0), traj.size() - 1})
    for (int j = 0; j < 6; ++j) {
      EXPECT_EQ(traj.velocity(i)[j], 0.0);
      EXPECT_EQ(traj.acceleration(i)[j], 0.0);
    }
  EXPECT_EQ(traj.restPoints().front(), 0u);
  EXPECT_EQ(traj.restPoints().back(), traj.size() - 1);
  EXPECT_EQ(traj.restPoints().size(), 3u);  // one per waypoint
}

TEST(Trajectory, InterpolationMatchesThePointsAndIsSmoothBetweenThem) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Trajectory traj(2, 5.0);
  double t = 0.0;
  for (int i = 0; i < 8; ++i) {
    const double q[2] = {u(rng), u(rng)}, qd[2] = {u(rng), u(rng)}, qdd[2] = {u(rng), u(rng)};
    traj.addPoint(t, q, qd, qdd);
    t += 0.2 + 0.5 * (u(rng) + 1.0);
  }
  double q[2], qd[2], qdd[2], a[2], b[2], da[2], db[2], aa[2], ab[2];
  for (std::size_t i = 0; i < traj.size(); ++i) {
    traj.sample(traj.time(i), q, qd, qdd);
    for (int j = 0; j < 2; ++j) {
      EXPECT_NEAR(q[j], traj.position(i)[j], 1e-12);
      EXPECT_NEAR(qd[j], traj.velocity(i)[j], 1e-9);
      EXPECT_NEAR(qdd[j], traj.acceleration(i)[j], 1e-9);
    }
    if (i == 0 || i + 1 == traj.size()) continue;
    // Position, velocity and acceleration are continuous across an interior point.
    traj.sample(traj.time(i) - 1e-8, a, da, aa);
    traj.sample(traj.time(i) + 1e-8, b, db, ab);
    for (int j = 0; j < 2; ++j) {
      EXPECT_NEAR(a[j], b[j], 1e-6);
      EXPECT_NEAR(da[j], db[j], 1e-5);
      EXPECT_NEAR(aa[j], ab[j], 1e-4);
    }
  }
  // Before the start the first point holds, after the end the last.
  traj.sample(0.0, q, qd);
  EXPECT_EQ(q[0], traj.position(0)[0]);
  EXPECT_EQ(qd[0], 0.0);
  traj.sample(1e6, q);
  EXPECT_EQ(q[1], traj.position(traj.size() - 1)[1]);
}

// The interpolant of exact samples of a quintic is that quintic: densifying a trajectory changes nothing.
TEST(Trajectory, QuinticSplineReproducesAQuinticExactly) {
  const double c[6] = {0.3, -0.2, 0.5, 0.1, -0.05, 0.01};
  auto p = [&](double x, int d) {
    double v = 0.0;
    for (int i = d; i < 6; ++i) {
      double f = 1.0;
      for (int k = 0; k < d; ++k) f *= (i - k);
      v += f * c[i] * std::pow(x, i - d);
    }
    return v;
  };
  Trajectory traj(1);
  for (double x : {0.0, 1.3, 4.0}) {
    const double q = p(x, 0), qd = p(x, 1), qdd = p(x, 2);
    traj.addPoint(x, &q, &qd, &qdd);
  }
  double q;
  for (double x = 0.0; x <= 4.0; x += 0.01) {
    traj.sample(x, &q);
    EXPECT_NEAR(q, p(x, 0), 1e-9);
  }
}

TEST(Trajectory, SpeedBoundCoversEverySampledSpeed) {
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Trajectory traj(3);
    double t = 0.0;
    for (int i = 0; i < 5; ++i) {
      const double q[3] = {u(rng), u(rng), u(rng)}, qd[3] = {u(rng), u(rng), u(rng)}, qdd[3] = {u(rng), u(rng), u(rng)};
      traj.addPoint(t, q, qd, qdd);
      t += 0.3 + u(rng) * 0.2;
    }
    const double ta = traj.duration() * 0.2, tb = traj.duration() * 0.7;
    double bound[3], qd[3];
    traj.speedBound(ta, tb, bound);
    for (double x = ta; x <= tb; x += 1e-3) {
      traj.sample(x, nullptr, qd);
      for (int j = 0; j < 3; ++j) EXPECT_LE(std::abs(qd[j]), bound[j] + 1e-9);
    }
  }
}

TEST(Trajectory, RejectsBadPoints) {
  Trajectory traj(1);
  const double q = 0.0, nan = std::nan("");
  traj.addPoint(0.0, &q);
  EXPECT_THROW(traj.addPoint(0.0, &q), std::invalid_argument);
  EXPECT_THROW(traj.addPoint(-1.0, &q), std::invalid_argument);
  EXPECT_THROW(traj.addPoint(1.0, &nan), std::invalid_argument);
  EXPECT_THROW(traj.addPoint(nan, &q), std::invalid_argument);
}

TEST(Trajectory, SpliceReplacesAStretchAndRetimesTheRest) {
  const auto limits = ur5Limits();
  std::vector<Eigen::VectorXd> path(4, Eigen::VectorXd::Zero(6));
  path[1][0] = 0.5;
  path[2][0] = 1.0;
  path[3][0] = 1.5;
  const Trajectory naive = timeParameterize(path, limits, 100.0);
  const auto rest = naive.restPoints();
  ASSERT_EQ(rest.size(), 4u);
  // A slower replacement for waypoints 1 -> 2: wait 1 s, then move.
  Trajectory segment(6, naive.time(rest[1]));
  segment.addPoint(0.0, path[1].data());
  appendRestToRest(segment, path[1].data(), path[1].data(), 1.0);
  appendRestToRest(segment, path[1].data(), path[2].data(), 2.0);
  const Trajectory out = spliceRework(naive, rest[1], rest[2], segment);
  const double delay = segment.endTime() - naive.time(rest[2]);
  EXPECT_GT(delay, 0.0);
  EXPECT_NEAR(out.endTime(), naive.endTime() + delay, 1e-9);
  EXPECT_TRUE(out.checkLimits(limits).empty());
  double q[6];
  out.sample(naive.time(rest[1]) + 0.5, q);  // still waiting
  EXPECT_NEAR(q[0], 0.5, 1e-12);
  EXPECT_THROW(spliceRework(naive, rest[2], rest[1], segment), std::invalid_argument);
}

}  // namespace
}  // namespace multi_arm_planner::core
