// The conservative bounds in front of the narrow phase must never overestimate a distance.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "multi_arm_planner/bounding_volume.h"

namespace multi_arm_planner::core {
namespace {

TEST(BoundingVolume, SegmentDistanceMatchesDenseSampling) {
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto v = [&] { return Eigen::Vector3d(u(rng), u(rng), u(rng)); };
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Vector3d p0 = v(), p1 = trial % 10 == 0 ? p0 : v(), q0 = v();
    const Eigen::Vector3d q1 = trial % 7 == 0 ? q0 + (p1 - p0) : v();  // degenerate and parallel cases too
    double best = 1e9;
    for (int i = 0; i <= 200; ++i)
      for (int k = 0; k <= 200; ++k)
        best = std::min(best, ((p0 + (p1 - p0) * (i / 200.0)) - (q0 + (q1 - q0) * (k / 200.0))).norm());
    const double d = segmentDistance(p0, p1, q0, q1);
    EXPECT_LE(d, best + 1e-12);        // never above a sampled distance
    EXPECT_GE(d, best - 0.02);         // and the samples are 1/200 of a segment apart
  }
}

TEST(BoundingVolume, PointBoxDistance) {
  const Eigen::Vector3d h(0.5, 1.0, 2.0);
  EXPECT_EQ(pointBoxDistance(Eigen::Vector3d(0.1, -0.2, 1.0), h), 0.0);
  EXPECT_NEAR(pointBoxDistance(Eigen::Vector3d(1.5, 0, 0), h), 1.0, 1e-15);
  EXPECT_NEAR(pointBoxDistance(Eigen::Vector3d(-1.5, -2.0, 0), h), std::sqrt(2.0), 1e-15);
}

TEST(BoundingVolume, SegmentBoxDistanceIsALowerBoundAndTight) {
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  const Eigen::Vector3d h(0.5, 0.3, 0.1);
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Vector3d p0(u(rng), u(rng), u(rng)), p1(u(rng), u(rng), u(rng));
    double best = 1e9;
    for (int i = 0; i <= 2000; ++i) best = std::min(best, pointBoxDistance(p0 + (p1 - p0) * (i / 2000.0), h));
    const double d = segmentBoxDistance(p0, p1, h);
    EXPECT_LE(d, best + 1e-12);
    EXPECT_GE(d, best - 0.005);  // samples 1/2000 of a segment apart
  }
}

// The oracle: the nearest of points spread over the cylinder's surface (caps and side), 0 strictly inside.
double sampledCylinderDistance(const Eigen::Vector3d& p, double r, double h) {
  if (std::hypot(p.x(), p.y()) < r && std::abs(p.z()) < h) return 0.0;
  double best = 1e9;
  constexpr int kAround = 360, kAlong = 100, kRings = 50;
  for (int i = 0; i < kAround; ++i) {
    const double a = 2.0 * M_PI * i / kAround, c = std::cos(a), s = std::sin(a);
    for (int k = 0; k <= kAlong; ++k)  // the side
      best = std::min(best, (p - Eigen::Vector3d(r * c, r * s, -h + 2.0 * h * k / kAlong)).norm());
    for (int k = 0; k <= kRings; ++k)  // both caps
      for (const double z : {-h, h})
        best = std::min(best, (p - Eigen::Vector3d(r * k / kRings * c, r * k / kRings * s, z)).norm());
  }
  return best;
}

TEST(BoundingVolume, PointCylinderDistanceMatchesItsSurface) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  const double r = 0.045, h = 0.02;  // the UR5 wrist_3 link's cylinder
  int inside = 0;
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::Vector3d p(u(rng), u(rng), u(rng));
    if (trial % 4 == 0) p = p.cwiseProduct(Eigen::Vector3d(r, r, h)) / 0.3;  // within the cylinder's box
    const double d = pointCylinderDistance(p, r, h), oracle = sampledCylinderDistance(p, r, h);
    inside += d == 0.0;
    EXPECT_LE(d, oracle + 1e-12);
    EXPECT_GE(d, oracle - 0.0005);  // surface samples are under 1 mm apart
  }
  EXPECT_GT(inside, 0);
}

TEST(BoundingVolume, SegmentCylinderDistanceIsALowerBoundAndTight) {
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> u(-0.4, 0.4);
  const double r = 0.075, h = 0.015;  // the UR5 base link's cylinder
  int touching = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Vector3d p0(u(rng), u(rng), u(rng));
    const Eigen::Vector3d p1 = trial % 10 == 0 ? p0 : Eigen::Vector3d(u(rng), u(rng), u(rng));
    double best = 1e9;
    for (int i = 0; i <= 2000; ++i) best = std::min(best, pointCylinderDistance(p0 + (p1 - p0) * (i / 2000.0), r, h));
    const double d = segmentCylinderDistance(p0, p1, r, h);
    touching += d == 0.0;
    EXPECT_LE(d, best + 1e-12);
    EXPECT_GE(d, best - 0.001);  // samples 1/2000 of a segment apart
  }
  EXPECT_GT(touching, 0);
}

TEST(BoundingVolume, CapsulesEncloseTheirShapes) {
  EXPECT_TRUE(BoundingCapsule::of(Shape::sphere(0.2)).has_capsule);
  EXPECT_EQ(BoundingCapsule::of(Shape::sphere(0.2)).half_length, 0.0);
  const BoundingCapsule c = BoundingCapsule::of(Shape::cylinder(0.1, 0.4));
  EXPECT_EQ(c.half_length, 0.2);
  EXPECT_EQ(c.radius, 0.1);
  EXPECT_TRUE(c.is_cylinder);
  EXPECT_FALSE(BoundingCapsule::of(Shape::capsule(0.1, 0.4)).is_cylinder);
  EXPECT_FALSE(BoundingCapsule::of(Shape::box(1, 1, 1)).has_capsule);
}

}  // namespace
}  // namespace multi_arm_planner::core
