#pragma once
/// \file The narrow phase behind one interface: FCL (default) and Bullet implement it. The CollisionScene does
/// kinematics, the allowed-collision matrix and the bounding-sphere broad phase, then asks the backend about the
/// few pairs of placed shapes that might touch. Backends know nothing of arms, links or joints.

#include <memory>
#include <string>

#include <Eigen/Geometry>

#include "multi_arm_planner/shape.h"

namespace multi_arm_planner::core {

/// \brief Result of a narrow-phase test between two placed shapes.
struct PairContact {
  double distance = 0.0;  ///< separation (> 0) or minus the penetration depth (<= 0).
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< a contact (or closest) point in the world frame.
};

/// \brief Narrow-phase collision and distance between two shapes, each held under a small integer id.
/// Not thread safe (backends keep scratch state): make a clone() for each thread.
class CollisionBackend {
 public:
  virtual ~CollisionBackend() = default;
  /// \brief "fcl" or "bullet".
  virtual std::string name() const = 0;
  /// \brief An independent copy holding the same shapes, for use in another thread.
  virtual std::unique_ptr<CollisionBackend> clone() const = 0;
  /// \brief Stores (or replaces) the geometry held under `id` (ids are small and dense: 0, 1, 2, ...).
  virtual void setShape(std::size_t id, const Shape& shape) = 0;
  /// \brief Forgets the geometry under `id`.
  virtual void removeShape(std::size_t id) = 0;
  /// \brief True when shapes a and b, placed at ta and tb, overlap or touch. Cheap: no contact data.
  virtual bool collide(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b, const Eigen::Isometry3d& tb) const = 0;
  /// \brief Penetration depth and a contact point of two placed shapes; `distance` <= 0 when they overlap,
  /// else the separation. Costlier than collide().
  virtual PairContact contact(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b, const Eigen::Isometry3d& tb) const = 0;
  /// \brief Separation distance of two placed shapes, 0 when they touch or overlap (a lower bound is not
  /// acceptable: the result must be exact to within 1e-6 m for convex primitives).
  virtual double distance(std::size_t a, const Eigen::Isometry3d& ta, std::size_t b, const Eigen::Isometry3d& tb) const = 0;
};

/// \brief FCL 0.7 backend (libccd GJK/EPA for general pairs, FCL's closed forms where it has them).
std::unique_ptr<CollisionBackend> makeFclBackend();
/// \brief Bullet 3 backend (btGjkPairDetector with EPA penetration depth).
std::unique_ptr<CollisionBackend> makeBulletBackend();
/// \brief "fcl" or "bullet"; throws std::invalid_argument otherwise.
std::unique_ptr<CollisionBackend> makeBackend(const std::string& name);

}  // namespace multi_arm_planner::core
