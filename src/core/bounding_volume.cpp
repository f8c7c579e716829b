#include "multi_arm_planner/bounding_volume.h"

#include <algorithm>
#include <cmath>

namespace multi_arm_planner::core {

BoundingCapsule BoundingCapsule::of(const Shape& shape) {
  BoundingCapsule c;
  switch (shape.type) {
    case Shape::Type::Sphere:
      c = {true, 0.0, shape.radius};
      break;
    case Shape::Type::Capsule:
      c = {true, 0.5 * shape.length, shape.radius};
      break;
    case Shape::Type::Cylinder:  // the capsule of the same radius and straight length contains the cylinder
      c = {true, 0.5 * shape.length, shape.radius, true};
      break;
    case Shape::Type::Box:
      break;
    case Shape::Type::Mesh: {
      const Capsule& m = shape.mesh->bounding_capsule;
      c = {true, 0.5 * m.length, m.radius, false, true, m.pose};
      break;
    }
  }
  return c;
}

// Closest points of two segments, clamping the unconstrained solution to the unit square (Ericson,
// Real-Time Collision Detection, 5.1.9).
void segmentClosestPoints(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                          const Eigen::Vector3d& q1, Eigen::Vector3d* on_p, Eigen::Vector3d* on_q) {
  constexpr double kEps = 1e-15;
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  double s = 0.0, t = 0.0;
  if (a <= kEps && e <= kEps) {
    // two points
  } else if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2), denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;  // parallel: any s, fixed below
      t = (b * s + f) / e;
      if (t < 0.0) {
        t = 0.0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1.0) {
        t = 1.0;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  *on_p = p0 + s * d1;
  *on_q = q0 + t * d2;
}

double segmentDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                       const Eigen::Vector3d& q1) {
  Eigen::Vector3d a, b;
  segmentClosestPoints(p0, p1, q0, q1, &a, &b);
  return (a - b).norm();
}

double pointBoxDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& h) {
  return (p.cwiseAbs() - h).cwiseMax(0.0).norm();
}

double pointCylinderDistance(const Eigen::Vector3d& p, double radius, double half_length) {
  // sqrt, not hypot: lengths of metres cannot overflow, and hypot was 8% of a static Rework's profile.
  const double radial = std::max(std::sqrt(p.x() * p.x() + p.y() * p.y()) - radius, 0.0);
  const double axial = std::max(std::abs(p.z()) - half_length, 0.0);
  return std::sqrt(radial * radial + axial * axial);
}

namespace {

// The distance from a point moving along a segment to a convex set is convex in the segment parameter: golden
// section search finds its minimum. The result is exact to ~1e-9 of the segment's length; the returned value is
// lowered by that much so it stays a lower bound.
template <typename PointDistance>
double segmentConvexDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const PointDistance& distance) {
  const Eigen::Vector3d d = p1 - p0;
  const double len = d.norm();
  auto f = [&](double t) { return distance(Eigen::Vector3d(p0 + t * d)); };
  if (len < 1e-12) return f(0.0);
  constexpr double kInvPhi = 0.6180339887498949;
  double a = 0.0, b = 1.0, c = b - kInvPhi * (b - a), e = a + kInvPhi * (b - a);
  double fc = f(c), fe = f(e);
  while ((b - a) * len > 1e-9) {
    if (fc < fe) {
      b = e;
      e = c;
      fe = fc;
      c = b - kInvPhi * (b - a);
      fc = f(c);
    } else {
      a = c;
      c = e;
      fc = fe;
      e = a + kInvPhi * (b - a);
      fe = f(e);
    }
  }
  return std::max(0.0, std::min({f(0.0), f(1.0), fc, fe}) - 1e-9);
}

}  // namespace

double segmentBoxDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& h) {
  return segmentConvexDistance(p0, p1, [&](const Eigen::Vector3d& p) { return pointBoxDistance(p, h); });
}

double segmentCylinderDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, double radius,
                               double half_length) {
  return segmentConvexDistance(
      p0, p1, [&](const Eigen::Vector3d& p) { return pointCylinderDistance(p, radius, half_length); });
}

}  // namespace multi_arm_planner::core
