#pragma once
/// \file The paper's CollisionChecker / StateChecker: the cell in time. It holds the committed trajectories of
/// the other arms (each with its absolute start time; an arm without one stays where it was last seen) and
/// answers, for the arm being planned, whether a configuration, a timed move or a whole trajectory is free of
/// collision at the times it happens. Motions are certified in time, with every arm moving: by conservative
/// advancement (CollisionScene::firstContact) over bounds on how fast each arm's joints can move. Every check keeps
/// the scene's time margin m: a state of the planned arm at t is free of the other arms at every instant of
/// [t - m, t + m], so arms whose timing errors differ by up to m still keep the clearance. A configuration at t is
/// certified by advancing the others over [t - m, t + m], and so is a hold over [ta, tb] (over [ta - m, tb + m]);
/// a motion by advancing it with the others shifted in time
/// by an offset o, each of their bodies allowed to be anywhere it reaches within a band of offsets around o at its
/// trajectory's exact speed bound (CollisionScene::setOthersTravel): one band [-m, m] when that is free, else
/// halves, down to m/16 wide, near a contact.

#include <map>
#include <memory>
#include <optional>
#include <variant>
#include <vector>

#include "multi_arm_planner/collision_scene.h"
#include "multi_arm_planner/trajectory.h"

namespace multi_arm_planner::core {

/// \brief How one arm moves in the world in time: along its committed trajectory (in its own joint order, with its
/// absolute start time), or parked at these joints.
using ArmMotion = std::variant<Trajectory, Eigen::VectorXd>;
/// \brief The world in time the planned arm is checked against: arm index -> its motion; arms not given stay at
/// home.
using World = std::map<int, ArmMotion>;

/// \brief Where along a timed trajectory it collides with the rest of the cell, by waypoint segment (the stretch
/// between two consecutive rest points, Trajectory::restPoints).
struct CollisionSpan {
  bool collides = false;
  std::size_t first_point = 0;  ///< rest point ending the first colliding waypoint segment (the paper's "to").
  std::size_t last_point = 0;   ///< rest point ending the last colliding waypoint segment.
  double first_time = 0.0;      ///< absolute time of the first contact.
  double last_time = 0.0;       ///< absolute time of the last contact.
};

/// \brief The time-aware checker. Not thread safe (it owns a CollisionScene): clone() per thread.
class StateChecker {
 public:
  /// \brief Starts from a copy of `scene` (its environment, padding and resolution); every arm parked at home.
  explicit StateChecker(const CollisionScene& scene);
  StateChecker(const StateChecker& other);
  StateChecker& operator=(const StateChecker&) = delete;
  std::unique_ptr<StateChecker> clone() const { return std::make_unique<StateChecker>(*this); }

  const CellModel& model() const { return scene_->model(); }
  /// \brief The scene used for every check (environment edits go here).
  CollisionScene& scene() { return *scene_; }
  const CollisionScene& scene() const { return *scene_; }

  /// \brief Commits a trajectory for `arm`: it is where the trajectory puts it at each time (held at its first
  /// point before, at its last point after). Throws std::invalid_argument on a joint-count mismatch or an empty one.
  void setTrajectory(int arm, const Trajectory& trajectory);
  /// \brief No trajectory for `arm`: it stays at q (e.g. its last joint state).
  void setParked(int arm, const double* q);
  /// \brief The whole world at once, the one way every caller builds it: each arm of `world` follows its
  /// trajectory or is parked at its joints, every other arm stays at home; the entry of `planned_arm` (-1: none)
  /// is ignored, since the planned arm is where each query puts it. Throws std::invalid_argument (naming the arm)
  /// for an unknown arm index, a trajectory of the wrong joint count or empty, parked joints of the wrong count or
  /// outside the limits; the checker is then left unchanged.
  void setWorld(const World& world, int planned_arm = -1);
  /// \brief The committed trajectory of `arm`, or null when it is parked.
  const Trajectory* trajectory(int arm) const;
  /// \brief Where `arm` is at absolute time t (its joints only).
  void armState(int arm, double t, double* q) const;
  /// \brief Latest end time of any committed trajectory (-inf when every arm is parked).
  double latestEndTime() const;

  /// \brief Is `arm` at q_arm at absolute time t valid with the others where they are then?
  bool isValid(int arm, const double* q_arm, double t) const;
  /// \brief The rest-to-rest minimum-jerk move of `arm` from q1 at t1 to q2 at t2 (t2 > t1), certified in time.
  bool isEdgeValid(int arm, const double* q1, double t1, const double* q2, double t2) const;
  /// \brief The whole trajectory of `arm` (with its own start time), certified in time against the others.
  bool isTrajectoryValid(int arm, const Trajectory& trajectory) const;
  /// \brief The paper's FindCollisions over the waypoint segments of a trajectory that starts and ends at rest
  /// (throws std::invalid_argument otherwise): the first and last colliding waypoint segment, as the rest points
  /// ending them, and the first and last contact times.
  CollisionSpan findCollisions(int arm, const Trajectory& trajectory) const;
  /// \brief Does segment [point i-1, point i] of `arm`'s trajectory collide?
  bool segmentCollides(int arm, const Trajectory& trajectory, std::size_t i) const;
  /// \brief The paper's FirstValidPoint. `from` is the rest point ending a colliding waypoint segment; the answer
  /// is the first rest point r >= from whose next waypoint segment is free and ends at a point valid at its time:
  /// the end of the colliding run, where a rework of the run rejoins the trajectory. The last point when the run
  /// lasts to the goal. Throws std::invalid_argument when `from` is not a rest point (or the trajectory does not
  /// start and end at rest).
  std::size_t firstValidPoint(int arm, const Trajectory& trajectory, std::size_t from) const;
  /// \brief `motion` (which starts at rest) after the shortest wait found certified where it starts: one
  /// trajectory, the wait a rest at the first point, or nothing. Waits from none up to `max_wait` s are tried in
  /// `steps` equal steps (no finer than `resolution`), the first free one bisected down to `resolution`, as long as
  /// `budget` s of wall clock last. Free waits need not be one interval (another arm may come back), but the wait
  /// itself must stay free: once an arm comes to where this one waits, no longer wait is tried.
  std::optional<Trajectory> waitThenGo(int arm, const Trajectory& motion, double max_wait, double budget,
                                       int steps = 16, double resolution = 0.05) const;

 private:
  // The first contact of a motion of `arm` over [ta, tb] (absolute time, NaN when none) with the others at any
  // time within the margin of the same instant, searched forward from ta or backward from tb (`any`: the first one
  // found will do); `at(t, q_arm)` gives its configuration, `speed` bounds its joint speeds.
  template <typename At>
  double firstContact(int arm, const At& at, const double* speed, double ta, double tb, bool forward,
                      bool any = false) const;
  template <typename At>
  double contactOverOffsets(int arm, const At& at, const double* speed, double ta, double tb, bool forward, bool any,
                            double lo, double hi) const;
  // One advancement: `arm` as `at` says over [ta, tb], the others `offset` s later on their trajectories.
  template <typename At>
  double contactShifted(int arm, const At& at, const double* speed, double ta, double tb, bool forward,
                        double offset) const;
  template <typename At>
  bool motionClear(int arm, const At& at, const double* speed, double ta, double tb) const;
  void fullState(int arm, const double* q_arm, double t, double* full, double others_offset = 0.0) const;
  // Sets on the scene how far the other arms can move within `seconds` around [ta, tb] at their trajectories'
  // speed bound (cleared when the guard goes); false, and nothing set, when none of them moves then.
  struct TravelGuard {
    CollisionScene* scene = nullptr;
    TravelGuard() = default;
    TravelGuard(const TravelGuard&) = delete;
    TravelGuard& operator=(const TravelGuard&) = delete;
    ~TravelGuard() {
      if (scene) scene->clearOthersTravel();
    }
  };
  bool allowOthersTravel(int arm, double ta, double tb, double seconds, TravelGuard& guard) const;
  // Points i..k of `arm`'s trajectory (i < k) are free, certified in time.
  bool stretchFree(int arm, const Trajectory& trajectory, std::size_t i, std::size_t k) const;
  // Throws when `trajectory` cannot be committed for `arm` / `q` (n values) cannot be where it is parked.
  void checkCommittable(int arm, const Trajectory& trajectory) const;
  void checkParkable(int arm, const double* q, std::size_t n) const;
  Eigen::VectorXd home(int arm) const;

  std::unique_ptr<CollisionScene> scene_;
  std::vector<std::optional<Trajectory>> trajectories_;
  std::vector<Eigen::VectorXd> parked_;
  mutable std::vector<double> full_, rate_, arm_q_, arm_end_, travel_, held_q_;
};

}  // namespace multi_arm_planner::core
