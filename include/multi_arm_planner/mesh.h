#pragma once
/// \file Triangle meshes as collision geometry: robot links' STL/DAE/OBJ files and scenes' inline meshes.

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

namespace multi_arm_planner::core {

/// \brief A capsule (radius, straight length along its local z, pose in the points' frame) containing every point,
/// along their principal axis; its caps just reach the outermost points.
struct Capsule {
  double radius = 0.0;
  double length = 0.0;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
};
Capsule boundingCapsule(const std::vector<Eigen::Vector3d>& points);

/// \brief An immutable triangle mesh in its own frame, shared by every shape and backend that uses it.
struct Mesh {
  std::vector<Eigen::Vector3d> vertices;                   ///< scale already applied.
  std::vector<std::array<std::uint32_t, 3>> triangles;     ///< indices into vertices.
  std::string resource;                                    ///< the file it came from; empty when given inline.
  Eigen::Vector3d aabb_min = Eigen::Vector3d::Zero();      ///< the axis-aligned box of the vertices.
  Eigen::Vector3d aabb_max = Eigen::Vector3d::Zero();
  double bounding_radius = 0.0;  ///< every vertex lies this close to the origin.
  /// Every vertex lies on one side of every triangle's plane: the mesh is its own convex hull, so backends may
  /// treat it as a solid convex polytope.
  bool convex = false;
  /// The capsule around its vertices (boundingCapsule): the cheap bound ahead of the narrow phase.
  Capsule bounding_capsule;

  /// \brief Validates (at least one triangle, finite vertices, indices in range, no degenerate box) and computes
  /// the bounds. Throws std::invalid_argument saying what is wrong.
  static std::shared_ptr<const Mesh> make(std::vector<Eigen::Vector3d> vertices,
                                          std::vector<std::array<std::uint32_t, 3>> triangles,
                                          std::string resource = "");
  /// \brief True when p lies strictly inside the closed surface (ray parity; meaningless for an open surface).
  bool contains(const Eigen::Vector3d& p) const;
};

/// \brief A few capsules whose union contains every triangle of the mesh (each triangle wholly in one: a capsule
/// is convex), the mesh cut into slabs across its principal axis where that gives less volume (a T-shaped link:
/// one capsule per bar). Conservative for every check made on the mesh's triangles.
std::vector<Capsule> boundingCapsules(const Mesh& mesh);

/// \brief The local file behind a mesh resource: an absolute path, a file:// URI, or package://<pkg>/<path> found
/// through ROS_PACKAGE_PATH (read from the environment, no ROS library). Throws std::invalid_argument.
std::string resolveMeshResource(const std::string& resource);

/// \brief Loads every triangle of an STL, DAE or OBJ file (assimp; DAE's unit and up axis applied, as rviz does),
/// each vertex multiplied by `scale`. Cached per (file, scale) for the process. Throws std::invalid_argument.
std::shared_ptr<const Mesh> loadMesh(const std::string& resource, const Eigen::Vector3d& scale);

}  // namespace multi_arm_planner::core
