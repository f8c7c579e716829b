// The conservative bounds in front of the narrow phase must never overestimate a distance.
#include <gtest/gtest.h>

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

TEST(BoundingVolume, CapsulesEncloseTheirShapes) {
  EXPECT_TRUE(BoundingCapsule::of(Shape::sphere(0.2)).has_capsule);
  EXPECT_EQ(BoundingCapsule::of(Shape::sphere(0.2)).half_length, 0.0);
  const BoundingCapsule c = BoundingCapsule::of(Shape::cylinder(0.1, 0.4));
  EXPECT_EQ(c.half_length, 0.2);
  EXPECT_EQ(c.radius, 0.1);
  EXPECT_FALSE(BoundingCapsule::of(Shape::box(1, 1, 1)).has_capsule);
}

}  // namespace
}  // namespace multi_arm_planner::core
