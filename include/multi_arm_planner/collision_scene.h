#pragma once
/// \file The one object that answers "is this cell state valid?" for every caller (planner, services, Python,
/// safety monitor): robot bodies placed by forward kinematics, the environment objects, the allowed-collision
/// matrix, a bounding-sphere broad phase and a narrow-phase backend (FCL or Bullet).

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "multi_arm_planner/bounding_volume.h"
#include "multi_arm_planner/cell_model.h"
#include "multi_arm_planner/collision/collision_backend.h"
#include "multi_arm_planner/environment.h"

namespace multi_arm_planner::core {

/// \brief Two bodies in contact (or closer than the padding). Environment bodies are named after their object.
struct Contact {
  std::string body_a;
  std::string body_b;
  double depth = 0.0;  ///< penetration depth plus padding (m): how far inside the forbidden zone.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  ///< world frame.
};

/// \brief Result of a full state check.
struct StateCheck {
  bool valid = true;          ///< within limits and free of collision.
  bool within_limits = true;  ///< every joint inside its limits.
  std::vector<Contact> contacts;
};

/// \brief Minimum distances (m) of one state, +inf where there is no such pair (e.g. one arm only).
struct Clearance {
  double arm_arm = std::numeric_limits<double>::infinity();
  double arm_environment = std::numeric_limits<double>::infinity();
  double self = std::numeric_limits<double>::infinity();
  /// \brief min(arm_arm, arm_environment).
  double minimum() const { return std::min(arm_arm, arm_environment); }
};

/// \brief A pair the allowed-collision matrix exempts from checks, and why.
struct AllowedPair {
  std::string body_a, body_b;
  /// "adjacent", "same link", "fixed, touching", "fixed, apart", "never touch (certified)", "workspaces apart"
  std::string reason;
};

/// \brief State validity for the whole cell. Not thread safe (scratch buffers): use clone() per thread.
/// States are full-cell joint vectors (CellModel::numJoints()), assumed well formed: callers at the boundary
/// (bindings, services) validate them with CellModel::validateState.
class CollisionScene {
 public:
  /// \brief Builds the scene with the configuration's environment, padding and segment resolution.
  CollisionScene(std::shared_ptr<const CellModel> model, std::unique_ptr<CollisionBackend> backend);
  CollisionScene(const CollisionScene& other);
  CollisionScene& operator=(const CollisionScene&) = delete;
  /// \brief An independent copy (same world, own backend and buffers) for another thread.
  std::unique_ptr<CollisionScene> clone() const { return std::make_unique<CollisionScene>(*this); }

  const CellModel& model() const { return *model_; }
  const std::shared_ptr<const CellModel>& modelPtr() const { return model_; }
  const CollisionBackend& backend() const { return *backend_; }

  /// \brief Adds an obstacle; throws std::invalid_argument for a bad shape, a non-finite pose or a duplicate name.
  void addObject(const EnvironmentObject& object);
  /// \brief Moves an obstacle; throws std::invalid_argument for an unknown name or a non-finite pose.
  void moveObject(const std::string& name, const Eigen::Isometry3d& pose);
  /// \brief Removes an obstacle; throws std::invalid_argument for an unknown name.
  void removeObject(const std::string& name);
  std::vector<EnvironmentObject> objects() const;
  /// \brief Makes the environment exactly `objects`: removes the others, adds the new, replaces those whose shape
  /// changed, moves those whose pose did (a throw part way leaves the edits made so far: apply to a copy first).
  void setObjects(const std::vector<EnvironmentObject>& objects);
  /// \brief The name of the environment object whose top is the ground.
  static constexpr const char* kGroundName = "ground";
  /// \brief Why no tool may be at `point` (world frame), "" when it may: it lies strictly inside an environment
  /// object (its exact shape — box, sphere, cylinder, capsule — at its pose), or below the ground, the horizontal
  /// plane through the highest point of the object named "ground" (for a level box its top face) when the cell
  /// has one; without one nothing is below the ground. Goal intake asks it for every received goal: it reads only
  /// the object list (no backend, no scratch), a few hundred nanoseconds.
  std::string placementError(const Eigen::Vector3d& point) const;
  /// \brief Changes whenever the environment does, so callers can tell a stale view.
  std::uint64_t version() const { return version_; }

  double padding() const { return padding_; }
  /// \brief Clearance margin (m, >= 0) every robot body must keep from the other arms and the environment (not
  /// within its own arm, whose housings sit millimetres apart by design); throws std::invalid_argument if negative.
  void setPadding(double padding);
  double motionClearance() const { return motion_clearance_; }
  /// \brief A motion that comes within this distance (m, > 0) of a contact (beyond the padding) is rejected rather
  /// than certified: conservative advancement would need ever shorter steps there.
  void setMotionClearance(double clearance);
  double timeMargin() const { return time_margin_; }
  /// \brief Seconds (finite, >= 0) of timing error the StateChecker certifies its checks against: a state of the
  /// planned arm at t must be free of the other arms over [t - m, t + m] (`setOthersTravel`). A setting of the
  /// scene so that every checker made from it, in every process, uses the cell's value; the scene has no time.
  void setTimeMargin(double seconds);
  /// \brief Until clearOthersTravel(): every body of an arm other than `arm` may be anywhere its joints reach by
  /// turning at most travel[j] rad (full-cell vector) from where a state puts it, so each pair of one of `arm`'s
  /// bodies with it keeps that body's motion bound (sum over joints of travel times the body's reach about the
  /// joint) more than the padding. Pairs not involving `arm` are unchanged.
  void setOthersTravel(int arm, const double* travel);
  void clearOthersTravel();

  /// \brief True when q is within limits and collision free (self, arm-arm, arm-environment). The fast path.
  bool isValid(const double* q) const;
  /// \brief Like isValid, with up to max_contacts contacts.
  StateCheck check(const double* q, std::size_t max_contacts = 32) const;
  /// \brief Minimum distances between arms, to the environment and within each arm.
  Clearance clearance(const double* q) const;
  /// \brief isValid for `count` row-major states; out[i] = 1 when state i is valid.
  void checkMany(const double* states, std::size_t count, std::uint8_t* out) const;

  /// \brief A motion to certify: `at(s, q)` writes the full-cell state at s in [0, 1].
  using Motion = std::function<void(double s, double* q)>;
  /// \brief Certifies a motion by conservative advancement. Between s and s' joint j moves at most
  /// rate[j] * |s' - s|, so a pair whose bodies are d apart can close at most the pair's relative motion bound
  /// times |s' - s|: each step goes exactly as far as no pair can touch (closer than its padding). Returns the first
  /// s, going from `from` to `to`, at which a pair is within motionClearance() of that or a joint is outside its
  /// limits; NaN when there is none, i.e. the motion is collision free everywhere, not just at the steps.
  double firstContact(const Motion& at, const double* rate, double from, double to) const;
  /// \brief Number of states the last firstContact() call placed (a cost measure for benchmarks and tests).
  std::size_t lastMotionSteps() const { return last_steps_; }

  /// \brief Certified check of the straight joint-space motion q1 -> q2 (every arm may move): nothing passes
  /// through anything anywhere along it, not just at samples.
  bool isSegmentValid(const double* q1, const double* q2) const;

  /// \brief Restricts every check to one arm's self and environment pairs (-1: every pair again). What the naive
  /// planner uses: other arms are the Planner's business.
  void setFocusArm(int arm);
  int focusArm() const { return focus_arm_; }
  /// \brief Restricts every check to the pairs that involve `arm` (its self pairs, its environment pairs and its
  /// pairs with the other arms; -1: every pair again), and places only the arms those pairs need. What the
  /// StateChecker uses: the other arms follow motions certified when they were planned, so their pairs among
  /// themselves are not the planned arm's to check, and a cell's cost per check grows with the arms that can meet
  /// the planned one, not with all pairs of arms.
  void setPlannedArm(int arm);
  int plannedArm() const { return planned_arm_; }

  /// \brief The robot-robot and robot-environment pairs never checked, with the reason.
  const std::vector<AllowedPair>& allowedPairs() const { return allowed_; }
  /// \brief Number of body pairs every state check considers (with setPlannedArm, the ones it keeps).
  std::size_t checkedPairs() const { return activePairs().size(); }

 private:
  enum class PairKind : std::uint8_t { Self, ArmArm, Environment };
  struct JointMotion {        // how far a body can move (relative to the other of its pair) per radian of a joint
    std::uint32_t joint;
    double bound;
  };
  struct Pair {
    std::uint32_t a, b;  // body ids; b is an environment body when kind == Environment
    PairKind kind;
    double reach;        // sum of bounding radii
    std::vector<JointMotion> relative;  // joints that move a and b relative to each other
    // A capsule or sphere on one side: lowerBound is the distance (within 1e-9 m), or, against a cylinder,
    // roundCylinderDistance is.
    bool exact_bound = false;
    bool cylinder = false;  // one side is a cylinder
    // Arm-arm pairs: a lower bound on the bodies' distance in every configuration (their bounds around the two
    // workspace centres); -inf for the other kinds.
    double workspace_gap = -std::numeric_limits<double>::infinity();
  };

  void buildRobotPairs();
  void rebuildEnvironmentPairs();
  const std::vector<Pair>& activePairs() const { return planned_arm_ < 0 ? pairs_ : arm_pairs_[planned_arm_]; }
  void placeBodies(const double* q) const;
  bool fixedTouching(std::size_t a, std::size_t b) const;
  void setBodyGeometry(std::size_t id, const Shape& shape);
  void placeCapsule(std::size_t id) const;
  /// True when the pair, at the placed poses, is closer than its padding (touching counts when the padding is 0).
  bool tooClose(const Pair& p) const;
  /// The distance of a capsule or sphere from a cylinder at the placed poses, within 1e-9 m (less, never more): its
  /// segment against the cylinder itself (lowerBound takes the capsule around the cylinder).
  double roundCylinderDistance(const Pair& p) const;
  /// Conservative lower bound on the distance of a pair at the placed poses (bounding capsules or boxes); the
  /// costlier refinements are skipped once the bound reaches `enough`.
  double lowerBound(const Pair& p, double enough) const;
  Pair makePair(std::size_t a, std::size_t b, PairKind kind) const;
  const std::string& bodyName(std::uint32_t id) const;
  const Shape& shapeOf(std::uint32_t id) const;
  bool disabledInSrdf(const std::string& link_a, const std::string& link_b) const;
  bool touches(const RobotBody& attached, const RobotBody& other) const;
  double padFor(const Pair& p) const {
    if (p.kind == PairKind::Self) return 0.0;
    if (p.kind == PairKind::Environment || travel_arm_ < 0) return padding_;
    const auto& bodies = model_->bodies();
    if (bodies[p.a].arm != travel_arm_ && bodies[p.b].arm != travel_arm_) return padding_;
    return padding_ + others_reach_[p.a] + others_reach_[p.b];  // zero for travel_arm_'s own bodies
  }
  std::size_t envId(std::size_t slot) const { return robot_count_ + slot; }

  std::shared_ptr<const CellModel> model_;
  std::unique_ptr<CollisionBackend> backend_;
  std::size_t robot_count_ = 0;
  std::vector<EnvironmentObject> objects_;   // slot i has body id robot_count_ + i
  std::vector<bool> mounted_;                // from the configuration: the arms stand on it
  std::vector<Pair> robot_pairs_;            // self and arm-arm pairs, fixed by the model
  std::vector<Pair> pairs_;                  // robot_pairs_ + environment pairs
  std::vector<AllowedPair> robot_allowed_;
  std::vector<AllowedPair> allowed_;
  std::vector<std::vector<JointMotion>> motion_;  // per robot body
  std::vector<double> body_radius_;          // per body id
  std::vector<BoundingCapsule> capsule_;     // per body id
  std::vector<Eigen::Vector3d> box_half_;    // per body id (boxes only)
  double padding_ = 0.0;
  double motion_clearance_ = 0.001;
  double time_margin_ = 0.0;
  int travel_arm_ = -1;                      // setOthersTravel's arm, -1 when unset
  std::vector<double> others_reach_;         // per robot body: setOthersTravel's allowance (0 for travel_arm_'s)
  int focus_arm_ = -1;
  int planned_arm_ = -1;
  std::vector<std::vector<Pair>> arm_pairs_;  // per arm: the pairs of pairs_ that involve it
  std::vector<std::vector<bool>> arm_needs_;  // per arm: the arms its pairs place
  std::uint64_t version_ = 0;

  // Scratch: world poses of every body for the last placed state, per-arm link poses, the full state.
  mutable std::vector<Eigen::Isometry3d> pose_;
  mutable std::vector<Eigen::Vector3d> seg0_, seg1_;  // world end points of the bounding capsules
  mutable std::vector<std::vector<Eigen::Isometry3d>> link_pose_;
  // Per arm, the joints its bodies were last placed at: an arm that has not moved (parked, or held while another
  // moves) keeps its bodies' poses, and its kinematics is not computed again.
  mutable std::vector<std::vector<double>> placed_q_;
  mutable std::vector<bool> moved_;
  mutable std::vector<double> sample_;
  mutable std::vector<double> pair_rate_;    // per pair, for the motion being certified: closing speed bound
  mutable std::vector<double> pair_due_;     // and where along the motion it must be looked at again
  mutable std::size_t last_steps_ = 0;
};

}  // namespace multi_arm_planner::core
