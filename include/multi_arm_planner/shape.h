#pragma once
/// \file Collision primitives shared by the robot links and the environment.

#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace multi_arm_planner::core {

/// \brief A convex primitive in its own frame. Cylinders and capsules lie along local z, centred at the origin.
struct Shape {
  enum class Type { Box, Sphere, Cylinder, Capsule };
  Type type = Type::Sphere;
  Eigen::Vector3d box_size = Eigen::Vector3d::Zero();  ///< Box: full edge lengths x, y, z.
  double radius = 0.0;                                 ///< Sphere, cylinder, capsule.
  double length = 0.0;  ///< Cylinder: full height. Capsule: the straight part (caps add one radius at each end).

  static Shape box(double x, double y, double z);
  static Shape sphere(double r);
  static Shape cylinder(double r, double l);
  static Shape capsule(double r, double l);

  /// \brief Radius of a sphere about the shape's origin that contains it.
  double boundingRadius() const;
  /// \brief Empty when the dimensions are positive and finite, else what is wrong.
  std::string validate() const;
  /// \brief "box", "sphere", "cylinder" or "capsule".
  const char* typeName() const;
  /// \brief Parses a type name; throws std::invalid_argument for an unknown one.
  static Type parseType(const std::string& name);
  /// \brief From a type name and its dimensions: box [x, y, z], sphere [r], cylinder and capsule [r, length].
  /// Throws std::invalid_argument for an unknown type, a wrong count or non-positive sizes.
  static Shape fromDimensions(const std::string& type, const std::vector<double>& dimensions);
  /// \brief The inverse of fromDimensions.
  std::vector<double> dimensions() const;
};

/// \brief A shape placed in a parent frame.
struct PlacedShape {
  Shape shape;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};

}  // namespace multi_arm_planner::core
