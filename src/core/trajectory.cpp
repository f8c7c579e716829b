#include "multi_arm_planner/trajectory.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace multi_arm_planner::core {
namespace {

double evalPoly(const double* c, int degree, double x) {
  double v = c[degree];
  for (int i = degree - 1; i >= 0; --i) v = v * x + c[i];
  return v;
}

// Real roots in [lo, hi] of a polynomial (ascending coefficients): the roots of its derivative split the
// interval into monotonic pieces, each bisected where it changes sign. Robust for the low degrees used here.
void polyRoots(const double* c, int degree, double lo, double hi, std::vector<double>& out) {
  while (degree > 0 && std::abs(c[degree]) < 1e-300) --degree;
  if (degree <= 0) return;
  if (degree == 1) {
    const double x = -c[0] / c[1];
    if (x >= lo && x <= hi) out.push_back(x);
    return;
  }
  double d[5];
  for (int i = 1; i <= degree; ++i) d[i - 1] = i * c[i];
  std::vector<double> cuts{lo};
  polyRoots(d, degree - 1, lo, hi, cuts);
  cuts.push_back(hi);
  std::sort(cuts.begin(), cuts.end());
  for (std::size_t k = 0; k + 1 < cuts.size(); ++k) {
    double a = cuts[k], b = cuts[k + 1];
    double fa = evalPoly(c, degree, a), fb = evalPoly(c, degree, b);
    if (fa == 0.0) {
      out.push_back(a);
      continue;
    }
    if ((fa < 0) == (fb < 0)) continue;
    for (int it = 0; it < 80 && b - a > 1e-15 * (1.0 + std::abs(a)); ++it) {
      const double m = 0.5 * (a + b), fm = evalPoly(c, degree, m);
      if ((fm < 0) == (fa < 0)) {
        a = m;
        fa = fm;
      } else {
        b = m;
      }
    }
    out.push_back(0.5 * (a + b));
  }
}

// Max |p^(k)| over [0, T] for a quintic with ascending coefficients c: at the ends or where p^(k+1) vanishes.
double maxAbsDerivative(const double* c, int k, double T) {
  double d[6] = {0, 0, 0, 0, 0, 0};
  for (int i = k; i <= 5; ++i) {
    double f = 1.0;
    for (int j = 0; j < k; ++j) f *= (i - j);
    d[i - k] = f * c[i];
  }
  const int degree = 5 - k;
  double dd[5] = {0, 0, 0, 0, 0};
  for (int i = 1; i <= degree; ++i) dd[i - 1] = i * d[i];
  std::vector<double> xs{0.0, T};
  polyRoots(dd, degree - 1, 0.0, T, xs);
  double best = 0.0;
  for (double x : xs) best = std::max(best, std::abs(evalPoly(d, degree, x)));
  return best;
}

// Appends to `times` the instants after `a` up to `b` (b exactly, last), evenly spread at most `max_spacing` apart:
// where a profile that is one polynomial between a and b is sampled exactly.
void spreadTimes(double a, double b, double max_spacing, std::vector<double>& times) {
  const int pieces = std::max(1, static_cast<int>(std::ceil((b - a) / max_spacing - 1e-9)));
  for (int k = 1; k <= pieces; ++k)
    times.push_back(k == pieces ? b : a + (b - a) * (static_cast<double>(k) / pieces));
}

}  // namespace

void Trajectory::addPoint(double t, const double* q, const double* qd, const double* qdd) {
  if (!std::isfinite(t)) throw std::invalid_argument("trajectory point time must be finite");
  if (!times_.empty() && !(t > times_.back()))
    throw std::invalid_argument("trajectory point times must increase strictly (" + std::to_string(t) + " after " +
                                std::to_string(times_.back()) + ")");
  for (std::size_t j = 0; j < dof_; ++j)
    if (!std::isfinite(q[j]) || (qd && !std::isfinite(qd[j])) || (qdd && !std::isfinite(qdd[j])))
      throw std::invalid_argument("trajectory point values must be finite");
  times_.push_back(t);
  for (std::size_t j = 0; j < dof_; ++j) {
    positions_.push_back(q[j]);
    velocities_.push_back(qd ? qd[j] : 0.0);
    accelerations_.push_back(qdd ? qdd[j] : 0.0);
  }
  if (times_.size() > 1) buildSegment(times_.size() - 2);
}

// The quintic Hermite segment through both ends' position, velocity and acceleration.
void Trajectory::buildSegment(std::size_t i) {
  Segment s;
  s.c.resize(6 * dof_);
  s.vmax.resize(dof_);
  const double T = times_[i + 1] - times_[i], T2 = T * T, T3 = T2 * T, T4 = T3 * T, T5 = T4 * T;
  for (std::size_t j = 0; j < dof_; ++j) {
    const double p0 = positions_[i * dof_ + j], p1 = positions_[(i + 1) * dof_ + j];
    const double v0 = velocities_[i * dof_ + j], v1 = velocities_[(i + 1) * dof_ + j];
    const double a0 = accelerations_[i * dof_ + j], a1 = accelerations_[(i + 1) * dof_ + j];
    double* c = &s.c[6 * j];
    c[0] = p0;
    c[1] = v0;
    c[2] = 0.5 * a0;
    c[3] = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T2) / (2.0 * T3);
    c[4] = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T2) / (2.0 * T4);
    c[5] = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * T - (a0 - a1) * T2) / (2.0 * T5);
    s.vmax[j] = maxAbsDerivative(c, 1, T);
  }
  if (segments_.size() <= i) segments_.resize(i + 1);
  segments_[i] = std::move(s);
}

std::size_t Trajectory::segmentAt(double t) const {
  const double local = t - start_time_;
  auto it = std::upper_bound(times_.begin(), times_.end(), local);
  std::size_t i = it == times_.begin() ? 0 : static_cast<std::size_t>(it - times_.begin()) - 1;
  return std::min(i, times_.size() >= 2 ? times_.size() - 2 : 0);
}

void Trajectory::sample(double t, double* q, double* qd, double* qdd) const {
  if (times_.empty()) throw std::logic_error("sampling an empty trajectory");
  const double local = t - start_time_;
  if (times_.size() == 1 || local <= times_.front() || local >= times_.back()) {
    const std::size_t p = (times_.size() == 1 || local <= times_.front()) ? 0 : times_.size() - 1;
    for (std::size_t j = 0; j < dof_; ++j) {
      if (q) q[j] = positions_[p * dof_ + j];
      if (qd) qd[j] = 0.0;
      if (qdd) qdd[j] = 0.0;
    }
    // Inside the trajectory the end points' own velocities apply; outside it the arm holds still.
    if (local == times_.front() || local == times_.back()) {
      for (std::size_t j = 0; j < dof_; ++j) {
        if (qd) qd[j] = velocities_[p * dof_ + j];
        if (qdd) qdd[j] = accelerations_[p * dof_ + j];
      }
    }
    return;
  }
  const std::size_t i = segmentAt(t);
  const double x = local - times_[i];
  const Segment& s = segments_[i];
  for (std::size_t j = 0; j < dof_; ++j) {
    const double* c = &s.c[6 * j];
    if (q) q[j] = c[0] + x * (c[1] + x * (c[2] + x * (c[3] + x * (c[4] + x * c[5]))));
    if (qd) qd[j] = c[1] + x * (2 * c[2] + x * (3 * c[3] + x * (4 * c[4] + x * 5 * c[5])));
    if (qdd) qdd[j] = 2 * c[2] + x * (6 * c[3] + x * (12 * c[4] + x * 20 * c[5]));
  }
}

void Trajectory::speedBound(double ta, double tb, double* out) const {
  std::fill(out, out + dof_, 0.0);
  if (times_.size() < 2 || tb <= start_time_ + times_.front() || ta >= endTime()) return;
  for (std::size_t i = segmentAt(ta); i < segments_.size() && time(i) < tb; ++i)
    for (std::size_t j = 0; j < dof_; ++j) out[j] = std::max(out[j], segments_[i].vmax[j]);
}

std::string Trajectory::checkLimits(const std::vector<JointLimits>& limits, double tol) const {
  std::ostringstream err;
  if (limits.size() != dof_) return "limits for " + std::to_string(limits.size()) + " joints, trajectory has " +
                                    std::to_string(dof_);
  for (std::size_t i = 0; i < size(); ++i)
    for (std::size_t j = 0; j < dof_; ++j) {
      const double q = positions_[i * dof_ + j];
      if (q < limits[j].lower - tol || q > limits[j].upper + tol) {
        err << "point " << i << ": joint " << j << " at " << q << " is outside [" << limits[j].lower << ", "
            << limits[j].upper << "]";
        return err.str();
      }
    }
  for (std::size_t i = 0; i < segments_.size(); ++i) {
    const double T = times_[i + 1] - times_[i];
    for (std::size_t j = 0; j < dof_; ++j) {
      const double* c = &segments_[i].c[6 * j];
      const double v = segments_[i].vmax[j], a = maxAbsDerivative(c, 2, T);
      if (v > limits[j].velocity * (1 + tol) + tol) {
        err << "segment " << i << ": joint " << j << " reaches " << v << " rad/s, limit " << limits[j].velocity;
        return err.str();
      }
      if (a > limits[j].acceleration * (1 + tol) + tol) {
        err << "segment " << i << ": joint " << j << " reaches " << a << " rad/s^2, limit " << limits[j].acceleration;
        return err.str();
      }
      const double jerk = maxAbsDerivative(c, 3, T);
      if (jerk > limits[j].jerk * (1 + tol) + tol) {
        err << "segment " << i << ": joint " << j << " reaches " << jerk << " rad/s^3, limit " << limits[j].jerk;
        return err.str();
      }
      // Between points the spline may swing past a position limit.
      double d[6];
      std::copy(c, c + 6, d);
      std::vector<double> xs;
      double dq[5];
      for (int k = 1; k <= 5; ++k) dq[k - 1] = k * d[k];
      polyRoots(dq, 4, 0.0, T, xs);
      for (double x : xs) {
        const double q = evalPoly(d, 5, x);
        if (q < limits[j].lower - tol || q > limits[j].upper + tol) {
          err << "segment " << i << ": joint " << j << " swings to " << q << ", outside its limits";
          return err.str();
        }
      }
    }
  }
  return {};
}

std::vector<std::size_t> Trajectory::restPoints() const {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < size(); ++i) {
    bool rest = true;
    for (std::size_t j = 0; j < dof_ && rest; ++j) rest = velocity(i)[j] == 0.0 && acceleration(i)[j] == 0.0;
    if (rest) out.push_back(i);
  }
  return out;
}

Trajectory Trajectory::shiftedAfter(std::size_t from, double delta) const {
  Trajectory out(dof_, start_time_);
  for (std::size_t i = 0; i < size(); ++i)
    out.addPoint(times_[i] + (i > from ? delta : 0.0), position(i), velocity(i), acceleration(i));
  return out;
}

void Trajectory::append(const Trajectory& other) {
  if (other.dof_ != dof_) throw std::invalid_argument("appending a trajectory of another joint count");
  for (std::size_t i = 0; i < other.size(); ++i) {
    const double t = other.time(i) - start_time_;
    if (!times_.empty() && std::abs(t - times_.back()) < 1e-9) {
      bool same = true;
      for (std::size_t j = 0; j < dof_; ++j) same &= std::abs(other.position(i)[j] - position(size() - 1)[j]) < 1e-9;
      if (!same) throw std::invalid_argument("appended trajectory starts elsewhere than this one ends");
      continue;
    }
    addPoint(t, other.position(i), other.velocity(i), other.acceleration(i));
  }
}

Trajectory trajectoryFromMessage(const std::vector<std::string>& names, const std::vector<TrajectoryMsgPoint>& points,
                                 double start_time, const std::vector<JointLimits>& limits, const std::string& what) {
  const auto fail = [&](const std::string& why) { throw std::invalid_argument(what + why); };
  if (names.empty()) fail(" has no joint names");
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i].empty()) fail(": joint name " + std::to_string(i) + " is empty");
    for (std::size_t k = 0; k < i; ++k)
      if (names[k] == names[i]) fail(": joint '" + names[i] + "' appears twice");
  }
  const std::size_t dof = names.size();
  if (!limits.empty() && limits.size() != dof)
    fail(": limits for " + std::to_string(limits.size()) + " joints, " + std::to_string(dof) + " joint names");
  if (points.empty()) fail(" has no points");
  if (!std::isfinite(start_time)) fail(": start_time (header.stamp) is not finite");
  Trajectory traj(dof, start_time);
  std::vector<double> zeros(dof, 0.0);
  for (std::size_t k = 0; k < points.size(); ++k) {
    const TrajectoryMsgPoint& p = points[k];
    const std::string where = what + ", point " + std::to_string(k) + ": ";
    const auto bad = [&](const std::string& why) { throw std::invalid_argument(where + why); };
    if (p.positions.size() != dof)
      bad(std::to_string(p.positions.size()) + " positions for " + std::to_string(dof) + " joints");
    if (!p.velocities.empty() && p.velocities.size() != dof)
      bad(std::to_string(p.velocities.size()) + " velocities for " + std::to_string(dof) + " joints (empty means zeros)");
    if (!p.accelerations.empty() && p.accelerations.size() != dof)
      bad(std::to_string(p.accelerations.size()) + " accelerations for " + std::to_string(dof) +
          " joints (empty means zeros)");
    const double t = p.time_from_start;
    if (!std::isfinite(t)) bad("time_from_start is not finite");
    if (t < 0.0) bad("time_from_start is negative");
    if (k > 0 && !(t > traj.timeFromStart(k - 1)))
      bad("time_from_start " + std::to_string(t) + " s does not increase (previous point " +
          std::to_string(traj.timeFromStart(k - 1)) + " s)");
    const double* qd = p.velocities.empty() ? zeros.data() : p.velocities.data();
    const double* qdd = p.accelerations.empty() ? zeros.data() : p.accelerations.data();
    for (std::size_t j = 0; j < dof; ++j) {
      const double q = p.positions[j];
      if (!std::isfinite(q) || !std::isfinite(qd[j]) || !std::isfinite(qdd[j]))
        bad("joint " + names[j] + " is not finite");
      if (!limits.empty() && (q < limits[j].lower || q > limits[j].upper))
        bad("joint " + names[j] + " = " + std::to_string(q) + " is outside its limits [" +
            std::to_string(limits[j].lower) + ", " + std::to_string(limits[j].upper) + "]");
    }
    traj.addPoint(t, p.positions.data(), qd, qdd);
  }
  return traj;
}

RestToRest::RestToRest(std::size_t dof, const double* from, const double* to, double duration)
    : from_(from, from + dof), to_(to, to + dof), duration_(duration) {
  if (!(duration > 0.0) || !std::isfinite(duration))
    throw std::invalid_argument("a rest-to-rest move needs a finite duration > 0, got " + std::to_string(duration));
}

double RestToRest::minimumDuration(const double* dq, const std::vector<JointLimits>& limits) {
  double t = 0.0;
  for (std::size_t j = 0; j < limits.size(); ++j) {
    const double d = std::abs(dq[j]);
    t = std::max({t, kPeakSpeed * d / limits[j].velocity, std::sqrt(kPeakAccel * d / limits[j].acceleration),
                  std::cbrt(kPeakJerk * d / limits[j].jerk)});
  }
  return t;
}

void RestToRest::state(double t, double* q, double* qd, double* qdd) const {
  const double u = std::clamp(t / duration_, 0.0, 1.0);
  const double s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
  const double ds = u * u * (30.0 + u * (-60.0 + 30.0 * u)) / duration_;
  const double dds = u * (60.0 + u * (-180.0 + 120.0 * u)) / (duration_ * duration_);
  for (std::size_t j = 0; j < dof(); ++j) {
    const double d = to_[j] - from_[j];
    // At the end exactly `to` at rest, so consecutive moves meet bit for bit.
    if (q) q[j] = u == 1.0 ? to_[j] : from_[j] + s * d;
    if (qd) qd[j] = u == 1.0 ? 0.0 : ds * d;
    if (qdd) qdd[j] = u == 1.0 ? 0.0 : dds * d;
  }
}

void RestToRest::peakSpeed(double* out) const {
  for (std::size_t j = 0; j < dof(); ++j) out[j] = kPeakSpeed * std::abs(to_[j] - from_[j]) / duration_;
}

void appendRestToRest(Trajectory& traj, const double* from, const double* to, double duration, double max_spacing) {
  const std::size_t n = traj.dof();
  if (traj.empty()) traj.addPoint(0.0, from);
  const double t0 = traj.duration();
  if (duration <= 0.0) return;
  const RestToRest move(n, from, to, duration);
  std::vector<double> times;
  spreadTimes(0.0, duration, max_spacing, times);
  std::vector<double> q(n), qd(n), qdd(n);
  for (double t : times) {
    move.state(t, q.data(), qd.data(), qdd.data());
    traj.addPoint(t0 + t, q.data(), qd.data(), qdd.data());
  }
}

namespace {

// Joints that move less than this (rad) set no bound on the path's pace (their speed is negligible anyway). It
// also keeps the jerk phases of the smallest moves longer than ~0.5 ms.
constexpr double kStill = 1e-8;
// Constant-acceleration and cruise phases shorter than this (s) are dropped: the quintic through the states at
// the ends of a segment that short has lost its jerk to rounding (position rounding / T^3).
constexpr double kShortestPhase = 1e-3;

// Planned motions stay this fraction below every velocity, acceleration and jerk limit: a trajectory message
// rounds its times to nanoseconds, which on a 1 ms spline segment moves its speeds by ~1e-6 of themselves, and a
// controller checking the limits must still find them kept.
constexpr double kLimitMargin = 1e-5;

std::vector<JointLimits> withMargin(std::vector<JointLimits> limits, double margin = kLimitMargin) {
  for (JointLimits& l : limits) {
    l.velocity *= 1.0 - margin;
    l.acceleration *= 1.0 - margin;
    l.jerk *= 1.0 - margin;
  }
  return limits;
}

// The bounds of the path parameter: the tightest over the moving joints; false when nothing moves.
bool pathBounds(const double* dq, const std::vector<JointLimits>& limits, double& V, double& A, double& J) {
  V = A = J = std::numeric_limits<double>::infinity();
  bool moves = false;
  for (std::size_t j = 0; j < limits.size(); ++j) {
    const double d = std::abs(dq[j]);
    if (!(d > kStill)) continue;
    moves = true;
    V = std::min(V, limits[j].velocity / d);
    A = std::min(A, limits[j].acceleration / d);
    J = std::min(J, limits[j].jerk / d);
  }
  return moves;
}

// The time-optimal profile of s from 0 to 1 at rest under V, A, J: the seven phase durations.
void scurvePhases(double V, double A, double J, double* phase) {
  // Accelerating from rest to speed w: jerk for tj, constant acceleration for ta, jerk down for tj; covers
  // w (2 tj + ta) / 2.
  auto accelerate = [&](double w, double& tj, double& ta) {
    if (w * J >= A * A) {
      tj = A / J;
      ta = w / A - tj;
    } else {
      tj = std::sqrt(w / J);
      ta = 0.0;
    }
  };
  double tj = 0.0, ta = 0.0, tv = 0.0;
  accelerate(V, tj, ta);
  if (V * (2.0 * tj + ta) <= 1.0) {
    tv = (1.0 - V * (2.0 * tj + ta)) / V;  // V is reached: cruise
  } else {
    // The peak speed w < V where accelerating and braking cover the whole way: w (w / A + A / J) = 1 when A is
    // reached, else 2 w sqrt(w / J) = 1.
    double w = 0.5 * A * (std::sqrt(A * A / (J * J) + 4.0 / A) - A / J);
    if (w * J < A * A) w = std::cbrt(J / 4.0);
    accelerate(w, tj, ta);
  }
  const double d[7] = {tj, ta, tj, tv, tj, ta, tj};
  for (int k = 0; k < 7; ++k) phase[k] = k % 2 == 1 && d[k] < kShortestPhase ? 0.0 : d[k];
}

void cubicStep(double& s, double& v, double& a, double j, double t) {
  s += t * (v + t * (a / 2.0 + t * j / 6.0));
  v += t * (a + t * j / 2.0);
  a += t * j;
}

}  // namespace

SCurve::SCurve(const double* from, const double* to, const std::vector<JointLimits>& limits, double duration)
    : from_(from, from + limits.size()), to_(to, to + limits.size()) {
  std::vector<double> dq(limits.size());
  for (std::size_t j = 0; j < dq.size(); ++j) dq[j] = to[j] - from[j];
  double V, A, J;
  double shortest = 0.0;
  if (pathBounds(dq.data(), withMargin(limits), V, A, J)) {
    scurvePhases(V, A, J, phase_);
    const double signs[7] = {1, 0, -1, 0, -1, 0, 1};
    for (int k = 0; k < 7; ++k) {
      jerk_[k] = signs[k] * J;
      s0_[k + 1] = s0_[k], v0_[k + 1] = v0_[k], a0_[k + 1] = a0_[k];
      cubicStep(s0_[k + 1], v0_[k + 1], a0_[k + 1], jerk_[k], phase_[k]);
    }
    // Dropped phases (and rounding) leave s a hair off 1 at the end: the path is scaled to end at 1 exactly, and
    // time stretched by as much when that speeds it up, so no limit is exceeded.
    const double f = 1.0 / s0_[7];
    for (int k = 0; k < 8; ++k) s0_[k] *= f, v0_[k] *= f, a0_[k] *= f;
    for (double& j : jerk_) j *= f;
    double base = 0.0;
    for (double p : phase_) base += p;
    shortest = base * std::max(f, 1.0);
    stretch_ = shortest / base;
  }
  if (duration <= 0.0) {
    duration_ = shortest;
  } else {
    if (!std::isfinite(duration) || duration < shortest * (1.0 - 1e-12))
      throw std::invalid_argument("a jerk-limited move needs at least " + std::to_string(shortest) + " s, got " +
                                  std::to_string(duration));
    duration_ = duration;
    if (shortest > 0.0) stretch_ *= duration / shortest;
  }
}

double SCurve::minimumDuration(const double* dq, const std::vector<JointLimits>& limits) {
  std::vector<double> zero(limits.size(), 0.0);
  return SCurve(zero.data(), dq, limits).duration();
}

void SCurve::pathState(double t, double& s, double& sd, double& sdd) const {
  double u = std::clamp(t, 0.0, duration_) / stretch_;  // time of the unstretched profile
  int k = 0;
  while (k < 6 && u > phase_[k]) u -= phase_[k++];
  u = std::min(u, phase_[k]);
  s = s0_[k], sd = v0_[k], sdd = a0_[k];
  cubicStep(s, sd, sdd, jerk_[k], u);
  sd /= stretch_;
  sdd /= stretch_ * stretch_;
}

void SCurve::state(double t, double* q, double* qd, double* qdd) const {
  const bool end = t >= duration_;
  double s = 0.0, sd = 0.0, sdd = 0.0;
  if (!end && duration_ > 0.0) pathState(t, s, sd, sdd);
  for (std::size_t j = 0; j < dof(); ++j) {
    const double d = to_[j] - from_[j];
    // At the end exactly `to` at rest, so consecutive moves meet bit for bit.
    if (q) q[j] = end && duration_ > 0.0 ? to_[j] : from_[j] + s * d;
    if (qd) qd[j] = end ? 0.0 : sd * d;
    if (qdd) qdd[j] = end ? 0.0 : sdd * d;
  }
}

std::vector<double> SCurve::breakpoints() const {
  std::vector<double> out{0.0};
  double t = 0.0;
  for (int k = 0; k < 7; ++k) {
    if (phase_[k] <= 0.0) continue;
    t += phase_[k] * stretch_;
    out.push_back(std::min(t, duration_));
  }
  if (out.back() < duration_) {
    if (duration_ - out.back() < 1e-9 && out.size() > 1) out.back() = duration_;  // rounding
    else out.push_back(duration_);
  }
  return out;
}

double appendSCurve(Trajectory& traj, const double* from, const double* to, const std::vector<JointLimits>& limits,
                    double duration, double max_spacing) {
  const std::size_t n = traj.dof();
  if (limits.size() != n) throw std::invalid_argument("limits for another number of joints than the trajectory's");
  if (traj.empty()) traj.addPoint(0.0, from);
  const double t0 = traj.duration();
  const SCurve move(from, to, limits, duration);
  if (move.duration() <= 0.0) return 0.0;
  const std::vector<double> cuts = move.breakpoints();
  std::vector<double> times;
  for (std::size_t c = 1; c < cuts.size(); ++c) spreadTimes(cuts[c - 1], cuts[c], max_spacing, times);
  std::vector<double> q(n), qd(n), qdd(n);
  for (double t : times) {
    move.state(t, q.data(), qd.data(), qdd.data());
    traj.addPoint(t0 + t, q.data(), qd.data(), qdd.data());
  }
  return move.duration();
}

namespace {

// SCurves summed, joint j's share of leg i starting at starts[i][j]: the blended path. Legs whose shares all start
// at one time cut the corner along the plane of the two segments; shares started apart cut it joint by joint.
struct Superposition {
  std::vector<SCurve> legs;
  std::vector<std::vector<double>> starts;  // [leg][joint]
  Eigen::VectorXd origin;

  std::size_t dof() const { return static_cast<std::size_t>(origin.size()); }
  bool moves(std::size_t leg, std::size_t j) const { return legs[leg].state0(j) != legs[leg].target(j); }
  double end(std::size_t leg, std::size_t j) const { return starts[leg][j] + legs[leg].duration(); }
  // When the last moving share ends (a joint still in the last leg may have ended long before).
  double arrival() const {
    double t = 0.0;
    for (std::size_t i = 0; i < legs.size(); ++i)
      for (std::size_t j = 0; j < dof(); ++j)
        if (moves(i, j)) t = std::max(t, end(i, j));
    return t;
  }

  void state(double t, double* q, double* qd, double* qdd) const {
    const std::size_t n = dof();
    std::vector<double> lq(n), lqd(n), lqdd(n);
    for (std::size_t j = 0; j < n; ++j) q[j] = origin[j], qd[j] = 0.0, qdd[j] = 0.0;
    for (std::size_t i = 0; i < legs.size(); ++i) {
      double evaluated = std::numeric_limits<double>::quiet_NaN();  // the leg's time last evaluated
      for (std::size_t j = 0; j < n; ++j) {
        const double u = t - starts[i][j];
        if (u <= 0.0) continue;  // not begun: it adds nothing
        if (u != evaluated) legs[i].state(u, lq.data(), lqd.data(), lqdd.data()), evaluated = u;
        q[j] += lq[j] - legs[i].state0(j);
        qd[j] += lqd[j];
        qdd[j] += lqdd[j];
      }
    }
  }

  // Exact states at every moving share's breakpoints within [from, to] (and every <= max_spacing s).
  Trajectory between(double from, double to, double start_time, double max_spacing) const {
    std::vector<double> cuts{from, to};
    for (std::size_t i = 0; i < legs.size(); ++i) {
      const std::vector<double> points = legs[i].breakpoints();
      for (std::size_t j = 0; j < dof(); ++j) {
        if (!moves(i, j)) continue;  // a share that does not move has no breakpoints
        for (double b : points)
          if (starts[i][j] + b > from && starts[i][j] + b < to) cuts.push_back(starts[i][j] + b);
      }
    }
    std::sort(cuts.begin(), cuts.end());
    std::vector<double> times{cuts.front()};
    for (std::size_t c = 1; c < cuts.size(); ++c) {
      if (cuts[c] - times.back() < 1e-9) continue;  // the same instant (rounding)
      spreadTimes(times.back(), cuts[c], max_spacing, times);
    }
    const std::size_t n = dof();
    std::vector<double> q(n), qd(n), qdd(n);
    Trajectory out(n, start_time);
    for (double t : times) {
      state(t, q.data(), qd.data(), qdd.data());
      out.addPoint(t - from, q.data(), qd.data(), qdd.data());
    }
    return out;
  }
};

// The overlap of segment b after segment a, moved by less than kShortestPhase so that no breakpoint of b falls
// that close to one of a without meeting it: a spline segment that short loses its jerk (and a message's
// nanosecond times its speeds) to rounding. Meeting breakpoints are one point.
double aligned(const SCurve& a, const SCurve& b, double overlap) {
  const std::vector<double> pa = a.breakpoints(), pb = b.breakpoints();
  for (int pass = 0; pass < 4; ++pass) {
    const double start = a.duration() - overlap;
    double shift = 0.0;
    for (double x : pa)
      for (double y : pb) {
        const double d = x - (start + y);
        if (shift == 0.0 && std::abs(d) > 1e-12 && std::abs(d) < kShortestPhase) shift = d;
      }
    if (shift == 0.0) return overlap;
    overlap -= shift;
  }
  return -1.0;  // no alignment found: not this overlap
}

constexpr double kNoSpacing = std::numeric_limits<double>::infinity();

// Whether joint j of `traj` keeps `limits`.
bool jointWithin(const Trajectory& traj, std::size_t j, const JointLimits& limits) {
  Trajectory one(1, 0.0);
  for (std::size_t k = 0; k < traj.size(); ++k)
    one.addPoint(traj.timeFromStart(k), traj.position(k) + j, traj.velocity(k) + j, traj.acceleration(k) + j);
  return one.checkLimits({limits}, 0.0).empty();
}

// The path's segments, segment i the SCurve stretched `stretches[i]` times in time, overlapping at each corner as
// far as the (two-segment) sum keeps `kept`: by one overlap for all joints, or (`apart`) each joint by the
// largest that keeps its own limits.
Superposition overlapped(const std::vector<Eigen::VectorXd>& path, const std::vector<JointLimits>& limits,
                         const std::vector<JointLimits>& kept, const std::vector<double>& stretches, bool apart) {
  const std::size_t n = limits.size();
  Superposition sum;
  sum.origin = path.front();
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Eigen::VectorXd dq = path[i] - path[i - 1];
    sum.legs.emplace_back(path[i - 1].data(), path[i].data(), limits,
                          stretches[i - 1] * SCurve::minimumDuration(dq.data(), limits));
  }
  sum.starts.emplace_back(n, 0.0);
  for (std::size_t i = 1; i < sum.legs.size(); ++i) {
    const double before = sum.legs[i - 1].duration();
    const double longest = 0.5 * std::min(before, sum.legs[i].duration());
    // The two segments alone (no other overlaps them), checked where they overlap: elsewhere each is within the
    // limits on its own. Exact states at the breakpoints are the whole spline; no finer points are needed.
    Superposition two;
    two.origin = path[i - 1];
    two.legs = {sum.legs[i - 1], sum.legs[i]};
    two.starts = {std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)};
    // Not monotonic: a small overlap adds the jerks of both segments' ends (over the limit when a joint goes on
    // the same way), a larger one cancels them. So the largest that fits on a grid from half a segment down.
    constexpr int kGrid = 40;
    std::vector<double> best(n, 0.0);
    std::vector<bool> found(n, false);
    // Apart, a joint's share must also not put a breakpoint within kShortestPhase of another share's (as aligned()
    // keeps the two segments' own): the breakpoints of the shares placed so far, from where this leg's shares may
    // start on (each joint's shares start later leg by leg).
    std::vector<double> placed;
    const std::vector<double> points = sum.legs[i].breakpoints();
    double from = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < n; ++j) from = std::min(from, sum.end(i - 1, j) - longest - kShortestPhase);
    for (std::size_t l = i; apart && l-- > 0;) {
      bool reaches = false;
      for (std::size_t j = 0; j < n; ++j) {
        reaches = reaches || sum.end(l, j) >= from;
        if (sum.moves(l, j))
          for (double b : sum.legs[l].breakpoints())
            if (sum.starts[l][j] + b >= from) placed.push_back(sum.starts[l][j] + b);
      }
      if (!reaches) break;
    }
    // How much later than `start` the share of joint j must start for a breakpoint that falls close to another
    // share's to meet it or keep 1 ms off it (0: none falls that close).
    auto clash = [&](std::size_t j, double start) {
      if (!sum.moves(i, j)) return 0.0;
      for (double b : points)
        for (double p : placed)
          if (std::abs(start + b - p) > 1e-9 && std::abs(start + b - p) < kShortestPhase)
            return p > start + b ? p - (start + b) : p - (start + b) + 1.01 * kShortestPhase;
      return 0.0;
    };
    auto place = [&](std::size_t j, double start) {
      if (sum.moves(i, j))
        for (double b : points) placed.push_back(start + b);
    };
    for (int k = 0; k < kGrid; ++k) {
      const double overlap = aligned(sum.legs[i - 1], sum.legs[i], longest * (kGrid - k) / kGrid);
      if (!(overlap > 0.0 && overlap <= longest)) continue;
      two.starts[1].assign(n, before - overlap);
      const Trajectory piece = two.between(before - overlap, before, 0.0, kNoSpacing);
      if (!apart) {
        if (piece.checkLimits(kept, 0.0).empty()) {
          best.assign(n, overlap);
          break;
        }
        continue;
      }
      bool all = true;
      for (std::size_t j = 0; j < n; ++j) {
        if (!found[j] && clash(j, sum.end(i - 1, j) - overlap) == 0.0 && jointWithin(piece, j, kept[j])) {
          best[j] = overlap, found[j] = true;
          place(j, sum.end(i - 1, j) - overlap);
        }
        all = all && found[j];
      }
      if (all) break;
    }
    std::vector<double> start(n);
    for (std::size_t j = 0; j < n; ++j) {
      start[j] = sum.end(i - 1, j) - best[j];
      if (found[j]) continue;
      // No overlap fits: the joint waits for the next segment, a little longer when that keeps its breakpoints
      // off the others' (each segment alone keeps the limits).
      for (int pass = 0; pass < 8; ++pass) {
        const double later = clash(j, start[j]);
        if (later == 0.0) break;
        start[j] += later;
      }
      place(j, start[j]);
    }
    sum.starts.push_back(start);
  }
  return sum;
}

// Whether a joint that moves on both sides of corner i comes to rest there.
bool stopsAt(const Superposition& sum, std::size_t i) {
  for (std::size_t j = 0; j < sum.dof(); ++j)
    if (sum.moves(i - 1, j) && sum.moves(i, j) && sum.starts[i][j] >= sum.end(i - 1, j)) return true;
  return false;
}

// Whether `traj` keeps the position and velocity limits (what a controller checks, as JTC does) with its times
// rounded to nanoseconds, as a JointTrajectory message carries them.
bool keepsLimitsAsAMessage(const Trajectory& traj, std::vector<JointLimits> limits) {
  for (JointLimits& l : limits) l.acceleration = l.jerk = std::numeric_limits<double>::infinity();
  Trajectory rounded(traj.dof(), traj.startTime());
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const double t = std::round(traj.timeFromStart(k) * 1e9) * 1e-9;
    if (k > 0 && !(t > rounded.timeFromStart(k - 1))) return false;
    rounded.addPoint(t, traj.position(k), traj.velocity(k), traj.acceleration(k));
  }
  return rounded.checkLimits(limits, 0.0).empty();
}

// Time-optimal segments leave no headroom for the sum at a corner; slower ones leave some (speeds fall with the
// stretch k, accelerations with k^2, jerks with k^3) and may overlap far more: the stretch that arrives first,
// first one for all segments, then for the two segments of each corner that still stops (a joint reversing there
// needs slower segments; the others need not be slowed for it).
Superposition quickestOverlap(const std::vector<Eigen::VectorXd>& path, const std::vector<JointLimits>& limits,
                              const std::vector<JointLimits>& kept, bool apart) {
  const std::size_t legs = path.size() - 1;
  std::vector<double> stretches(legs, 1.0);
  Superposition sum = overlapped(path, limits, kept, stretches, apart);
  for (double stretch : {1.1, 1.2, 1.35, 1.5}) {
    const std::vector<double> all(legs, stretch);
    Superposition candidate = overlapped(path, limits, kept, all, apart);
    if (candidate.arrival() < sum.arrival()) sum = std::move(candidate), stretches = all;
  }
  for (std::size_t i = 1; i < legs; ++i) {
    if (!stopsAt(sum, i)) continue;
    for (double stretch : {1.1, 1.2, 1.35, 1.5, 1.75, 2.0}) {
      std::vector<double> local = stretches;
      local[i - 1] = std::max(local[i - 1], stretch);
      local[i] = std::max(local[i], stretch);
      Superposition candidate = overlapped(path, limits, kept, local, apart);
      if (candidate.arrival() < sum.arrival()) {
        sum = std::move(candidate), stretches = local;
        break;
      }
    }
  }
  return sum;
}

}  // namespace

Trajectory timeParameterizeBlended(const std::vector<Eigen::VectorXd>& waypoints,
                                   const std::vector<JointLimits>& limits, double start_time, double max_spacing,
                                   bool per_joint) {
  if (waypoints.empty()) throw std::invalid_argument("a path needs at least one waypoint");
  std::vector<Eigen::VectorXd> path{waypoints.front()};
  for (std::size_t i = 1; i < waypoints.size(); ++i)  // segments that do not move are nothing to blend
    if (SCurve::minimumDuration(Eigen::VectorXd(waypoints[i] - path.back()).data(), limits) > 0.0)
      path.push_back(waypoints[i]);
  if (path.size() < 3) return timeParameterize(path, limits, start_time, max_spacing);
  // Half the margin for the sums: a single segment (at the full margin) always fits.
  const std::vector<JointLimits> kept = withMargin(limits, kLimitMargin / 2);
  // Each corner was checked alone; the whole is checked again (rounding), also as a controller will: else the
  // corners cut together, else the stops.
  for (const bool apart : {true, false}) {
    if (apart && !per_joint) continue;
    const Superposition sum = quickestOverlap(path, limits, kept, apart);
    const Trajectory out = sum.between(0.0, sum.arrival(), start_time, max_spacing);
    if (!out.checkLimits(withMargin(limits, kLimitMargin / 4), 0.0).empty() || !keepsLimitsAsAMessage(out, limits))
      continue;
    // Both ends exactly the waypoints at rest (the sum leaves rounding there).
    Trajectory exact(out.dof(), start_time);
    const std::vector<double> zeros(out.dof(), 0.0);
    for (std::size_t k = 0; k < out.size(); ++k) {
      const bool end = k == 0 || k + 1 == out.size();
      const double* q = k == 0 ? path.front().data() : k + 1 == out.size() ? path.back().data() : out.position(k);
      exact.addPoint(out.timeFromStart(k), q, end ? zeros.data() : out.velocity(k),
                     end ? zeros.data() : out.acceleration(k));
    }
    return exact;
  }
  return timeParameterize(path, limits, start_time, max_spacing);
}

Trajectory timeParameterize(const std::vector<Eigen::VectorXd>& waypoints, const std::vector<JointLimits>& limits,
                            double start_time, double max_spacing) {
  if (waypoints.empty()) throw std::invalid_argument("a path needs at least one waypoint");
  Trajectory traj(limits.size(), start_time);
  traj.addPoint(0.0, waypoints.front().data());
  for (std::size_t i = 1; i < waypoints.size(); ++i)
    appendSCurve(traj, waypoints[i - 1].data(), waypoints[i].data(), limits, 0.0, max_spacing);
  return traj;
}

}  // namespace multi_arm_planner::core
