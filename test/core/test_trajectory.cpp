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

// The one rest-to-rest profile: at rest at both ends, its peak speed where the type says, the minimum duration
// touching a limit, and a trajectory built by appendRestToRest equal to it at every instant.
TEST(RestToRest, IsTheMinimumJerkMoveAndTheAppendedTrajectoryIsIt) {
  std::mt19937 rng(7);
  const auto limits = ur5Limits();
  for (int trial = 0; trial < 20; ++trial) {
    const auto path = randomPath(rng, 2);
    const Eigen::VectorXd dq = path[1] - path[0];
    const double T = RestToRest::minimumDuration(dq.data(), limits);
    const RestToRest move(6, path[0].data(), path[1].data(), T);
    double q[6], qd[6], qdd[6], peak[6];
    move.state(0.0, q, qd, qdd);
    for (int j = 0; j < 6; ++j) EXPECT_EQ(q[j], path[0][j]);
    move.state(T, q, qd, qdd);
    for (int j = 0; j < 6; ++j) EXPECT_TRUE(q[j] == path[1][j] && qd[j] == 0.0 && qdd[j] == 0.0);
    // The peak speed (at mid-move) is what peakSpeed reports, and the binding joint's limit is reached.
    move.peakSpeed(peak);
    move.state(T / 2, q, qd, qdd);
    double binding = 0.0;
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR(std::abs(qd[j]), peak[j], 1e-12);
      binding = std::max({binding, peak[j] / limits[j].velocity});
    }
    Trajectory traj(6, 3.0);
    appendRestToRest(traj, path[0].data(), path[1].data(), T, 0.05);
    double bound[6];
    traj.speedBound(traj.startTime(), traj.endTime(), bound);
    for (int j = 0; j < 6; ++j) EXPECT_NEAR(bound[j], peak[j], 1e-9 * (1 + peak[j]));
    EXPECT_TRUE(traj.checkLimits(limits).empty());
    EXPECT_NEAR(traj.duration(), T, 1e-12);
    for (double t = -0.1; t <= T + 0.1; t += T / 997) {
      double qt[6], qdt[6];
      move.state(t, q, qd);
      traj.sample(traj.startTime() + t, qt, qdt);
      for (int j = 0; j < 6; ++j) {
        EXPECT_NEAR(qt[j], q[j], 1e-9);
        EXPECT_NEAR(qdt[j], qd[j], 1e-8);
      }
    }
    // A velocity, acceleration or jerk limit binds: the move is as fast as the limits allow.
    double accel = 0.0, jerk = 0.0;
    for (int j = 0; j < 6; ++j) {
      accel = std::max(accel, RestToRest::kPeakAccel * std::abs(dq[j]) / (T * T) / limits[j].acceleration);
      jerk = std::max(jerk, RestToRest::kPeakJerk * std::abs(dq[j]) / (T * T * T) / limits[j].jerk);
    }
    EXPECT_NEAR(std::max({binding, accel, jerk}), 1.0, 1e-9);
  }
  EXPECT_THROW(RestToRest(6, randomPath(rng, 1)[0].data(), randomPath(rng, 1)[0].data(), 0.0), std::invalid_argument);
}

// The SCurve on random moves: exact ends at rest, within every limit on the spline written from it (checked at
// the spline's extrema and by finite differences), some limit reached (nothing slower than needed), the spline
// equal to the profile at every instant, and a longer duration a uniform stretch.
TEST(SCurve, StaysWithinTheLimitsReachesOneAndIsWhatTheSplineExecutes) {
  std::mt19937 rng(11);
  const auto limits = ur5Limits();
  for (int trial = 0; trial < 40; ++trial) {
    auto path = randomPath(rng, 2);
    if (trial % 4 == 1) path[1] = path[0] + (path[1] - path[0]) * 1e-3;  // short moves: jerk-limited
    const Eigen::VectorXd dq = path[1] - path[0];
    const SCurve move(path[0].data(), path[1].data(), limits);
    const double T = move.duration();
    EXPECT_NEAR(T, SCurve::minimumDuration(dq.data(), limits), 1e-12);
    double q[6], qd[6], qdd[6];
    move.state(0.0, q, qd, qdd);
    for (int j = 0; j < 6; ++j) EXPECT_TRUE(q[j] == path[0][j] && qd[j] == 0.0 && qdd[j] == 0.0);
    move.state(T, q, qd, qdd);
    for (int j = 0; j < 6; ++j) EXPECT_TRUE(q[j] == path[1][j] && qd[j] == 0.0 && qdd[j] == 0.0);
    Trajectory traj(6, 2.0);
    EXPECT_NEAR(appendSCurve(traj, path[0].data(), path[1].data(), limits), T, 1e-15);
    EXPECT_TRUE(traj.checkLimits(limits, 1e-9).empty()) << traj.checkLimits(limits, 1e-9);
    EXPECT_NEAR(traj.duration(), T, 1e-12);
    // Finite differences of the sampled spline: the limits hold and one of them is reached (within the
    // differences' own error).
    const double h = std::min(1e-3, T / 200);
    double reached = 0.0, prev[6];
    for (int k = 0; k * h <= T + 1e-12; ++k) {
      double qt[6], qdt[6], qddt[6];
      move.state(k * h, q, qd, qdd);
      traj.sample(traj.startTime() + k * h, qt, qdt, qddt);
      for (int j = 0; j < 6; ++j) {
        EXPECT_NEAR(qt[j], q[j], 1e-9);
        EXPECT_NEAR(qdt[j], qd[j], 1e-7);
        EXPECT_NEAR(qddt[j], qdd[j], 1e-5);
        EXPECT_LE(std::abs(qd[j]), limits[j].velocity * (1 + 1e-9));
        EXPECT_LE(std::abs(qdd[j]), limits[j].acceleration * (1 + 1e-9));
        reached = std::max({reached, std::abs(qd[j]) / limits[j].velocity, std::abs(qdd[j]) / limits[j].acceleration});
        if (k >= 1) {
          const double jerk = std::abs(qdd[j] - prev[j]) / h;
          EXPECT_LE(jerk, limits[j].jerk * (1 + 1e-6));
          reached = std::max(reached, jerk / limits[j].jerk);
        }
        prev[j] = qdd[j];
      }
    }
    EXPECT_GT(reached, 0.97) << "trial " << trial << ": no limit is approached";
    // Stretched: 1.5 times as long, the same path, slower.
    const SCurve slow(path[0].data(), path[1].data(), limits, 1.5 * T);
    move.state(T / 3, q);
    double qs[6];
    slow.state(T / 2, qs);
    for (int j = 0; j < 6; ++j) EXPECT_NEAR(qs[j], q[j], 1e-12);
    EXPECT_THROW(SCurve(path[0].data(), path[1].data(), limits, 0.9 * T), std::invalid_argument);
  }
  const Eigen::VectorXd q0 = randomPath(rng, 1)[0];
  EXPECT_EQ(SCurve(q0.data(), q0.data(), limits).duration(), 0.0);
}

// Textbook cases of one joint (v = 1, a = 1, j = 1 unless said): every phase (T = D/v + v/a + a/j), no cruise
// (T = a/j + sqrt(a^2/j^2 + 4D/a)), jerk only (T = (32 D / j)^(1/3)).
TEST(SCurve, OneJointTakesTheTextbookTime) {
  auto one = [](double v, double a, double j) {
    JointLimits l;
    l.velocity = v, l.acceleration = a, l.jerk = j;
    return std::vector<JointLimits>{l};
  };
  auto duration = [](double d, const std::vector<JointLimits>& l) { return SCurve::minimumDuration(&d, l); };
  // (the limits are kept with a margin of 1e-5 of themselves: durations up to ~1e-5 longer)
  EXPECT_NEAR(duration(10.0, one(1, 1, 1)) / 12.0, 1.0 + 0.5e-5, 0.6e-5);
  EXPECT_NEAR(duration(-10.0, one(1, 1, 1)) / 12.0, 1.0 + 0.5e-5, 0.6e-5);
  EXPECT_NEAR(duration(3.0, one(10, 1, 1)) / (1.0 + std::sqrt(1.0 + 12.0)), 1.0 + 0.5e-5, 0.6e-5);
  EXPECT_NEAR(duration(1.0, one(10, 10, 1)) / std::cbrt(32.0), 1.0 + 0.5e-5, 0.6e-5);
}

// The one validator of trajectory messages: a good message in its joint order, and each malformed one refused with
// a message saying what is wrong.
TEST(TrajectoryFromMessage, AcceptsAGoodMessageAndSaysWhatIsWrongWithABadOne) {
  const std::vector<std::string> names{"a", "b"};
  const std::vector<TrajectoryMsgPoint> good{{0.0, {0.0, 1.0}, {}, {}}, {0.5, {0.5, 1.0}, {1.0, 0.0}, {}},
                                             {1.0, {1.0, 0.0}, {}, {0.0, 2.0}}};
  const Trajectory t = trajectoryFromMessage(names, good, 7.0);
  ASSERT_EQ(t.size(), 3u);
  EXPECT_EQ(t.startTime(), 7.0);
  EXPECT_EQ(t.timeFromStart(1), 0.5);
  EXPECT_EQ(t.position(2)[1], 0.0);
  EXPECT_EQ(t.velocity(1)[0], 1.0);  // point by point: given ones kept, empty ones zeros
  EXPECT_EQ(t.velocity(0)[0], 0.0);
  EXPECT_EQ(t.acceleration(2)[1], 2.0);
  const std::vector<JointLimits> limits{{-1.0, 1.0, 1.0, 1.0}, {-1.0, 1.0, 1.0, 1.0}};
  EXPECT_EQ(trajectoryFromMessage(names, good, 0.0, limits).size(), 3u);  // 1.0 is within [-1, 1]
  const double nan = std::nan(""), inf = INFINITY;
  struct Bad {
    std::vector<std::string> names;
    std::vector<TrajectoryMsgPoint> points;
    double start;
    std::vector<JointLimits> limits;
    std::string says;
  };
  const std::vector<Bad> cases = {
      {{}, good, 0.0, {}, "trajectory has no joint names"},
      {{"a", ""}, good, 0.0, {}, "joint name 1 is empty"},
      {{"a", "a"}, good, 0.0, {}, "joint 'a' appears twice"},
      {names, {}, 0.0, {}, "trajectory has no points"},
      {names, good, nan, {}, "start_time (header.stamp) is not finite"},
      {names, {{0.0, {0.0}, {}, {}}}, 0.0, {}, "point 0: 1 positions for 2 joints"},
      {names, {{0.0, {0.0, 0.0}, {0.0}, {}}}, 0.0, {}, "point 0: 1 velocities for 2 joints"},
      {names, {{0.0, {0.0, 0.0}, {}, {0, 0, 0}}}, 0.0, {}, "point 0: 3 accelerations for 2 joints"},
      {names, {{0.0, {0.0, nan}, {}, {}}}, 0.0, {}, "point 0: joint b is not finite"},
      {names, {{0.0, {0.0, 0.0}, {inf, 0.0}, {}}}, 0.0, {}, "point 0: joint a is not finite"},
      {names, {{-0.1, {0.0, 0.0}, {}, {}}}, 0.0, {}, "point 0: time_from_start is negative"},
      {names, {{nan, {0.0, 0.0}, {}, {}}}, 0.0, {}, "point 0: time_from_start is not finite"},
      {names, {good[0], good[1], {0.5, {0.0, 0.0}, {}, {}}}, 0.0, {}, "point 2: time_from_start 0.500000 s does not"},
      {names, {{0.0, {0.0, 1.5}, {}, {}}}, 0.0, limits, "point 0: joint b = 1.500000 is outside its limits"},
      {names, good, 0.0, {limits[0]}, "limits for 1 joints, 2 joint names"},
  };
  for (const Bad& c : cases) {
    try {
      trajectoryFromMessage(c.names, c.points, c.start, c.limits);
      ADD_FAILURE() << "accepted; expected: " << c.says;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what() << " / expected: " << c.says;
    }
  }
  try {
    trajectoryFromMessage(names, {{0.0, {0.0}, {}, {}}}, 0.0, {}, "trajectory of left_arm");
    ADD_FAILURE();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "trajectory of left_arm, point 0: 1 positions for 2 joints");
  }
}

}  // namespace
}  // namespace multi_arm_planner::core
