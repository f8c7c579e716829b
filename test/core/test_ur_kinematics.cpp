#include "multi_arm_planner/ur_kinematics.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace multi_arm_planner::core {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

constexpr double kPi = 3.14159265358979323846;
constexpr double kPoseTolerance = 1e-9;
constexpr double kJointTolerance = 1e-7;

UrParameters ur10() {
  UrParameters p;
  p.d1 = 0.1273;
  p.a2 = -0.612;
  p.a3 = -0.5723;
  p.d4 = 0.163941;
  p.d5 = 0.1157;
  p.d6 = 0.0922;
  return p;
}

double angleDistance(double a, double b) { return std::abs(std::remainder(a - b, 2.0 * kPi)); }

double jointDistance(const Vector6d& a, const Vector6d& b) {
  double worst = 0.0;
  for (int i = 0; i < 6; ++i) worst = std::max(worst, angleDistance(a[i], b[i]));
  return worst;
}

double positionError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.translation() - b.translation()).norm();
}

double rotationError(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return (a.linear().transpose() * b.linear() - Eigen::Matrix3d::Identity()).norm();
}

// Checks the properties every returned solution must have; counts as failure via gtest expectations.
void expectValidSolutions(const UrKinematics& kin, const Eigen::Isometry3d& pose,
                          const std::vector<Vector6d>& solutions) {
  EXPECT_LE(solutions.size(), 8u);
  for (const Vector6d& sol : solutions) {
    for (int i = 0; i < 6; ++i) {
      ASSERT_TRUE(std::isfinite(sol[i]));
      EXPECT_GT(sol[i], -kPi);
      EXPECT_LE(sol[i], kPi);
    }
    const Eigen::Isometry3d f = kin.forward(sol.data());
    EXPECT_LE(positionError(f, pose), kPoseTolerance);
    EXPECT_LE(rotationError(f, pose), kPoseTolerance);
  }
  for (std::size_t i = 0; i < solutions.size(); ++i) {
    for (std::size_t j = i + 1; j < solutions.size(); ++j) EXPECT_GT(jointDistance(solutions[i], solutions[j]), 1e-6);
  }
}

bool containsSolution(const std::vector<Vector6d>& solutions, const Vector6d& q, double tolerance) {
  for (const Vector6d& sol : solutions) {
    if (jointDistance(sol, q) <= tolerance) return true;
  }
  return false;
}

void expectPose(const Eigen::Isometry3d& pose, const Eigen::Vector3d& p, const Eigen::Matrix3d& r) {
  EXPECT_LT((pose.translation() - p).norm(), 1e-12) << pose.translation().transpose();
  EXPECT_LT((pose.linear() - r).norm(), 1e-12) << "\n" << pose.linear();
}

// Hand derivation at q = 0: T1 = Tz(d1) Rx(pi/2) turns z1 to -y, so T2, T3 shift by a2 + a3 along x,
// T4 shifts d4 along -y and turns z4 to -z, T5 shifts d5 down and turns z5 back to -y, T6 shifts d6 along -y.
TEST(UrKinematics, ForwardAtZero) {
  const UrParameters p;
  const UrKinematics kin(p);
  const double q[6] = {0, 0, 0, 0, 0, 0};
  Eigen::Matrix3d r;
  r << 1, 0, 0, 0, 0, -1, 0, 1, 0;  // Rx(pi/2)
  expectPose(kin.forward(q), Eigen::Vector3d(p.a2 + p.a3, -(p.d4 + p.d6), p.d1 - p.d5), r);
  expectPose(kin.forward(q), Eigen::Vector3d(-0.81725, -0.19145, -0.005491), r);
}

// Each case rotates the q = 0 arm rigidly about one joint axis (z_{i-1} through origin_{i-1}).
TEST(UrKinematics, ForwardHandComputed) {
  const UrParameters p;
  const UrKinematics kin(p);
  {
    // Joint 1 by pi/2 about +z: (x, y) -> (-y, x).
    const double q[6] = {kPi / 2, 0, 0, 0, 0, 0};
    Eigen::Matrix3d r;
    r << 0, 0, 1, 1, 0, 0, 0, 1, 0;  // Rz(pi/2) Rx(pi/2)
    expectPose(kin.forward(q), Eigen::Vector3d(0.19145, -0.81725, -0.005491), r);
  }
  {
    // Joint 2 by -pi/2 about z1 = -y through (0, 0, d1), i.e. Ry(pi/2): arm straight up.
    const double q[6] = {0, -kPi / 2, 0, 0, 0, 0};
    Eigen::Matrix3d r;
    r << 0, 1, 0, 0, 0, -1, -1, 0, 0;  // Ry(pi/2) Rx(pi/2)
    expectPose(kin.forward(q), Eigen::Vector3d(-p.d5, -(p.d4 + p.d6), p.d1 - (p.a2 + p.a3)), r);
    expectPose(kin.forward(q), Eigen::Vector3d(-0.09465, -0.19145, 0.906409), r);
  }
  {
    // Joint 5 by pi/2 about z4 = -z through origin 4 = (a2 + a3, -d4, d1): the flange now points along -x.
    const double q[6] = {0, 0, 0, 0, kPi / 2, 0};
    Eigen::Matrix3d r;
    r << 0, 0, -1, -1, 0, 0, 0, 1, 0;  // Rz(-pi/2) Rx(pi/2)
    expectPose(kin.forward(q), Eigen::Vector3d(-0.89955, -0.10915, -0.005491), r);
  }
}

// Round trip on uniformly random configurations: the generating q is among the solutions and every solution
// is exact. No solution count is required here: near the outer reach the other shoulder/wrist branches move
// the joint-4 origin by up to 2 d5 and often genuinely leave the workspace (about a quarter of these UR5 poses
// have 2, 4 or 6 solutions; CompleteAgainstNumericIk shows no solution is missed).
void roundTrip(const UrParameters& params, int samples, unsigned seed) {
  const UrKinematics kin(params);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  int missing = 0;
  for (int k = 0; k < samples; ++k) {
    Vector6d q;
    for (int i = 0; i < 6; ++i) q[i] = angle(rng);
    const Eigen::Isometry3d pose = kin.forward(q.data());
    const std::vector<Vector6d> solutions = kin.inverse(pose);
    expectValidSolutions(kin, pose, solutions);
    if (!containsSolution(solutions, q, kJointTolerance)) {
      ++missing;
      ADD_FAILURE() << "q = " << q.transpose() << " not recovered, " << solutions.size() << " solutions";
    }
  }
  EXPECT_EQ(missing, 0);
}

TEST(UrKinematics, RoundTripUr5) { roundTrip(UrParameters(), 2000, 42); }

TEST(UrKinematics, RoundTripUr10) { roundTrip(ur10(), 500, 7); }

// In frame 1's plane the wrist centre is at distance rho from the shoulder for both shoulder branches, and
// origin 4 = wrist centre - d5 z4 with z4 a unit vector in that plane. So when [rho - d5, rho + d5] lies
// inside the elbow's reach annulus every one of the 8 branches has a real solution.
TEST(UrKinematics, EightSolutionsInsideWorkspace) {
  const UrParameters p;
  const UrKinematics kin(p);
  const double reach_min = std::abs(std::abs(p.a2) - std::abs(p.a3)), reach_max = std::abs(p.a2) + std::abs(p.a3);
  const double margin = 1e-3;
  std::mt19937 rng(123);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  int tested = 0, eight = 0;
  while (tested < 2000) {
    Vector6d q;
    for (int i = 0; i < 6; ++i) q[i] = angle(rng);
    const Eigen::Isometry3d pose = kin.forward(q.data());
    const Eigen::Vector3d wrist = pose.translation() - p.d6 * pose.linear().col(2);
    const double rho = std::sqrt(wrist.head<2>().squaredNorm() - p.d4 * p.d4 + std::pow(wrist.z() - p.d1, 2));
    if (rho - p.d5 < reach_min + margin || rho + p.d5 > reach_max - margin) continue;
    ++tested;
    const std::vector<Vector6d> solutions = kin.inverse(pose);
    expectValidSolutions(kin, pose, solutions);
    if (solutions.size() == 8) ++eight;
  }
  EXPECT_GE(eight, tested * 99 / 100) << eight << " of " << tested << " poses with 8 solutions";
}

// Independent solver for the completeness check: damped Newton with a central-difference Jacobian of forward().
bool numericIk(const UrKinematics& kin, const Eigen::Isometry3d& target, Vector6d& q) {
  const auto error = [&](const Vector6d& x) {
    const Eigen::Isometry3d f = kin.forward(x.data());
    Vector6d e;
    e << f.translation() - target.translation(),
        0.5 * (target.linear().col(0).cross(f.linear().col(0)) + target.linear().col(1).cross(f.linear().col(1)) +
               target.linear().col(2).cross(f.linear().col(2)));
    return e;
  };
  for (int iter = 0; iter < 60; ++iter) {
    const Vector6d e = error(q);
    if (e.norm() < 1e-13) break;
    Eigen::Matrix<double, 6, 6> jac;
    for (int i = 0; i < 6; ++i) {
      const double h = 1e-7;
      Vector6d plus = q;
      plus[i] += h;
      jac.col(i) = (error(plus) - e) / h;
    }
    Vector6d step = -(jac.transpose() * jac + 1e-10 * Eigen::Matrix<double, 6, 6>::Identity())
                         .ldlt()
                         .solve(jac.transpose() * e);
    if (step.norm() > 0.4) step *= 0.4 / step.norm();  // stay in Newton's basin instead of jumping branches
    q += step;
  }
  for (int i = 0; i < 6; ++i) q[i] = std::remainder(q[i], 2.0 * kPi);
  const Eigen::Isometry3d f = kin.forward(q.data());
  return positionError(f, target) < 1e-10 && rotationError(f, target) < 1e-10;
}

// Every solution a numeric solver finds from random seeds must be among the closed-form ones, including for
// poses with fewer than 8 solutions.
TEST(UrKinematics, CompleteAgainstNumericIk) {
  const UrKinematics kin{UrParameters()};
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  int analytic_total = 0, numeric_found = 0, fewer_than_eight = 0;
  for (int k = 0; k < 20; ++k) {
    Vector6d q;
    for (int i = 0; i < 6; ++i) q[i] = angle(rng);
    const Eigen::Isometry3d pose = kin.forward(q.data());
    const std::vector<Vector6d> solutions = kin.inverse(pose);
    analytic_total += static_cast<int>(solutions.size());
    if (solutions.size() < 8) ++fewer_than_eight;
    std::vector<Vector6d> found;
    for (int seed = 0; seed < 120; ++seed) {
      Vector6d x;
      for (int i = 0; i < 6; ++i) x[i] = angle(rng);
      if (!numericIk(kin, pose, x)) continue;
      EXPECT_TRUE(containsSolution(solutions, x, 1e-6)) << "numeric solution " << x.transpose() << " missing";
      if (!containsSolution(found, x, 1e-6)) found.push_back(x);
    }
    numeric_found += static_cast<int>(found.size());
  }
  // The check only has teeth if the numeric search reaches most branches, including poses with < 8 solutions.
  EXPECT_GE(numeric_found, analytic_total * 4 / 5) << numeric_found << " of " << analytic_total;
  EXPECT_GT(fewer_than_eight, 0);
}

TEST(UrKinematics, OutOfReachHasNoSolution) {
  const UrKinematics kin{UrParameters()};
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() << 2.0, 0.0, 0.3;
  EXPECT_TRUE(kin.inverse(pose).empty());
  pose.translation() << 0.0, -1.5, 1.2;
  EXPECT_TRUE(kin.inverse(pose).empty());
}

// Wrist centre on the base z axis: it must be d4 away from that axis, so nothing is reachable.
TEST(UrKinematics, WristCentreOnBaseAxisHasNoSolution) {
  const UrParameters p;
  const UrKinematics kin(p);
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() << 0.0, 0.0, 0.5 + p.d6;  // tool z = +z, so the wrist centre is (0, 0, 0.5)
  EXPECT_TRUE(kin.inverse(pose).empty());
}

// sin(q5) = 0 aligns joint 6 with joints 2-4; q6 is then set to 0 and joints 2-4 absorb the rotation. The
// other shoulder branch is not singular and keeps its two wrist solutions.
TEST(UrKinematics, WristSingularity) {
  const UrKinematics kin{UrParameters()};
  for (const double q5 : {0.0, 1e-12, kPi}) {
    const Vector6d q = (Vector6d() << 0.7, -1.1, 1.3, 0.4, q5, -0.9).finished();
    const Eigen::Isometry3d pose = kin.forward(q.data());
    const std::vector<Vector6d> solutions = kin.inverse(pose);
    expectValidSolutions(kin, pose, solutions);
    EXPECT_EQ(solutions.size(), 6u) << "q5 = " << q5;
    int singular_branch = 0;
    for (const Vector6d& sol : solutions) {
      if (angleDistance(sol[0], q[0]) > 1e-9) continue;
      ++singular_branch;
      EXPECT_LT(angleDistance(sol[4], q5), 1e-9);
      EXPECT_NEAR(sol[5], 0.0, 1e-9);  // exactly 0 unless refinement nudged it
    }
    EXPECT_EQ(singular_branch, 2) << "q5 = " << q5;
  }
}

// Wrist centre exactly d4 from the base axis (shoulder singularity): the two shoulder branches merge.
TEST(UrKinematics, ShoulderSingularity) {
  const UrParameters p;
  const UrKinematics kin(p);
  // Origin 5 sits on frame 1's y axis when a2 c2 + a3 c23 = 0 and sin(q2 + q3 + q4) = 0.
  const double q3 = 1.2;
  const double q2 = kPi / 2 - std::atan2(p.a3 * std::sin(q3), p.a2 + p.a3 * std::cos(q3));
  const Vector6d q = (Vector6d() << 0.3, q2, q3, -q2 - q3, 0.7, -0.4).finished();
  const Eigen::Isometry3d pose = kin.forward(q.data());
  const Eigen::Vector3d wrist = pose.translation() - p.d6 * pose.linear().col(2);
  ASSERT_NEAR(wrist.head<2>().norm(), p.d4, 1e-15);
  const std::vector<Vector6d> solutions = kin.inverse(pose);
  expectValidSolutions(kin, pose, solutions);
  EXPECT_TRUE(containsSolution(solutions, q, kJointTolerance));
  EXPECT_EQ(solutions.size(), 4u);
}

// Arm stretched (q3 = 0): the two elbow branches of that wrist branch merge.
TEST(UrKinematics, ElbowSingularity) {
  const UrKinematics kin{UrParameters()};
  const Vector6d q = (Vector6d() << -0.5, -1.2, 0.0, 0.8, 1.1, 2.0).finished();
  const Eigen::Isometry3d pose = kin.forward(q.data());
  const std::vector<Vector6d> solutions = kin.inverse(pose);
  expectValidSolutions(kin, pose, solutions);
  EXPECT_TRUE(containsSolution(solutions, q, kJointTolerance));
  EXPECT_LT(solutions.size(), 8u);
}

TEST(UrKinematics, NonFinitePoseHasNoSolution) {
  const UrKinematics kin{UrParameters()};
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.translation() << std::nan(""), 0.1, 0.2;
  EXPECT_TRUE(kin.inverse(pose).empty());
}

}  // namespace
}  // namespace multi_arm_planner::core
