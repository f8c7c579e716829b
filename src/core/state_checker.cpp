#include "multi_arm_planner/state_checker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {
constexpr double kMinJerkPeakSpeed = 1.875;  // peak of the rest-to-rest minimum-jerk speed, times |dq| / T
}

StateChecker::StateChecker(const CollisionScene& scene) : scene_(scene.clone()) {
  const CellModel& m = scene_->model();
  trajectories_.resize(m.arms().size());
  for (std::size_t a = 0; a < m.arms().size(); ++a)
    parked_.push_back(m.home().segment(m.jointOffset(a), m.arms()[a].numJoints()));
  full_.resize(m.numJoints());
  rate_.resize(m.numJoints());
}

StateChecker::StateChecker(const StateChecker& o)
    : scene_(o.scene_->clone()),
      trajectories_(o.trajectories_),
      parked_(o.parked_),
      full_(o.full_),
      rate_(o.rate_) {}

void StateChecker::setTrajectory(int arm, const Trajectory& trajectory) {
  const ArmModel& a = model().arms().at(arm);
  if (trajectory.dof() != a.numJoints())
    throw std::invalid_argument("arm " + a.name() + " has " + std::to_string(a.numJoints()) +
                                " joints, the trajectory " + std::to_string(trajectory.dof()));
  if (trajectory.empty()) throw std::invalid_argument("an empty trajectory cannot be committed");
  trajectories_[arm] = trajectory;
}

void StateChecker::setParked(int arm, const double* q) {
  const ArmModel& a = model().arms().at(arm);
  if (!a.withinLimits(q)) throw std::invalid_argument("arm " + a.name() + ": parked state outside the limits");
  trajectories_[arm].reset();
  parked_[arm] = Eigen::Map<const Eigen::VectorXd>(q, a.numJoints());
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

void StateChecker::fullState(int arm, const double* q_arm, double t, double* full) const {
  for (std::size_t a = 0; a < model().arms().size(); ++a) {
    double* dst = full + model().jointOffset(a);
    if (static_cast<int>(a) == arm) {
      std::copy(q_arm, q_arm + model().arms()[a].numJoints(), dst);
    } else {
      armState(static_cast<int>(a), t, dst);
    }
  }
}

bool StateChecker::isValid(int arm, const double* q_arm, double t) const {
  fullState(arm, q_arm, t, full_.data());
  return scene_->isValid(full_.data());
}

StateCheck StateChecker::check(int arm, const double* q_arm, double t) const {
  fullState(arm, q_arm, t, full_.data());
  return scene_->check(full_.data());
}

// One motion of `arm` over [ta, tb], as s in [0, 1]: the planned arm moves as `at` says, no joint faster than
// speed[j]; the others follow their committed trajectories, no faster than those trajectories' exact speed bound
// over the window (0 when parked). The scene certifies it by conservative advancement.
template <typename At>
double StateChecker::firstContact(int arm, const At& at, const double* speed, double ta, double tb, bool forward) const {
  const CellModel& m = model();
  const double T = tb - ta;
  for (std::size_t a = 0; a < m.arms().size(); ++a) {
    const std::size_t off = m.jointOffset(a), n = m.arms()[a].numJoints();
    if (static_cast<int>(a) == arm) {
      for (std::size_t j = 0; j < n; ++j) rate_[off + j] = speed[j] * T;
    } else if (trajectories_[a]) {
      trajectories_[a]->speedBound(ta, tb, rate_.data() + off);
      for (std::size_t j = 0; j < n; ++j) rate_[off + j] *= T;
    } else {
      std::fill(rate_.begin() + off, rate_.begin() + off + n, 0.0);
    }
  }
  arm_q_.resize(m.arms()[arm].numJoints());
  const CollisionScene::Motion motion = [&](double s, double* full) {
    const double t = ta + s * T;
    at(t, arm_q_.data());
    fullState(arm, arm_q_.data(), t, full);
  };
  const double s = forward ? scene_->firstContact(motion, rate_.data(), 0.0, 1.0)
                           : scene_->firstContact(motion, rate_.data(), 1.0, 0.0);
  return std::isnan(s) ? s : ta + s * T;
}

template <typename At>
bool StateChecker::motionClear(int arm, const At& at, const double* speed, double ta, double tb) const {
  // The end first (a rejected motion usually fails there), then the whole motion from the start.
  return std::isnan(firstContact(arm, at, speed, tb, tb, true)) && std::isnan(firstContact(arm, at, speed, ta, tb, true));
}

bool StateChecker::isEdgeValid(int arm, const double* q1, double t1, const double* q2, double t2) const {
  const std::size_t n = model().arms().at(arm).numJoints();
  if (!(t2 > t1)) return false;
  const double T = t2 - t1;
  std::vector<double> speed(n);
  for (std::size_t j = 0; j < n; ++j) speed[j] = kMinJerkPeakSpeed * std::abs(q2[j] - q1[j]) / T;
  auto at = [&](double t, double* q) {
    const double u = std::clamp((t - t1) / T, 0.0, 1.0);
    const double s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
    for (std::size_t j = 0; j < n; ++j) q[j] = q1[j] + s * (q2[j] - q1[j]);
  };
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

bool StateChecker::isTrajectoryValid(int arm, const Trajectory& traj) const {
  if (traj.empty()) return false;
  if (!isValid(arm, traj.position(0), traj.time(0))) return false;
  for (std::size_t i = 1; i < traj.size(); ++i)
    if (segmentCollides(arm, traj, i)) return false;
  return true;
}

CollisionSpan StateChecker::findCollisions(int arm, const Trajectory& traj) const {
  CollisionSpan span;
  std::vector<double> speed(traj.dof());
  auto at = [&](double t, double* q) { traj.sample(t, q); };
  for (std::size_t i = 1; i < traj.size(); ++i) {
    const double ta = traj.time(i - 1), tb = traj.time(i);
    traj.speedBound(ta, tb, speed.data());
    const double first = firstContact(arm, at, speed.data(), ta, tb, true);
    if (std::isnan(first)) continue;
    if (!span.collides) {
      span.collides = true;
      span.first_point = i;
      span.first_time = first;
    }
    span.last_point = i;
    span.last_time = firstContact(arm, at, speed.data(), ta, tb, false);  // advancing back from the end
  }
  return span;
}

std::optional<std::size_t> StateChecker::firstValidPoint(int arm, const Trajectory& traj, std::size_t from) const {
  for (std::size_t k = std::max<std::size_t>(from, 1) + 1; k < traj.size(); ++k)
    if (!segmentCollides(arm, traj, k) && isValid(arm, traj.position(k), traj.time(k))) return k;
  return std::nullopt;
}

}  // namespace multi_arm_planner::core
