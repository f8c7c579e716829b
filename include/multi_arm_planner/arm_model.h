#pragma once
/// \file One arm: its serial chain (from the URDF via kdl_parser), joint limits, fast forward kinematics of every
/// link and inverse kinematics of its tool link.

#include <kdl/chain.hpp>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "multi_arm_planner/ur_kinematics.h"

namespace multi_arm_planner::core {

/// \brief Limits of one revolute joint.
struct JointLimits {
  double lower = -M_PI;
  double upper = M_PI;
  double velocity = 1.0;      ///< rad/s
  double acceleration = 5.0;  ///< rad/s^2
  double jerk = 50.0;         ///< rad/s^3
};

/// \brief Kinematics of one arm, from the cell's world frame to its tool link. Immutable after construction,
/// so every method is const and thread safe.
class ArmModel {
 public:
  /// \brief Builds the arm from a KDL chain whose root is the world frame and whose tip is the tool link.
  /// `limits` has one entry per movable joint. Throws std::invalid_argument when the chain has non-revolute
  /// movable joints or the limit count is wrong.
  ArmModel(std::string name, const KDL::Chain& chain, std::vector<JointLimits> limits);

  const std::string& name() const { return name_; }
  /// \brief Movable joint names in chain order.
  const std::vector<std::string>& jointNames() const { return joint_names_; }
  std::size_t numJoints() const { return joint_names_.size(); }
  const std::vector<JointLimits>& limits() const { return limits_; }
  /// \brief Link names, one per chain segment (the segment's child link), root side first.
  const std::vector<std::string>& linkNames() const { return link_names_; }
  std::size_t numLinks() const { return link_names_.size(); }
  /// \brief Index of a link in linkNames(), or -1.
  int linkIndex(const std::string& link) const;
  /// \brief Index of the last movable joint before link `link` in the chain (-1: no joint moves the link).
  int lastJointBefore(int link) const { return last_joint_before_[link]; }
  const KDL::Chain& chain() const { return chain_; }

  /// \brief World poses of every link (numLinks() entries) for joint values q (numJoints()).
  void linkPoses(const double* q, Eigen::Isometry3d* out) const;
  /// \brief Pose of link `to` in the frame of link `from` (from < to): only the segments between them.
  Eigen::Isometry3d relativeLinkPose(int from, int to, const double* q) const;
  /// \brief A text that is equal for two arms exactly when the chain between links `from` and `to` (offsets,
  /// axes, joint limits) is the same: the key under which geometric facts about that stretch can be shared.
  std::string chainSignature(int from, int to) const;
  /// \brief World pose of the tool link.
  Eigen::Isometry3d toolPose(const double* q) const;

  /// \brief Every joint solution within limits that puts the tool link at `pose` (world frame), nearest to
  /// `seed` first when a seed is given. Closed form for UR-type chains, KDL's numeric solver otherwise.
  /// `outside_limits`, when given, receives the number of solutions dropped for being outside the limits.
  std::vector<Eigen::VectorXd> inverseKinematics(const Eigen::Isometry3d& pose, const double* seed = nullptr,
                                                 std::size_t* outside_limits = nullptr) const;
  /// \brief True when IK uses the closed-form UR solution (the chain was recognised and verified at load).
  bool hasAnalyticIk() const { return static_cast<bool>(ur_); }

  /// \brief True when every q[i] is finite and inside its limits.
  bool withinLimits(const double* q) const;

  /// \brief Upper bound on how far any point of link `link` (within `extent` of the link frame's origin)
  /// moves per radian of joint j; 0 when joint j does not move the link. Independent of the configuration.
  double motionBound(int link, int joint, double extent) const;
  /// \brief The axis of the last joint before link `link` (which turns the link rigidly), as a point and a unit
  /// direction in the link's own frame. Points of the link move about it by |dq| times their distance from it.
  std::pair<Eigen::Vector3d, Eigen::Vector3d> ownAxis(int link) const;
  /// \brief The arm's workspace centre: the world point where its first movable joint's axis meets that joint's
  /// origin. No joint moves it, and the first joint turns everything about it.
  const Eigen::Vector3d& workspaceCentre() const { return workspace_centre_; }
  /// \brief Upper bound on how far any point of link `link` (within `extent` of the link frame's origin) can be
  /// from workspaceCentre(), whatever the joints (even beyond their limits): two arms whose bounds around their
  /// centres are farther apart than a clearance can never come that close.
  double workspaceBound(int link, double extent) const;

 private:
  struct Segment {             // pose(q) = pre * Rot(axis, q) * post, or pre * post for fixed joints
    Eigen::Isometry3d pre;     // a pure translation (the joint origin)
    Eigen::Isometry3d post;
    Eigen::Vector3d axis;
    int joint = -1;            // movable joint index, -1 for fixed
    int unit_axis = -1;        // 0, 1, 2 when axis is +x, +y, +z: the rotation then touches two columns only
  };
  /// f <- f * segment(q): the hot loop of every state check, written out to avoid generic transform products.
  void advance(Eigen::Isometry3d& f, const Segment& s, const double* q) const;
  void detectUrKinematics();
  void computeWorkspaceBounds();
  std::vector<Eigen::VectorXd> numericIk(const Eigen::Isometry3d& pose, const double* seed) const;

  std::string name_;
  KDL::Chain chain_;
  std::vector<std::string> joint_names_;
  std::vector<std::string> link_names_;
  std::vector<JointLimits> limits_;
  std::vector<Segment> segments_;
  std::vector<int> last_joint_before_;
  std::vector<double> joint_reach_;   // per (link, joint): distance bound from joint axis origin to link origin
  Eigen::Vector3d workspace_centre_ = Eigen::Vector3d::Zero();
  std::vector<double> origin_bound_;  // per link: how far its origin can be from workspace_centre_
  // Closed-form IK: world_T_tool = base_offset * T_dh(sign .* q) * tool_offset
  std::unique_ptr<UrKinematics> ur_;
  Eigen::Isometry3d ur_base_offset_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d ur_tool_offset_ = Eigen::Isometry3d::Identity();
  std::array<double, 6> ur_joint_sign_{{1, 1, 1, 1, 1, 1}};
};

}  // namespace multi_arm_planner::core
