#pragma once
/// \file Cheap conservative bounds used before the narrow phase: bounding capsules (exact for capsules and
/// spheres, enclosing for cylinders), point-to-box and point-to-cylinder distance. A bound may only say "farther
/// than", never "touching": every reported contact still comes from a collision backend.

#include <Eigen/Geometry>

#include "multi_arm_planner/shape.h"

namespace multi_arm_planner::core {

/// \brief A capsule around a shape: the segment from -half_length to +half_length along the local z of `pose` (in
/// the shape's frame: the identity but for meshes), swept by radius. Exact for spheres and capsules, encloses
/// cylinders and meshes (Mesh::bounding_capsule); boxes get none (has_capsule false).
struct BoundingCapsule {
  bool has_capsule = false;
  double half_length = 0.0;
  double radius = 0.0;
  bool is_cylinder = false;  ///< the shape is the cylinder of this radius and half length, not the capsule
  bool offset = false;       ///< pose is not the identity
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  static BoundingCapsule of(const Shape& shape);
};

/// \brief The closest points of segments [p0, p1] and [q0, q1] (robust for parallel and degenerate segments).
void segmentClosestPoints(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                          const Eigen::Vector3d& q1, Eigen::Vector3d* on_p, Eigen::Vector3d* on_q);

/// \brief Distance between segments [p0, p1] and [q0, q1] (robust for parallel and degenerate segments).
double segmentDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& q0,
                       const Eigen::Vector3d& q1);

/// \brief Distance from a point to an axis-aligned box centred at the origin with the given half extents
/// (0 inside).
double pointBoxDistance(const Eigen::Vector3d& p, const Eigen::Vector3d& half_extents);

/// \brief Lower bound (within 1e-9 m of exact) on the distance from segment [p0, p1] to the same box.
double segmentBoxDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& half_extents);

/// \brief Distance from a point to the solid cylinder of `radius` around the z axis, z within +-half_length (0
/// inside).
double pointCylinderDistance(const Eigen::Vector3d& p, double radius, double half_length);

/// \brief Lower bound (within 1e-9 m of exact) on the distance from segment [p0, p1] to the same cylinder.
double segmentCylinderDistance(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, double radius,
                               double half_length);

}  // namespace multi_arm_planner::core
