#pragma once
/// \file Collision primitives shared by the robot links and the environment.

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

#include "multi_arm_planner/mesh.h"

namespace multi_arm_planner::core {

/// \brief A convex primitive or a triangle mesh in its own frame. Cylinders and capsules lie along local z, centred
/// at the origin.
struct Shape {
  enum class Type { Box, Sphere, Cylinder, Capsule, Mesh };
  Type type = Type::Sphere;
  Eigen::Vector3d box_size = Eigen::Vector3d::Zero();  ///< Box: full edge lengths x, y, z.
  double radius = 0.0;                                 ///< Sphere, cylinder, capsule.
  double length = 0.0;  ///< Cylinder: full height. Capsule: the straight part (caps add one radius at each end).
  std::shared_ptr<const Mesh> mesh;  ///< Mesh: its triangles (shared, immutable).

  static Shape box(double x, double y, double z);
  static Shape sphere(double r);
  static Shape cylinder(double r, double l);
  static Shape capsule(double r, double l);
  static Shape ofMesh(std::shared_ptr<const Mesh> mesh);

  /// \brief Same type and dimensions, or for meshes the same vertices and triangles.
  bool sameGeometry(const Shape& other) const;
  /// \brief Radius of a sphere about the shape's origin that contains it.
  double boundingRadius() const;
  /// \brief Empty when the dimensions are positive and finite, else what is wrong.
  std::string validate() const;
  /// \brief "box", "sphere", "cylinder", "capsule" or "mesh".
  const char* typeName() const;
  /// \brief Parses a type name; throws std::invalid_argument for an unknown one.
  static Type parseType(const std::string& name);
  /// \brief From a type name and its dimensions: box [x, y, z], sphere [r], cylinder and capsule [r, length].
  /// Throws std::invalid_argument for an unknown type, a wrong count or non-positive sizes.
  static Shape fromDimensions(const std::string& type, const std::vector<double>& dimensions);
  /// \brief fromDimensions, and meshes: from the file `mesh` (see loadMesh), or when `vertices` are given from
  /// them and `triangles` (three indices each); `dimensions` is then the scale ([] = 1, 1, 1). Throws
  /// std::invalid_argument.
  static Shape fromDescription(const std::string& type, const std::vector<double>& dimensions,
                               const std::string& mesh, const std::vector<Eigen::Vector3d>& vertices,
                               const std::vector<std::uint32_t>& triangles);
  /// \brief The inverse of fromDimensions; a mesh has none (its scale is in its vertices).
  std::vector<double> dimensions() const;
};

/// \brief A shape placed in a parent frame.
struct PlacedShape {
  Shape shape;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

}  // namespace multi_arm_planner::core
