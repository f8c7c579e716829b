#pragma once
/// \file The whole cell: every arm's kinematics and collision bodies, built from the URDF and the cell
/// configuration. Immutable and shared (std::shared_ptr<const CellModel>) by every checker and planner.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "multi_arm_planner/arm_model.h"
#include "multi_arm_planner/cell_config.h"
#include "multi_arm_planner/shape.h"
#include "multi_arm_planner/srdf.h"

namespace multi_arm_planner::core {

/// \brief One collision primitive of a robot link.
struct RobotBody {
  std::string link;      ///< link name, e.g. "left_forearm_link" (a link may hold several bodies).
  int arm = 0;           ///< index into CellModel::arms().
  int link_index = 0;    ///< index into the arm's linkNames().
  Shape shape;
  Eigen::Isometry3d local = Eigen::Isometry3d::Identity();  ///< pose in the link frame.
  double extent = 0.0;   ///< |local translation| + bounding radius: every point lies this close to the link origin.
  double own_axis_reach = 0.0;  ///< every point lies this close to the axis of the joint that turns the link.
  bool attached = false;  ///< an attached object (link is then its name), not the robot's own geometry.
  std::vector<std::string> touch_links;  ///< attached: the links it may touch (its own among them).
};

/// \brief An object an arm carries (a fruit, a tool): from attachment on, part of that arm's geometry.
struct AttachedObject {
  std::string name;
  std::string link;  ///< the arm link (or a link riding on one, e.g. a gripper's) it is fixed to.
  Shape shape;
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();  ///< in the link's frame.
  std::vector<std::string> touch_links;  ///< links besides its own it may touch (e.g. the fingers holding it).
};

/// \brief Cell kinematics and robot geometry. Full-cell states concatenate the arms' joints in config order.
class CellModel {
 public:
  /// \brief Parses the URDF (urdfdom + kdl_parser) and builds one chain per configured arm. Collision elements
  /// named "capsule..." holding a cylinder are capsules (URDF has no capsule type); meshes are loaded (loadMesh).
  /// Links hanging from an arm's chain link off the chain (a gripper) ride on that link, joints no arm moves held
  /// at 0 (or the nearest limit); links fixed to the root outside every arm join the environment. The SRDF (may
  /// be empty) adds disabled collision pairs and group_state homes. Throws std::invalid_argument.
  static std::shared_ptr<const CellModel> load(const std::string& urdf_xml, const CellConfig& config,
                                               const std::string& srdf_xml = "");
  /// \brief load() from a URDF file and a cell configuration file; throws std::invalid_argument if unreadable.
  static std::shared_ptr<const CellModel> loadFiles(const std::string& urdf_path, const std::string& config_path);

  const CellConfig& config() const { return config_; }
  const std::vector<ArmModel>& arms() const { return *arms_; }
  /// \brief Arm index by name, or -1.
  int armIndex(const std::string& name) const;
  /// \brief Arm index by name; throws std::invalid_argument naming the known arms.
  int requireArm(const std::string& name) const;
  /// \brief Offset of arm a's first joint in a full-cell state.
  std::size_t jointOffset(int arm) const { return joint_offsets_[arm]; }
  /// \brief All arm joints, arm by arm in config order.
  const std::vector<std::string>& jointNames() const { return joint_names_; }
  std::size_t numJoints() const { return joint_names_.size(); }
  /// \brief Index of a joint in jointNames(), or -1.
  int jointIndex(const std::string& name) const;
  const Eigen::VectorXd& home() const { return home_; }
  const std::vector<RobotBody>& bodies() const { return bodies_; }
  /// \brief This model with exactly `objects` attached (replacing any attached before); throws
  /// std::invalid_argument for an unknown link, a duplicate or a bad shape. Bodies keep their ids, the attached
  /// ones follow the robot's own.
  std::shared_ptr<const CellModel> withAttached(const std::vector<AttachedObject>& objects) const;
  const std::vector<AttachedObject>& attached() const { return attached_; }
  /// \brief The SRDF's disabled collision pairs and named states (empty without an SRDF).
  const Srdf& srdf() const { return srdf_; }

  /// \brief Empty when q (length n) is a well-formed full-cell state (right length, all finite), else why not.
  std::string validateState(const double* q, std::size_t n) const;
  /// \brief True when every joint is inside its limits.
  bool withinLimits(const double* q) const;
  /// \brief True when bodies a and b (same arm, two joints apart) are proven never to touch within the joint limits.
  bool neverTouch(std::size_t a, std::size_t b) const;

 private:
  CellModel() = default;
  void certifyNeverTouchingPairs();
  bool certifyNeverTouch(std::size_t inner, std::size_t outer) const;
  CellConfig config_;
  // Shared: ArmModel is not copyable, and a model with attached objects has the same arms.
  std::shared_ptr<std::vector<ArmModel>> arms_ = std::make_shared<std::vector<ArmModel>>();
  std::vector<std::size_t> joint_offsets_;
  std::vector<std::string> joint_names_;
  Eigen::VectorXd home_;
  RobotBody makeBody(int arm, int link_index, const std::string& name, const Shape& shape,
                     const Eigen::Isometry3d& local) const;
  struct Carrier {  // where a link's geometry rides: an arm's chain link, and the link's pose in its frame
    int arm = 0;
    int link_index = 0;
    Eigen::Isometry3d in_carrier = Eigen::Isometry3d::Identity();
  };
  std::vector<RobotBody> bodies_;
  std::size_t robot_link_bodies_ = 0;  // bodies_ before the attached objects
  std::vector<AttachedObject> attached_;
  std::map<std::string, Carrier> carriers_;  // every link an object can be attached to
  Srdf srdf_;
  std::vector<std::pair<std::size_t, std::size_t>> never_touch_;  // sorted, a < b
};

}  // namespace multi_arm_planner::core
