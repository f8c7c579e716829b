#include "multi_arm_planner/state_checker.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

// The rest points of a trajectory that starts and ends at rest: the ends of its waypoint segments.
std::vector<std::size_t> waypointEnds(const Trajectory& traj) {
  const std::vector<std::size_t> rest = traj.restPoints();
  if (rest.empty() || rest.front() != 0 || rest.back() != traj.size() - 1)
    throw std::invalid_argument("the trajectory must start and end at rest to be split into waypoint segments");
  return rest;
}

// While it lives, the scene checks only the pairs of the planned arm (CollisionScene::setPlannedArm).
class PlannedArmScope {
 public:
  PlannedArmScope(CollisionScene& scene, int arm) : scene_(scene), before_(scene.plannedArm()) {
    scene_.setPlannedArm(arm);
  }
  ~PlannedArmScope() { scene_.setPlannedArm(before_); }
  PlannedArmScope(const PlannedArmScope&) = delete;
  PlannedArmScope& operator=(const PlannedArmScope&) = delete;

 private:
  CollisionScene& scene_;
  const int before_;
};

}  // namespace

StateChecker::StateChecker(const CollisionScene& scene) : scene_(scene.clone()) {
  const CellModel& m = scene_->model();
  trajectories_.resize(m.arms().size());
  for (std::size_t a = 0; a < m.arms().size(); ++a) parked_.push_back(home(static_cast<int>(a)));
  full_.resize(m.numJoints());
  rate_.resize(m.numJoints());
}

StateChecker::StateChecker(const StateChecker& o)
    : scene_(o.scene_->clone()),
      trajectories_(o.trajectories_),
      parked_(o.parked_),
      full_(o.full_),
      rate_(o.rate_) {}

Eigen::VectorXd StateChecker::home(int arm) const {
  return model().home().segment(model().jointOffset(arm), model().arms()[arm].numJoints());
}

void StateChecker::checkCommittable(int arm, const Trajectory& trajectory) const {
  const ArmModel& a = model().arms().at(arm);
  if (trajectory.dof() != a.numJoints())
    throw std::invalid_argument("arm " + a.name() + " has " + std::to_string(a.numJoints()) +
                                " joints, the trajectory " + std::to_string(trajectory.dof()));
  if (trajectory.empty()) throw std::invalid_argument("arm " + a.name() + ": an empty trajectory cannot be committed");
}

void StateChecker::checkParkable(int arm, const double* q, std::size_t n) const {
  const ArmModel& a = model().arms().at(arm);
  if (n != a.numJoints())
    throw std::invalid_argument("arm " + a.name() + " has " + std::to_string(a.numJoints()) +
                                " joints, the parked state " + std::to_string(n));
  if (!a.withinLimits(q)) throw std::invalid_argument("arm " + a.name() + ": parked state outside the limits");
}

void StateChecker::setTrajectory(int arm, const Trajectory& trajectory) {
  checkCommittable(arm, trajectory);
  trajectories_[arm] = trajectory;
}

void StateChecker::setParked(int arm, const double* q) {
  checkParkable(arm, q, model().arms().at(arm).numJoints());
  trajectories_[arm].reset();
  parked_[arm] = Eigen::Map<const Eigen::VectorXd>(q, model().arms()[arm].numJoints());
}

void StateChecker::setWorld(const World& world, int planned_arm) {
  const int arms = static_cast<int>(model().arms().size());
  if (planned_arm < -1 || planned_arm >= arms)
    throw std::invalid_argument("planned arm " + std::to_string(planned_arm) + " is not an arm of the cell");
  std::vector<std::optional<Trajectory>> trajectories(arms);
  std::vector<Eigen::VectorXd> parked;
  for (int a = 0; a < arms; ++a) parked.push_back(home(a));
  for (const auto& [arm, motion] : world) {
    if (arm < 0 || arm >= arms)
      throw std::invalid_argument("the world names arm " + std::to_string(arm) + "; the cell has " +
                                  std::to_string(arms) + " arms");
    if (arm == planned_arm) continue;
    if (const auto* trajectory = std::get_if<Trajectory>(&motion)) {
      checkCommittable(arm, *trajectory);
      trajectories[arm] = *trajectory;
    } else {
      const Eigen::VectorXd& q = std::get<Eigen::VectorXd>(motion);
      checkParkable(arm, q.data(), static_cast<std::size_t>(q.size()));
      parked[arm] = q;
    }
  }
  trajectories_ = std::move(trajectories);
  parked_ = std::move(parked);
}

const Trajectory* StateChecker::trajectory(int arm) const {
  return trajectories_.at(arm) ? &*trajectories_[arm] : nullptr;
}

void StateChecker::armState(int arm, double t, double* q) const {
  if (trajectories_[arm]) {
    trajectories_[arm]->sample(t, q);
  } else {
    std::copy(parked_[arm].data(), parked_[arm].data() + parked_[arm].size(), q);
  }
}

double StateChecker::latestEndTime() const {
  double t = -std::numeric_limits<double>::infinity();
  for (const auto& tr : trajectories_)
    if (tr) t = std::max(t, tr->endTime());
  return t;
}

void StateChecker::fullState(int arm, const double* q_arm, double t, double* full, double others_offset) const {
  for (std::size_t a = 0; a < model().arms().size(); ++a) {
    double* dst = full + model().jointOffset(a);
    if (static_cast<int>(a) == arm) {
      std::copy(q_arm, q_arm + model().arms()[a].numJoints(), dst);
    } else {
      armState(static_cast<int>(a), t + others_offset, dst);
    }
  }
}

bool StateChecker::allowOthersTravel(int arm, double ta, double tb, double seconds, TravelGuard& guard) const {
  const CellModel& model = this->model();
  travel_.assign(model.numJoints(), 0.0);
  bool moves = false;
  for (std::size_t a = 0; a < model.arms().size(); ++a) {
    if (static_cast<int>(a) == arm || !trajectories_[a]) continue;  // a parked arm stays where it is
    double* travel = travel_.data() + model.jointOffset(a);
    trajectories_[a]->speedBound(ta - seconds, tb + seconds, travel);
    for (std::size_t j = 0; j < model.arms()[a].numJoints(); ++j) {
      travel[j] *= seconds;
      moves = moves || travel[j] > 0.0;
    }
  }
  if (!moves) return false;
  scene_->setOthersTravel(arm, travel_.data());
  guard.scene = scene_.get();
  return true;
}

bool StateChecker::isValid(int arm, const double* q_arm, double t) const {
  const PlannedArmScope scope(*scene_, arm);
  fullState(arm, q_arm, t, full_.data());
  if (!scene_->isValid(full_.data())) return false;
  const double m = scene_->timeMargin();
  if (!(m > 0.0)) return true;
  {  // Cheap, and enough far from the others: free with them anywhere they can be within the margin.
    TravelGuard guard;
    if (!allowOthersTravel(arm, t, t, m, guard) || scene_->isValid(full_.data())) return true;
  }
  // Near them: the others advanced over [t - m, t + m], certified, with the arm still at q_arm.
  const std::vector<double> still(model().arms().at(arm).numJoints(), 0.0);
  auto at = [&](double, double* q) { std::copy(q_arm, q_arm + still.size(), q); };
  return std::isnan(contactShifted(arm, at, still.data(), t - m, t + m, true, 0.0));
}

// One motion of `arm` over [ta, tb], as s in [0, 1]: the planned arm moves as `at` says, no joint faster than
// speed[j]; the others follow their committed trajectories `offset` s later, no faster than those trajectories'
// exact speed bound over the window (0 when parked). The scene certifies it by conservative advancement.
template <typename At>
double StateChecker::contactShifted(int arm, const At& at, const double* speed, double ta, double tb, bool forward,
                                    double offset) const {
  const CellModel& m = model();
  const PlannedArmScope scope(*scene_, arm);
  const double T = tb - ta;
  for (std::size_t a = 0; a < m.arms().size(); ++a) {
    const std::size_t off = m.jointOffset(a), n = m.arms()[a].numJoints();
    if (static_cast<int>(a) == arm) {
      for (std::size_t j = 0; j < n; ++j) rate_[off + j] = speed[j] * T;
    } else if (trajectories_[a]) {
      trajectories_[a]->speedBound(ta + offset, tb + offset, rate_.data() + off);
      for (std::size_t j = 0; j < n; ++j) rate_[off + j] *= T;
    } else {
      std::fill(rate_.begin() + off, rate_.begin() + off + n, 0.0);
    }
  }
  arm_q_.resize(m.arms()[arm].numJoints());
  const CollisionScene::Motion motion = [&](double s, double* full) {
    const double t = ta + s * T;
    at(t, arm_q_.data());
    fullState(arm, arm_q_.data(), t, full, offset);
  };
  const double s = forward ? scene_->firstContact(motion, rate_.data(), 0.0, 1.0)
                           : scene_->firstContact(motion, rate_.data(), 1.0, 0.0);
  return std::isnan(s) ? s : ta + s * T;
}

// A band of the others' time offsets is certified down to this fraction of the margin (half its width): the others'
// bodies are then inflated by what they can move in m/16 at most.
constexpr double kFinestHalfWidth = 1.0 / 16.0;

template <typename At>
double StateChecker::firstContact(int arm, const At& at, const double* speed, double ta, double tb, bool forward,
                                  bool any) const {
  const double m = scene_->timeMargin();
  if (!(m > 0.0)) return contactShifted(arm, at, speed, ta, tb, forward, 0.0);
  const std::size_t n = model().arms().at(arm).numJoints();
  if (std::all_of(speed, speed + n, [](double v) { return v == 0.0; })) {
    // Holding still: a shift of the others within the margin only slides their window, so the hold is certified
    // exactly by advancing them over [ta - m, tb + m], without inflating their bodies by how fast they move (which
    // failed holds the other arm passes within a centimetre of).
    held_q_.resize(n);
    at(ta, held_q_.data());
    auto still = [&](double, double* q) { std::copy(held_q_.begin(), held_q_.end(), q); };
    const double t = contactShifted(arm, still, speed, ta - m, tb + m, forward, 0.0);
    // The others there at t make the held state invalid from t - m to t + m.
    return std::isnan(t) ? t : std::clamp(forward ? t - m : t + m, ta, tb);
  }
  return contactOverOffsets(arm, at, speed, ta, tb, forward, any, -m, m);
}

// The others at every offset o in [lo, hi] (at t + o): the motion advanced with them at the band's middle offset, each
// of their bodies inflated by how far it can move in half the band's width. A contact there may come from the
// inflation alone: the band is split in two and each half certified so, down to the finest width.
template <typename At>
double StateChecker::contactOverOffsets(int arm, const At& at, const double* speed, double ta, double tb,
                                        bool forward, bool any, double lo, double hi) const {
  const double mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  bool moves = false;
  double t;
  {
    TravelGuard guard;
    moves = allowOthersTravel(arm, ta + mid, tb + mid, half, guard);
    t = contactShifted(arm, at, speed, ta, tb, forward, mid);
  }
  if (std::isnan(t) || !moves || half <= kFinestHalfWidth * scene_->timeMargin()) return t;
  const double a = contactOverOffsets(arm, at, speed, ta, tb, forward, any, lo, mid);
  if (any && !std::isnan(a)) return a;
  const double b = contactOverOffsets(arm, at, speed, ta, tb, forward, any, mid, hi);
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) ? b : a;
  return forward ? std::min(a, b) : std::max(a, b);
}

template <typename At>
bool StateChecker::motionClear(int arm, const At& at, const double* speed, double ta, double tb) const {
  // The end first (a rejected motion usually fails there), then the whole motion from the start.
  arm_end_.resize(model().arms().at(arm).numJoints());
  at(tb, arm_end_.data());
  return isValid(arm, arm_end_.data(), tb) && std::isnan(firstContact(arm, at, speed, ta, tb, true, true));
}

bool StateChecker::isEdgeValid(int arm, const double* q1, double t1, const double* q2, double t2) const {
  if (!(t2 > t1)) return false;
  const RestToRest move(model().arms().at(arm).numJoints(), q1, q2, t2 - t1);
  std::vector<double> speed(move.dof());
  move.peakSpeed(speed.data());
  auto at = [&](double t, double* q) { move.state(t - t1, q); };
  return motionClear(arm, at, speed.data(), t1, t2);
}

bool StateChecker::segmentCollides(int arm, const Trajectory& traj, std::size_t i) const {
  if (i == 0 || i >= traj.size()) throw std::out_of_range("segment index out of range");
  const double ta = traj.time(i - 1), tb = traj.time(i);
  std::vector<double> speed(traj.dof());
  traj.speedBound(ta, tb, speed.data());
  auto at = [&](double t, double* q) { traj.sample(t, q); };
  return !motionClear(arm, at, speed.data(), ta, tb);
}

bool StateChecker::stretchFree(int arm, const Trajectory& traj, std::size_t i, std::size_t k) const {
  for (std::size_t p = i + 1; p <= k; ++p)
    if (segmentCollides(arm, traj, p)) return false;
  return true;
}

bool StateChecker::isTrajectoryValid(int arm, const Trajectory& traj) const {
  if (traj.empty()) return false;
  if (!isValid(arm, traj.position(0), traj.time(0))) return false;
  return traj.size() == 1 || stretchFree(arm, traj, 0, traj.size() - 1);
}

CollisionSpan StateChecker::findCollisions(int arm, const Trajectory& traj) const {
  const std::vector<std::size_t> rest = waypointEnds(traj);
  CollisionSpan span;
  std::vector<double> speed(traj.dof());
  auto at = [&](double t, double* q) { traj.sample(t, q); };
  std::size_t end = 0, last_segment = 0;  // rest[end] ends the waypoint segment holding point segment i
  for (std::size_t i = 1; i < traj.size(); ++i) {
    while (rest[end] < i) ++end;
    const double ta = traj.time(i - 1), tb = traj.time(i);
    traj.speedBound(ta, tb, speed.data());
    const double first = firstContact(arm, at, speed.data(), ta, tb, true);
    if (std::isnan(first)) continue;
    if (!span.collides) {
      span.collides = true;
      span.first_point = rest[end];
      span.first_time = first;
    }
    span.last_point = rest[end];
    last_segment = i;
  }
  if (span.collides) {  // advancing back from the end of the last colliding segment
    const double ta = traj.time(last_segment - 1), tb = traj.time(last_segment);
    traj.speedBound(ta, tb, speed.data());
    span.last_time = firstContact(arm, at, speed.data(), ta, tb, false);
  }
  return span;
}

std::size_t StateChecker::firstValidPoint(int arm, const Trajectory& traj, std::size_t from) const {
  const std::vector<std::size_t> rest = waypointEnds(traj);
  auto r = std::lower_bound(rest.begin(), rest.end(), from);
  if (r == rest.end() || *r != from)
    throw std::invalid_argument("point " + std::to_string(from) + " is not a rest point of the trajectory");
  for (; r + 1 != rest.end(); ++r) {
    const std::size_t next = *(r + 1);
    if (isValid(arm, traj.position(next), traj.time(next)) && stretchFree(arm, traj, *r, next)) return *r;
  }
  return rest.back();
}

std::optional<Trajectory> StateChecker::waitThenGo(int arm, const Trajectory& motion, double max_wait, double budget,
                                                   int steps, double resolution) const {
  if (motion.empty()) throw std::invalid_argument("waitThenGo: empty motion");
  if (!(resolution > 0.0) || steps < 1) throw std::invalid_argument("waitThenGo: steps and resolution must be > 0");
  max_wait = std::max(0.0, max_wait);
  const auto started = std::chrono::steady_clock::now();
  auto in_time = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count() < budget;
  };
  for (std::size_t j = 0; j < motion.dof(); ++j)
    if (motion.velocity(0)[j] != 0.0 || motion.acceleration(0)[j] != 0.0)
      throw std::invalid_argument("waitThenGo: the motion must start at rest");
  // Times relative to the motion's start: absolute (ROS) times of ~1.8e9 s would leave the shifted points ~2e-7 s
  // of precision, too little to join the wait and the motion exactly.
  const double first = motion.timeFromStart(0);
  const double* q = motion.position(0);
  auto held = [&](double since, double until) {
    Trajectory hold(motion.dof(), motion.startTime());
    hold.addPoint(first + since, q);
    hold.addPoint(first + until, q);
    return hold;
  };
  // The motion `wait` s later, after a rest where it starts when `rest` (the points the checks and the answer share).
  auto moving = [&](double wait, bool rest) {
    Trajectory later(motion.dof(), motion.startTime());
    if (rest) later.addPoint(first, q);
    for (std::size_t i = 0; i < motion.size(); ++i)
      later.addPoint(motion.timeFromStart(i) + wait, motion.position(i), motion.velocity(i), motion.acceleration(i));
    return later;
  };
  const double step = std::max(max_wait / steps, resolution);
  double low = 0.0, high = -1.0;  // going after `low` collides (unless nothing was tried), after `high` is free
  for (int k = 0; high < 0.0; ++k) {
    const double wait = std::min(k * step, max_wait);
    if (!in_time() || (wait > low && !isTrajectoryValid(arm, held(low, wait)))) return std::nullopt;
    if (isTrajectoryValid(arm, moving(wait, false))) {
      high = wait;
    } else {
      if (wait >= max_wait) return std::nullopt;
      low = wait;
    }
  }
  if (high == 0.0) return motion;
  while (high - low > resolution && in_time()) {  // any wait in (low, high) is spent where the arm is free to wait
    const double wait = 0.5 * (low + high);
    (isTrajectoryValid(arm, moving(wait, false)) ? high : low) = wait;
  }
  return moving(high, true);
}

}  // namespace multi_arm_planner::core
