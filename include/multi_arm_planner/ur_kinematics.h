#pragma once
/// \file Closed-form inverse kinematics of Universal Robots arms (UR3/UR5/UR10 and their e-series), written
/// from the public UR DH parameters and the standard geometric derivation (Hawkins, "Analytic inverse
/// kinematics for the Universal Robots UR-5/UR-10 arms", 2013). ROS-free, no KDL: pure Eigen.

#include <Eigen/Geometry>
#include <vector>

namespace multi_arm_planner::core {

/// \brief UR DH lengths (m). Standard DH with alpha = (pi/2, 0, 0, pi/2, -pi/2, 0), a1 = a4 = a5 = a6 = 0,
/// d2 = d3 = 0. UR5: d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823.
struct UrParameters {
  double d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823;
};

/// \brief Forward and inverse kinematics in the DH frames: base frame 0 to flange frame 6.
class UrKinematics {
 public:
  explicit UrKinematics(const UrParameters& p) : p_(p) {}
  const UrParameters& parameters() const { return p_; }

  /// \brief T_06(q) with the standard DH convention.
  Eigen::Isometry3d forward(const double* q) const;

  /// \brief All solutions (up to 8) with T_06(q) = pose, each joint in (-pi, pi]. Degenerate cases
  /// (wrist singularity sin(q5) = 0, shoulder singularity) return the solutions that exist, choosing
  /// q6 = 0 where it is free. Solutions are refined so that forward(q) matches pose to ~1e-12.
  std::vector<Eigen::Matrix<double, 6, 1>> inverse(const Eigen::Isometry3d& pose) const;

 private:
  UrParameters p_;
};

}  // namespace multi_arm_planner::core
